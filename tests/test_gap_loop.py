"""The sampled loop with the gears' dead zones (tdbs/gap_loop.py) against the linear loop of
tdbs/margins.py where they must agree, and the dead zone's homogeneity in the width b."""

import functools

import numpy as np
import pytest
from conftest import CONFIGS

from tdbs import build, load_config
from tdbs.config import parse_overrides
from tdbs.gap_loop import GapLoop
from tdbs.margins import ArmLoop


@functools.cache
def _point(stiffness=3e7, damping=100.0):
    """Simulation 1's loop at its start with gears of ``stiffness`` [N·m/rad] and
    ``damping`` [N·m·s/rad], and J there."""
    from tdbs.check import _tdc_parts

    experiment = build(load_config(CONFIGS / "elbow.yaml", parse_overrides(
        [f"plant.actuators.all.stiffness={stiffness}",
         f"plant.actuators.all.spring_damping={damping}"])))
    plant, params, d = experiment.plant, experiment.controller.params, experiment.plant.drives
    q, c = experiment.q0, experiment.controller
    J = plant.jacobian(q)
    task_map = np.column_stack([c.strategy(c.model.jacobian(q), e) for e in np.eye(2)]) @ J
    loop = ArmLoop(
        task_map=task_map, D=plant.inertia(q), D_hat=_tdc_parts(c, q)[0](q),
        K_hat=np.asarray(c.K, float), period=params.period,
        velocity_gain=params.mu + params.rho / params.sigma,
        position_gain=params.mu * params.rho / params.sigma, r=d.r, Jr=d.armature, R=d.R,
        Km=d.Km, Kb=d.Kb, Bm=d.Bm, eta=d.efficiency, Fd=d.Fd, L=d.inductance, k=d.stiffness,
        c=d.spring_damping, delay=d.delay)
    return loop, J, (params.mu, params.sigma, params.rho)


def test_without_a_gap_the_loop_is_the_linear_one():
    # b = 0, no steady torque, no voltage limit: every region is the whole spring, and one
    # period of the piecewise loop (substeps of exact exponentials, the law's rows) is the
    # transition matrix of tdbs/margins.py, whichever side each gear deflects to
    loop, J, _ = _point()
    gap = GapLoop(loop, J, None, 0.0, np.zeros(2), np.zeros(2), np.inf)
    T = loop.transition()
    rng = np.random.default_rng(3)
    for _ in range(3):
        s = rng.normal(size=len(T)) * 1e-6
        assert gap.step(s)[0] == pytest.approx(T @ s, rel=1e-8, abs=1e-9 * np.abs(T @ s).max())


def test_inside_its_boundary_layer_the_switching_term_is_the_linear_gain():
    # ‖Z‖ ≤ σ: γ = −(ρ/σ) Z, Eq. (33), the linear loop's w; far outside it the law's
    # command is smaller (the switching term saturates at ρ)
    loop, J, law = _point()
    linear = GapLoop(loop, J, None, 1e-5, np.zeros(2), np.zeros(2), np.inf)
    switching = GapLoop(loop, J, law, 1e-5, np.zeros(2), np.zeros(2), np.inf)
    s = np.zeros(linear.S)
    s[:2] = [1e-4, -2e-4]                      # a task error of about 0.1 mm, Z ≈ 2 mm/s
    assert switching.command(s) == pytest.approx(linear.command(s), rel=1e-12)
    s[:2] = [1e-1, -2e-1]                      # 0.1 m: ‖Z‖ ≈ 2 m/s ≫ σ = 0.1 m/s
    assert np.all(np.abs(switching.command(s)) < 0.5 * np.abs(linear.command(s)))


def test_the_gap_loop_is_homogeneous_in_the_width():
    # the dead zone dz(δ) of width b is positively homogeneous: dz(a δ; a b) = a dz(δ; b).
    # Without a steady torque and a voltage limit the loop from the kick of width 2b is the
    # loop from the kick of width b doubled, period by period
    loop, J, _ = _point()
    runs = []
    for b in (1e-5, 2e-5):
        gap = GapLoop(loop, J, None, b, np.zeros(2), np.zeros(2), np.inf)
        runs.append(gap.run(gap.kicked(), 60)[1])
    assert runs[1] == pytest.approx(2 * runs[0], rel=1e-9, abs=1e-9 * np.abs(runs[1]).max())
    assert np.abs(runs[0][-10:]).max() > 1.0  # a cycle of volts, not the rest
