"""tdbs's closed loop against the loop a user would write with a peer engine, side by side.

Simulation 1 of the paper (configs/elbow.yaml: law 34 on the elbow, 10 s at 1 kHz), three ways,
each with the same tdbs controller (Python backend) on the same estimated model:

- ``tdbs python``: ``tdbs.simulate`` with the Python plant (Pinocchio ABA in tdbs's RK4);
- ``tdbs compiled``: the same with the optional compiled backend, when built;
- ``tdbs mujoco plant``: ``tdbs.simulate`` with ``plant.engine: mujoco``
  (tdbs/sim/mujoco_plant.py), the controller in Python as in the first;
- ``mujoco rk4``: the peer loop: MuJoCo's own RK4 (``mjINT_RK4``) on the elbow's URDF, with
  tdbs's drive model as MuJoCo armature (J_m/r²), damping (B + F_d), the voltage's torque K u
  as an applied force, and the static friction F_s tanh(q̇/v_s) and disturbance T_d(t) of
  Eq. (45) as a passive force evaluated at each RK4 stage (``mjcb_passive``): the same plant as
  tdbs's; X and Ẋ from Pinocchio, the reference from tdbs, the loop in Python;
- ``mujoco rk4, held``: the same with friction and disturbance evaluated once per period and
  held over it (a cruder plant, no Python call inside the integrator: the fastest loop).

Each is timed over the 10 s loop only (not the build), median of ``--repeats``; the maximum
tracking error is printed too, to show the loops do the same work.

    python benchmarks/bench_peer.py [--repeats 5] [--quick] [--out DIR]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import REPO, machine, print_machine, write_results  # noqa: E402


def _experiment(duration, backend, engine="pinocchio"):
    import tdbs

    config = tdbs.load_config(REPO / "configs" / "elbow.yaml",
                              [("simulation.duration", duration), ("plant.engine", engine)])
    return tdbs.build(config, backend=backend)


def tdbs_loop(duration, backend, engine="pinocchio"):
    experiment = _experiment(duration, backend, engine)
    if experiment.controller.backend != backend:
        return None
    result = experiment.simulate()
    return result.summary["wall_time_s"], result.summary["max_error_m"]


def mujoco_loop(duration, per_stage=True):
    import mujoco

    experiment = _experiment(duration, "python")
    robot, controller, path = experiment.plant, experiment.controller, experiment.trajectory
    d_ = robot.drives
    model = mujoco.MjModel.from_xml_path(str(robot.urdf))
    period = controller.period
    model.opt.timestep = period
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.opt.gravity[:] = robot.gravity
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    model.dof_armature[:] = d_.armature
    model.dof_damping[:] = d_.damping
    data = mujoco.MjData(model)
    data.qpos[:] = experiment.q0
    controller.reset(0.0, data.qpos.copy(), data.qvel.copy())
    K, Fs, vs, u_max = d_.K, d_.Fs, d_.static_friction_velocity, robot.u_max
    Tc, Ta, Tw, Tp = d_.Td_constant, d_.Td_amplitude, d_.Td_omega, d_.Td_phase
    steps = int(round(duration / period)) + 1
    worst, u_applied = 0.0, None

    def passive(m, d):        # − F_s tanh(q̇/v_s) − T_d(t) at the stage's state and time
        d.qfrc_passive[:] -= Fs * np.tanh(d.qvel / vs) + Tc + Ta * np.sin(Tw * d.time + Tp)

    mujoco.set_mjcb_passive(passive if per_stage else None)
    start = time.perf_counter()
    for k in range(steps):
        t = k * period
        q, dq = data.qpos.copy(), data.qvel.copy()
        x, dx = robot.measure(q, dq)
        x_des, dx_des, ddx_des = path(t)
        worst = max(worst, float(np.linalg.norm(x - x_des)))
        u = np.clip(controller.step(t, q, dq, x, x_des, dx_des, ddx_des, dx, u_applied),
                    -u_max, u_max)
        u_applied = u
        data.qfrc_applied[:] = (K * u if per_stage else
                                K * u - Fs * np.tanh(dq / vs) - Tc - Ta * np.sin(Tw * t + Tp))
        mujoco.mj_step(model, data)
    wall = time.perf_counter() - start
    mujoco.set_mjcb_passive(None)
    return wall, worst


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--quick", action="store_true", help="1 s, one repeat (a smoke test)")
    p.add_argument("--out", type=Path, help="results folder (default benchmarks/results)")
    args = p.parse_args(argv)
    duration, repeats = (1.0, 1) if args.quick else (10.0, args.repeats)
    info = machine()
    print_machine(info)
    loops = {"tdbs python": lambda: tdbs_loop(duration, "python"),
             "tdbs compiled": lambda: tdbs_loop(duration, "compiled"),
             "tdbs mujoco plant": lambda: tdbs_loop(duration, "python", "mujoco"),
             "mujoco rk4": lambda: mujoco_loop(duration),
             "mujoco rk4, held": lambda: mujoco_loop(duration, per_stage=False)}
    try:
        import mujoco  # noqa: F401
    except ImportError:
        print("mujoco is not installed (pip install mujoco): its loop is skipped")
        for name in ("tdbs mujoco plant", "mujoco rk4", "mujoco rk4, held"):
            loops.pop(name)
    runs_of = {name: [] for name in loops}
    for _ in range(repeats):  # side by side: each repeat runs every loop once, in turn
        for name, loop in loops.items():
            runs_of[name].append(loop())
    rows = []
    for name, runs in runs_of.items():
        if runs[0] is None:
            print(f"{name:17s}: not available (the compiled backend is not built)")
            continue
        wall = statistics.median(r[0] for r in runs)
        rows.append({"loop": name, "wall_s": wall, "real_time_factor": duration / wall,
                     "max_error_m": runs[0][1], "runs_s": [r[0] for r in runs]})
        print(f"{name:17s}: {duration:g} s simulated in {wall:.3f} s (median of {repeats}; "
              f"RTF {duration / wall:.1f}); max error {runs[0][1] * 1e3:.3f} mm")
    write_results("peer", {"machine": info, "duration_s": duration, "loops": rows},
                  args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
