"""One interface for a backend (issue 23): the law and the plant's RK4 resolved once, their
backends registered by name and chosen once, the declared capabilities deciding.

- every capability of :data:`tdbs.kernel.FEATURES` is what decides: with it turned off, the
  controller (or plant) that needs it runs in Python, with one notice, and the same numbers;
- a backend added from outside the package (a Python law that counts its steps) runs a
  controller, and a toy RK4 a plant: the extension point is real;
- the law class and the plant hold no branch on which backend runs, and the compiled backend's
  package imports nothing of the controllers or the simulation (no import cycle).
"""

import ast
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO

import tdbs
from tdbs import TDCBackstepping, kernel
from tdbs.control.backends import LAW_BACKENDS, register
from tdbs.control.law import LawBackend, resolve_law
from tdbs.control.tdc_python import PythonLaw
from tdbs.errors import BackendNotice
from tdbs.sim.plant import Plant
from tdbs.sim.rk4 import RK4_BACKENDS, PythonRK4

needs_kernel = pytest.mark.skipif(not kernel.available(),
                                  reason="the compiled backend is not built ('tdbs kernel build')")

PACKAGE = Path(tdbs.__file__).parent

#: capability → (the value to take out of FEATURES, the controller settings that need it)
CONTROLLER_CAPABILITIES = {
    "controllers": ("TDCBackstepping", {}),
    "strategies": ("inverse", {"jacobian": "inverse"}),
    "task kinds": ("position", {}),
    "inertia": ("diagonal", {"inertia": "diagonal"}),
    "tde filter orders": (2, {"tde_filter_cutoff": 40.0, "tde_filter_order": 2}),
    "joints": ("JointModelRZ", {}),
}


def _without(monkeypatch, capability, value):
    features = dict(kernel.FEATURES)
    features[capability] = tuple(v for v in features[capability] if v != value)
    monkeypatch.setattr(kernel, "FEATURES", features)


def _drive(controller, model, steps=40):
    """Voltages of ``steps`` periods on seeded measurements near the elbow's start."""
    rng = np.random.default_rng(5)
    q0 = np.array([1.62, -1.62])
    controller.reset(0.0, q0, np.zeros(2))
    out = []
    for k in range(steps):
        q = q0 + rng.normal(scale=0.02, size=2)
        dq = rng.normal(scale=0.3, size=2)
        x, dx = model.measure(q, dq)
        out.append(controller.step(k * 1e-3, q, dq, x, x + 1e-3, rng.normal(size=2),
                                   np.zeros(2), dx=dx,
                                   u_applied=rng.uniform(-50, 50, 2) if k % 4 == 0 else None))
    return np.array(out)


def _notices(caught):
    return [str(w.message) for w in caught if issubclass(w.category, BackendNotice)]


@needs_kernel
@pytest.mark.parametrize("capability", sorted(CONTROLLER_CAPABILITIES))
def test_each_declared_capability_decides_for_the_controller(capability, monkeypatch,
                                                             elbow_estimated):
    value, settings = CONTROLLER_CAPABILITIES[capability]
    with_it = TDCBackstepping(elbow_estimated, **settings)
    assert with_it.backend == "compiled"                  # it runs compiled while declared
    _without(monkeypatch, capability, value)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        controller = TDCBackstepping(elbow_estimated, **settings)
    assert controller.backend == "python"
    notices = _notices(caught)
    assert len(notices) == 1 and notices[0].startswith("the compiled backend lacks ")
    assert str(value) in notices[0] and controller.backend_note in notices[0]
    reference = TDCBackstepping(elbow_estimated, backend="python", **settings)
    np.testing.assert_allclose(_drive(controller, elbow_estimated),
                               _drive(reference, elbow_estimated), rtol=0, atol=1e-12)
    np.testing.assert_allclose(_drive(with_it, elbow_estimated),
                               _drive(reference, elbow_estimated), rtol=0, atol=1e-9)


