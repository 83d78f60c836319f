"""tdbs/controller_config.py: each controller section builds its controller from its own keys;
a toy controller and its section, added from outside the package, run in closed loop."""

from typing import ClassVar, Literal

import numpy as np
import pytest
from conftest import CONFIGS
from pydantic import PositiveFloat

from tdbs import build, load_config
from tdbs.compare import PRESETS
from tdbs.control.base import PAPER_LAWS, Controller, voltage_limits
from tdbs.controller_config import CONTROLLER_CONFIGS, ControllerSection
from tdbs.sim import simulate


class HoldPD(Controller):
    """Task-space PD through Ĵᵀ plus Ĝ(q), written out here (Takegaki–Arimoto)."""

    state_attributes = ("u",)
    parameters = ("stiffness", "damping", "period", "voltage_limit")

    def __init__(self, model, *, stiffness, damping, period, voltage_limit=True):
        self.model, self.n, self.m = model, model.n, model.m
        self.stiffness, self.damping, self.period = stiffness, damping, period
        self.voltage_limit = voltage_limit
        self.u_max = voltage_limits(model, voltage_limit)
        self.u = np.zeros(self.n)

    def _reset(self, t, q, dq, u):
        self.u = u.copy()

    def _step(self, t, q, dq, x, x_des, dx_des, ddx_des, dx, u_applied):
        J = self.model.jacobian(q)
        force = self.stiffness * (x_des - x) + self.damping * (dx_des - J @ dq)
        self.u = np.clip((J.T @ force + self.model.gravity_torque(q)) / self.model.K,
                         -self.u_max, self.u_max)
        return self.u


class HoldPDConfig(ControllerSection):
    law: ClassVar = HoldPD
    type: Literal["hold_pd"] = "hold_pd"
    stiffness: PositiveFloat = 8000.0   # [N/m]
    damping: PositiveFloat = 1000.0     # [N·s/m]


def test_a_toy_section_builds_its_controller_and_runs_like_the_shipped_one():
    sets = [("controller", {"type": "jacobian_transpose_pd"}), ("simulation.duration", 0.3)]
    experiment = build(load_config(CONFIGS / "elbow.yaml", sets))
    shipped = experiment.simulate()
    section = HoldPDConfig(stiffness=8000.0, damping=1000.0, period=experiment.controller.period)
    toy = section.build(experiment.controller.model, voltage_limit=True)
    assert (toy.stiffness, toy.damping) == (8000.0, 1000.0)
    ours = simulate(experiment.plant, toy, experiment.trajectory, duration=0.3,
                    q0=experiment.q0, substeps=experiment.config.substeps)
    # the same law written twice (tdbs's JacobianTransposePD and the toy): the same run
    assert np.allclose(ours.arrays["q"], shipped.arrays["q"], rtol=0, atol=1e-9)


@pytest.mark.parametrize("kind", sorted(CONTROLLER_CONFIGS))
def test_each_section_passes_every_key_to_its_controller(kind):
    config = load_config(CONFIGS / "elbow.yaml", [("controller", {"type": kind})])
    controller = build(config).controller
    section = config.controller
    for key, value in section.arguments().items():
        if key == "jacobian_options":
            assert controller.strategy.options == value
        elif key in ("jacobian",):
            assert controller.strategy.name == value
        elif hasattr(controller, "params"):
            assert getattr(controller.params, key) == value, key
        else:
            assert getattr(controller, key) == value, key


def test_the_paper_laws_are_one_preset():
    assert PRESETS["law34"] == {"type": "tdc_backstepping", **PAPER_LAWS["law34"]}
    law36 = load_config(CONFIGS / "elbow.yaml", [("controller", PRESETS["law36"])])
    assert (law36.controller.jacobian, law36.controller.velocity) == ("transpose", "estimated")
