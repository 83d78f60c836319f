"""Shared by the identification tests: a nominal robot folder with every inertia 30 % off and
no friction, and a simulated excitation run with the encoders of configs/elbow_sensors.yaml."""

import functools
from pathlib import Path

import numpy as np
import pinocchio as pin

import tdbs
from tdbs.config import load_config, parse_overrides
from tdbs.experiment import run_experiment
from tdbs.identify.excitation import config_text, design, pid_gains
from tdbs.identify.regressor import layout, nominal_parameters
from tdbs.identify.writer import robot_texts, write_folder

#: the encoders of configs/elbow_sensors.yaml: 4096 counts per motor revolution, q̇ by
#: differences; no designed disturbance (T_d is a test input of the paper, not the arm)
SENSORS = ["sensors.encoder.counts_per_rev=4096", "sensors.encoder.side=motor",
           "sensors.joint_velocity=difference", "plant.disturbance=0", "output.plots=false"]


def nominal_folder(truth: str, out: Path, K_factor=1.0) -> Path:
    """The truth's robot with every body's mass, first moment and inertia × 1.3 (its centres
    of mass kept), the drives' datasheet values (K × ``K_factor``, a number or one per
    joint), no joint friction and no offset."""
    robot = tdbs.load_robot(truth)
    lay = layout(robot, ratios=False)
    phi = nominal_parameters(robot, lay) * robot.K[0]
    phi[:lay.links_size] *= 1.3
    for i in range(lay.n):
        phi[lay.drive_index("Bv", i)] = robot.drives.B[i]
        phi[lay.drive_index("Fs", i)] = 0.0
        phi[lay.drive_index("c", i)] = 0.0
    write_folder(out, robot_texts(robot, lay, phi, robot.K * np.asarray(K_factor),
                                  name=f"{truth}_nominal"))
    return out


@functools.lru_cache(maxsize=8)
def _design(truth: str, duration: float, candidates: int):
    """tdbs excite's design for ``truth`` (seed 1), made once per test session: a run with a
    payload repeats the excitation of the run without it."""
    return design(tdbs.load_robot(truth), duration, candidates=candidates, seed=1)


def excitation_run(truth: str, folder: Path, duration: float, *, candidates=4,
                   extra=(), name="run") -> Path:
    """A designed excitation of ``truth``'s nominal model run on the true ``truth`` (into
    ``folder/name``)."""
    robot = tdbs.load_robot(truth)
    excitation = _design(truth, duration, candidates)
    config = folder / f"excite-{name}.yaml"
    config.write_text(config_text(truth, excitation, pid_gains(robot, excitation.path.start),
                                  f"excite-{truth}"))
    overrides = parse_overrides([*SENSORS, *extra])
    run_experiment(load_config(config, overrides), folder / name, overrides=overrides)
    return folder / name


def kinv_d_error(true, identified, count=100, seed=0) -> float:
    """The largest relative Frobenius error of K̂⁻¹D̂(q) against K⁻¹D(q) at ``count`` random
    configurations (Pinocchio's, within the limits)."""
    np.random.seed(seed)
    worst = 0.0
    for _ in range(count):
        q = pin.randomConfiguration(true.model)
        A = true.inertia(q) / true.K[:, None]
        B = identified.inertia(q) / identified.K[:, None]
        worst = max(worst, float(np.linalg.norm(A - B) / np.linalg.norm(A)))
    return worst
