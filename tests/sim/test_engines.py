"""The engine registry (tdbs/sim/engines.py): a toy plant engine added from outside the
package runs a config (``plant.engine: toy``), its own settings validated by its own model."""

import numpy as np
import pytest
from conftest import CONFIGS
from pydantic import BaseModel, ConfigDict, PositiveInt

from tdbs import build, load_config
from tdbs.errors import ConfigError
from tdbs.sim.engines import ENGINES, Engine, Plant, register_engine


class EulerOptions(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    substeps: PositiveInt = 1      # semi-implicit Euler steps per integration step


class EulerPlant:
    """Semi-implicit Euler on Pinocchio's ABA (Robot.forward_dynamics): not tdbs's RK4."""

    backend, backend_note, log_widths = "euler", "", {}

    def __init__(self, robot, dt, saturation, options):
        self.robot, self.dt, self.options = robot, dt, options
        self.u_max = robot.u_max if saturation else np.full(robot.n, np.inf)
        self.state = np.zeros(2 * robot.n)     # (q̇, q), as the protocol says
        self.t = 0.0

    @property
    def q(self):
        return self.state[self.robot.n:].copy()

    @property
    def dq(self):
        return self.state[:self.robot.n].copy()

    def reset(self, t, q, dq):
        self.t = t
        self.state[:self.robot.n], self.state[self.robot.n:] = dq, q

    def apply(self, u):
        return np.clip(u, -self.u_max, self.u_max)

    def step(self, u, steps=1):
        n, k = self.robot.n, self.options.substeps
        h = self.dt / k
        for _ in range(steps * k):
            dq, q = self.state[:n], self.state[n:]
            dq += h * self.robot.forward_dynamics(q, dq, u, self.t)
            q += h * dq
            self.t += h


@pytest.fixture
def toy():
    built = []

    def make(robot, dt, saturation, backend, options):
        built.append(EulerPlant(robot, dt, saturation, options))
        return built[-1]

    register_engine(Engine("toy", EulerOptions, make, label="the toy Euler plant"))
    yield built
    del ENGINES["toy"]                        # leave no toy behind


def test_a_toy_engine_registered_from_outside_runs_a_config(toy):
    config = load_config(CONFIGS / "elbow.yaml", [("plant.engine", "toy"),
                                                 ("plant.substeps", 4),
                                                 ("simulation.duration", 0.3)])
    assert config.plant.options == EulerOptions(substeps=4)
    result = build(config, backend="python").simulate()
    assert isinstance(toy[0], Plant) and toy[0].options.substeps == 4
    assert result.summary["backend"]["plant"] == "euler"
    assert result.summary["status"] == "ok"
    # the same law on tdbs's RK4: another integrator, the same tracking to well under 1 mm
    rk4 = build(load_config(CONFIGS / "elbow.yaml", [("simulation.duration", 0.3)]),
                backend="python").simulate()
    assert abs(result.summary["max_error_m"] - rk4.summary["max_error_m"]) < 1e-4
    assert not np.array_equal(result.arrays["q"], rk4.arrays["q"])


def test_the_engines_own_model_validates_its_settings(toy):
    with pytest.raises(ConfigError, match="plant.substeps"):
        load_config(CONFIGS / "elbow.yaml", [("plant.engine", "toy"), ("plant.substeps", 0)])
    with pytest.raises(ConfigError, match="plant.substeps is a setting of the toy Euler plant"):
        load_config(CONFIGS / "elbow.yaml", [("plant.substeps", 2)])


def test_an_unknown_engine_is_refused_with_the_names_registered():
    with pytest.raises(ConfigError, match="mujoco, pinocchio|pinocchio, mujoco"):
        load_config(CONFIGS / "elbow.yaml", [("plant.engine", "nope")])


def test_register_engine_takes_only_engines():
    with pytest.raises(TypeError, match="Engine"):
        register_engine(object())


def test_every_setting_of_a_shipped_engine_is_in_docs_configuration():
    from conftest import REPO

    text = (REPO / "docs" / "configuration.md").read_text()
    keys = [f"plant.{key}" for name in ("pinocchio", "mujoco")
            for key in ENGINES[name].options.model_fields]
    assert "plant.obstacle" in keys
    assert not [k for k in keys if f"`{k}`" not in text]


def test_a_config_of_the_mujoco_engine_round_trips_through_its_json_view():
    # the engine's settings are saved in summary.json's config and read back by continue
    from tdbs.config import RunConfig

    config = load_config(CONFIGS / "elbow_contact.yaml")
    again = RunConfig.model_validate({**config.model_dump(exclude={"base_dir"}),
                                      "base_dir": config.base_dir})
    assert again.plant.options == config.plant.options
    assert config.plant.options.obstacle.tip_radius > 0
