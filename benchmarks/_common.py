"""Shared pieces of the benchmarks: the machine, the robots, timing and the results files.

Each benchmark prints what it measured and against what, and writes a JSON file under
``benchmarks/results/`` (or ``--out``). ``--quick`` runs tiny sizes, for the smoke test.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import time
from pathlib import Path

# one thread: the benchmarks time single-threaded work (numpy reads this when it is imported)
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results"

#: drives for arms that ship no actuator file: a 48 V servo behind a 100:1 gear
SERVO = dict(r=0.01, Jm=2e-5, R=0.5, Km=0.05, Kb=0.05, Bm=1e-4, u_max=48.0)


def machine() -> dict:
    """CPU model, core count, Python and library versions, and the date."""
    import pinocchio
    import scipy

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "pinocchio": pinocchio.__version__,
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        # other processes on the machine inflate wall times: the 1-minute load average
        "load_average_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
        # the compiled backend (tdbs kernel build) or the Python code (TDBS_KERNEL=0)
        "kernel": _kernel_enabled(),
    }


def _kernel_enabled() -> bool:
    from tdbs import kernel

    return kernel.available()


def print_machine(info: dict) -> None:
    load = info.get("load_average_1min")
    print(f"machine: {info['cpu']}, {info['cores']} cores; Python {info['python']}, numpy "
          f"{info['numpy']}, scipy {info['scipy']}, Pinocchio {info['pinocchio']}; "
          f"{info['date']}" + (f"; load average {load:.2f}" if load is not None else ""))


def write_results(name: str, payload: dict, out: Path | None = None) -> Path:
    folder = Path(out) if out is not None else RESULTS
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.json"
    path.write_text(json.dumps(payload, indent=2) + "\n")
    print(f"results written to {path.relative_to(REPO) if path.is_relative_to(REPO) else path}")
    return path


def per_period(walls, cpus, steps: int) -> dict:
    """Wall and CPU times [s] of repeated runs of ``steps`` control periods, and their
    medians per period [µs]."""
    import statistics

    return {"wall_s_all": list(walls), "cpu_s_all": list(cpus),
            "us_per_period_wall": 1e6 * statistics.median(walls) / steps,
            "us_per_period_cpu": 1e6 * statistics.median(cpus) / steps}


def stats_us(samples_ns) -> dict:
    """Median, 99th percentile, mean and minimum of per-call times, in µs."""
    a = np.asarray(samples_ns, dtype=float) * 1e-3
    return {"median_us": float(np.median(a)), "p99_us": float(np.percentile(a, 99)),
            "mean_us": float(a.mean()), "min_us": float(a.min()), "samples": int(a.size)}


def timer_overhead_ns(repeats: int = 20000) -> float:
    """Median cost of an empty ``perf_counter_ns`` pair, subtracted from per-call times."""
    clock = time.perf_counter_ns
    d = np.empty(repeats)
    for i in range(repeats):
        t0 = clock()
        d[i] = clock() - t0
    return float(np.median(d))


# --- robots -----------------------------------------------------------------------------------
def shipped(name: str) -> Path | None:
    folder = REPO / "robots" / name
    return folder if (folder / "robot.yaml").exists() else None


def _drives_for(model):
    from tdbs.model import DCMotor, Drive, Drives, JointFriction

    motor = DCMotor(**SERVO)
    return Drives([Drive(model.names[j], motor, JointFriction(Fd=0.5, Fs=0.5))
                   for j in range(1, model.njoints)])


def planar_model(links: int = 3, length: float = 0.6, mass: float = 4.0):
    """An n-link planar arm in the vertical x-y plane (joints about z), with a 'tip' frame."""
    import pinocchio as pin

    model = pin.Model()
    parent = 0
    for i in range(links):
        placement = pin.SE3(np.eye(3), np.array([length if i else 0.0, 0.0, 0.0]))
        joint = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{i + 1}")
        model.lowerPositionLimit[joint - 1] = -np.pi
        model.upperPositionLimit[joint - 1] = np.pi
        inertia = pin.Inertia(mass, np.array([length / 2, 0, 0]),
                              np.diag([0.01, mass * length**2 / 12, mass * length**2 / 12]))
        model.appendBodyToJoint(joint, inertia, pin.SE3.Identity())
        model.addBodyFrame(f"link{i + 1}", joint, pin.SE3.Identity(), -1)
        parent = joint
    model.addFrame(pin.Frame("tip", parent, 0, pin.SE3(np.eye(3), np.array([length, 0, 0])),
                             pin.FrameType.OP_FRAME))
    model.gravity = pin.Motion(np.array([0.0, -9.81, 0.0]), np.zeros(3))
    return model


def example_model(name: str):
    """A Pinocchio model from example-robot-data, grippers locked (Panda fingers)."""
    import example_robot_data
    import pinocchio as pin

    model = example_robot_data.load(name).model
    lock = [model.getJointId(n) for n in model.names[1:] if "finger" in n]
    if lock:
        model = pin.buildReducedModel(model, lock, pin.neutral(model))
    return model


#: stand-ins for robots not shipped in robots/: name → (example-robot-data name or None for a
#: planar arm built here, task frame, axes, task kind)
ROBOTS = {
    "elbow": (None, "tip", ("x", "y"), "position"),
    "planar3": (None, "tip", ("x", "y"), "position"),
    "ur5": ("ur5", "tool0", ("x", "y", "z"), "pose"),
    "panda": ("panda", "panda_hand_tcp", ("x", "y", "z"), "position"),
    "panda_pose": ("panda", "panda_hand_tcp", ("x", "y", "z"), "pose"),
}


def load_bench_robot(name: str, kind: str | None = None):
    """The true robot ``name``: the shipped folder if there is one, else built here.

    Args:
        kind: ``position`` or ``pose`` to override the task kind (same frame), or None.

    Returns:
        (robot, source) with source ``robots/<name>`` or a description of the stand-in.
    """
    from tdbs.model import Robot, TaskSpace, load_robot

    folder = shipped(name)
    if folder is not None:
        robot = load_robot(folder)
        source = f"robots/{name}"
    else:
        erd, frame, axes, task_kind = ROBOTS[name]
        model = planar_model(3) if erd is None else example_model(erd)
        robot = Robot(model, _drives_for(model), TaskSpace(frame, axes, task_kind), name=name)
        source = ("built in benchmarks/_common.py" if erd is None else
                  f"example-robot-data '{erd}' with benchmark drives")
    if kind is not None and kind != robot.task.kind:
        axes = robot.task.axes if kind == "position" else ("x", "y", "z")
        robot = Robot(robot.model, robot.drives, type(robot.task)(robot.task.frame, axes, kind),
                      name=robot.name, urdf=robot.urdf, package_dirs=robot.package_dirs)
    return robot, source


def nominal_configuration(robot) -> np.ndarray:
    """A configuration away from singularities for the benchmark states."""
    named = {"elbow": [1.6, -1.6], "planar3": [1.2, -0.8, -0.6],
             "ur5": [0.3, -1.2, 1.5, -1.8, -1.57, 0.4],
             "panda": [0.0, -0.4, 0.0, -2.0, 0.0, 1.6, 0.8]}
    q = named.get(robot.name.split()[0].removesuffix("_pose"))
    if q is not None and len(q) == robot.n:
        return np.array(q, dtype=float)
    lo, hi = robot.lower_limits, robot.upper_limits
    return 0.5 * (np.clip(lo, -np.pi, np.pi) + np.clip(hi, -np.pi, np.pi))
