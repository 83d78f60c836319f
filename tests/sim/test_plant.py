"""The RK4 plant against scipy's solve_ivp at tight tolerance, with the same held voltages."""

import numpy as np
import pytest
from conftest import CONFIGS
from scipy.integrate import solve_ivp

from tdbs import build, load_config
from tdbs.sim import Plant


@pytest.fixture(scope="module")
def closed_loop_run():
    experiment = build(load_config(CONFIGS / "elbow.yaml", [("simulation.duration", 1.0)]))
    return experiment, experiment.simulate()


def _reference_path(robot, q0, u_log, period):
    """Integrate the logged, held voltages with RK45 at rtol 1e-11; tip positions per period."""
    y = np.concatenate([q0, np.zeros(robot.n)])
    tips = [robot.task_position(q0)]
    for k, u in enumerate(u_log[:-1]):
        def f(t, y, u=u):
            q, dq = y[:robot.n], y[robot.n:]
            return np.concatenate([dq, robot.forward_dynamics(q, dq, u, t)])
        sol = solve_ivp(f, (k * period, (k + 1) * period), y, rtol=1e-11, atol=1e-12)
        y = sol.y[:, -1]
        tips.append(robot.task_position(y[:robot.n]))
    return np.array(tips)


def test_rk4_at_the_control_period_matches_solve_ivp(closed_loop_run):
    experiment, result = closed_loop_run
    reference = _reference_path(experiment.plant, experiment.q0, result.u, 1e-3)
    gap = np.max(np.linalg.norm(result.x - reference, axis=1))
    # measured: 2.6e-9 m over the first second of Simulation 1 (docs/configuration.md): RK4 at
    # the 1 ms control period is six orders of magnitude below the mm-scale tracking errors
    assert gap < 1e-7


def test_substeps_converge_at_fourth_order(closed_loop_run):
    experiment, result = closed_loop_run
    robot, u_log = experiment.plant, result.u[:300]

    def final_tip(substeps):
        plant = Plant(robot, 1e-3 / substeps, saturation=False)
        plant.reset(0.0, experiment.q0, np.zeros(robot.n))
        for k, u in enumerate(u_log):
            plant.t = k * 1e-3
            plant.step(u, substeps)
        return robot.task_position(plant.q)

    fine = final_tip(8)
    e1 = np.linalg.norm(final_tip(1) - fine)
    e2 = np.linalg.norm(final_tip(2) - fine)
    assert e1 < 1e-8
    # halving the step divides the error by ~2⁴ = 16 (RK4)
    assert 8 < e1 / e2 < 24