def _plant_states(plant, steps=40):
    plant.reset(0.0, [1.6, -1.6], [0.2, -0.1])
    rng = np.random.default_rng(6)
    out = []
    for _ in range(steps):
        plant.step(rng.uniform(-60, 60, size=2))
        out.append(plant.state.copy())
    return np.array(out)


@needs_kernel
@pytest.mark.parametrize("capability, value", [("static friction", "tanh"),
                                               ("joints", "JointModelRZ")])
def test_each_declared_capability_decides_for_the_plant(capability, value, monkeypatch, elbow):
    assert elbow.drives.static_friction == "tanh" and Plant(elbow, 1e-3).backend == "compiled"
    _without(monkeypatch, capability, value)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        plant = Plant(elbow, 1e-3)
    assert plant.backend == "python"
    notices = _notices(caught)
    assert len(notices) == 1 and value in notices[0] and "this plant runs in Python" in notices[0]
    np.testing.assert_allclose(_plant_states(plant),
                               _plant_states(Plant(elbow, 1e-3, backend="python")),
                               rtol=0, atol=1e-12)


@pytest.mark.parametrize("capability", sorted(CONTROLLER_CAPABILITIES))
def test_the_capability_check_reads_the_resolved_law(capability, monkeypatch,
                                                     elbow_estimated):
    """Without the build too: FEATURES alone says what the compiled backend lacks."""
    value, settings = CONTROLLER_CAPABILITIES[capability]
    law = TDCBackstepping(elbow_estimated, backend="python", **settings).law
    assert kernel.lacking_law(law) is None
    _without(monkeypatch, capability, value)
    reason = kernel.lacking_law(law)
    assert reason is not None and reason.startswith("lacks ") and str(value) in reason


class CountingLaw(PythonLaw):
    """A backend from outside the package: the Python law, counting its periods."""

    name = "counting"
    steps = 0

    def step(self, *args):
        CountingLaw.steps += 1
        return super().step(*args)


class CountingRK4(PythonRK4):
    name = "counting"
    steps = 0

    def step(self, u, t, h, steps):
        CountingRK4.steps += steps
        super().step(u, t, h, steps)


def test_a_backend_registered_from_outside_runs_the_controller(monkeypatch, elbow_estimated):
    monkeypatch.setitem(LAW_BACKENDS, "counting", LAW_BACKENDS["python"])   # undone after
    register(CountingLaw)
    assert LAW_BACKENDS["counting"] is CountingLaw
    CountingLaw.steps = 0
    controller = TDCBackstepping.law34(elbow_estimated, backend="counting")
    assert controller.backend == "counting" and controller.backend_note == ""
    u = _drive(controller, elbow_estimated, steps=25)
    assert CountingLaw.steps == 25
    np.testing.assert_array_equal(
        u, _drive(TDCBackstepping.law34(elbow_estimated, backend="python"), elbow_estimated,
                  steps=25))
    np.testing.assert_array_equal(controller.u, u[-1])
    twin = controller.with_params(rho=20.0)               # the request is kept
    assert twin.backend == "counting"
    # not automatic: auto never chooses it
    assert TDCBackstepping.law34(elbow_estimated).backend in ("python", "compiled")


def test_a_toy_rk4_registered_from_outside_runs_the_plant(monkeypatch, elbow):
    monkeypatch.setitem(RK4_BACKENDS, "counting", CountingRK4)
    CountingRK4.steps = 0
    plant = Plant(elbow, 1e-3, backend="counting")
    assert plant.backend == "counting"
    states = _plant_states(plant, steps=10)
    assert CountingRK4.steps == 10
    np.testing.assert_array_equal(states, _plant_states(Plant(elbow, 1e-3, backend="python"),
                                                        steps=10))


def test_a_backend_that_cannot_run_the_law_named_is_an_error(monkeypatch, elbow_estimated):
    class Picky(LawBackend):
        name = "picky"

        @classmethod
        def unsupported(cls, law):
            return "lacks everything"

    monkeypatch.setitem(LAW_BACKENDS, "picky", Picky)
    with pytest.raises(tdbs.KernelError, match="the picky backend cannot run this controller: "
                                               "lacks everything"):
        TDCBackstepping.law34(elbow_estimated, backend="picky")
    with pytest.raises(ValueError, match="backend must be one of"):
        TDCBackstepping.law34(elbow_estimated, backend="nonesuch")
    with pytest.raises(ValueError):
        register(Picky, name="auto")


def test_the_law_is_resolved_once_for_every_backend(elbow_estimated):
    """Defaults worked out in one place: the posture switch, k_d, q_rest, the filter."""
    from tdbs import load_robot
    from tdbs.model import Uncertainty, estimate

    planar = estimate(load_robot("planar3"), Uncertainty.links(0.9))
    c = TDCBackstepping(planar, jacobian="pinv", posture_gain=25.0, tde_filter_cutoff=30.0,
                        backend="python")
    law = c.law
    assert law.posture and law.kd == pytest.approx(10.0)             # 2 √k_p
    lo, hi = planar.lower_limits, planar.upper_limits
    np.testing.assert_allclose(law.q_rest, 0.5 * (np.clip(lo, -np.pi, np.pi)
                                                   + np.clip(hi, -np.pi, np.pi)))
    assert law.filter_input == "estimate" and law.filter_b.size == 2 == law.filter_a.size
    # first-order Butterworth at f_c, sampled at λ: b = (k, k), a = (1, k − (1 − k)) with
    # k = w / (1 + w), w = tan(π f_c λ) (bilinear transform, pre-warped)
    w = np.tan(np.pi * 30.0 * 1e-3)
    np.testing.assert_allclose(law.filter_b, [w / (1 + w)] * 2, rtol=1e-12)
    np.testing.assert_allclose(law.filter_a, [1.0, (w - 1) / (1 + w)], rtol=1e-12)
    params = c.params.replace(tde_filter_cutoff=None, posture_gain=25.0)
    square = resolve_law("TDCBackstepping", elbow_estimated, params, c.strategy,
                         elbow_estimated.K, elbow_estimated.u_max)
    assert not square.posture and square.filter_input is None      # n = m: no null space
    with pytest.raises(ValueError):
        law.K[0] = 1.0                                              # frozen values


def _imports(path: Path) -> set[str]:
    """Every module ``path`` imports, at the top or inside a function, as absolute names."""
    package = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if path.name == "__init__.py":
        package += ".__init__"
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = package.split(".")[: -node.level] if node.level else []
            module = ".".join([*base, *(node.module.split(".") if node.module else [])])
            out.add(module)
            out.update(f"{module}.{a.name}" for a in node.names)
    return out


def test_the_compiled_backend_imports_nothing_of_the_controllers_or_the_simulation():
    for path in sorted((PACKAGE / "kernel").glob("*.py")):
        bad = {m for m in _imports(path) if m.startswith(("tdbs.control", "tdbs.sim"))}
        assert not bad, f"{path.name} imports {sorted(bad)}"
    for name in ("law.py", "tdc_python.py", "backends.py"):
        bad = {m for m in _imports(PACKAGE / "control" / name)
               if m.startswith("tdbs.control.tdc_backstepping")}
        assert not bad, f"control/{name} imports the law class back"


def test_no_branch_on_which_backend_runs():
    """The law class and the plant call their backend; they never ask which one it is."""
    for path in (PACKAGE / "control" / "tdc_backstepping.py", PACKAGE / "sim" / "plant.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, (ast.If, ast.IfExp)):
                names = {n.attr for n in ast.walk(node.test) if isinstance(n, ast.Attribute)}
                names |= {n.id for n in ast.walk(node.test) if isinstance(n, ast.Name)}
                assert not names & {"_kernel", "_backend", "backend", "_rk4"}, \
                    f"{path.name}:{node.lineno} branches on the backend"
        assert "._kernel" not in path.read_text(encoding="utf-8")
    assert (REPO / "tdbs" / "kernel" / "backends.py").exists()
