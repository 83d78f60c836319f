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
- ``peer, own law``: the loop a MuJoCo user writes for the elbow without tdbs: the plant as in
  ``mujoco rk4``, and law (34) with the time-delay estimate (8) in a few lines of numpy on
  MuJoCo's own mass matrix (``mj_fullM``), point Jacobian (``mj_jac``) and its derivative
  (``mj_jacDot``) of an *estimated* MjModel (the URDF with link lengths, masses, centres of
  mass and inertias at 0.9, as the paper's estimate); X and Ẋ from the true MjModel's tip.
  It shares no code with tdbs; its error is printed to show it does the same job.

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
    from tdbs.errors import KernelError

    try:
        experiment = _experiment(duration, backend, engine)
    except KernelError:           # the compiled backend is not built
        return None
    if experiment.controller.backend != backend:
        return None
    result = experiment.simulate()
    return result.summary["wall_time_s"], result.summary["max_error_m"]


def _mujoco_model(robot, period):
    """The elbow's URDF in MuJoCo with its RK4 at the control period and tdbs's drives as
    armature (J_m/r²) and damping (B + F_d); no contact."""
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(robot.urdf))
    model.opt.timestep = period
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.opt.gravity[:] = robot.gravity
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    model.dof_armature[:] = robot.drives.armature
    model.dof_damping[:] = robot.drives.damping
    return model


def mujoco_loop(duration, per_stage=True):
    import mujoco

    experiment = _experiment(duration, "python")
    robot, controller, path = experiment.plant, experiment.controller, experiment.trajectory
    d_ = robot.drives
    period = controller.period
    model = _mujoco_model(robot, period)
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


def peer_loop(duration, per_stage=True):
    """Simulation 1 as a MuJoCo user writes it: MuJoCo's RK4 and law (34) in numpy."""
    import mujoco

    experiment = _experiment(duration, "python")      # the drives' numbers and q0 only
    robot, d_ = experiment.plant, experiment.plant.drives
    c = experiment.config.controller
    mu, sigma, rho, lam = c.mu, c.sigma, c.rho, c.period
    true, est = _mujoco_model(robot, lam), _mujoco_model(robot, lam)
    link2 = mujoco.mj_name2id(true, mujoco.mjtObj.mjOBJ_BODY, "link2")
    est.body_pos[link2] *= 0.9                        # l1, as the paper's estimate
    est.body_mass[:] *= 0.9
    est.body_ipos[:] *= 0.9
    est.body_inertia[:] *= 0.9
    tip_true, tip_est = np.array([1.0, 0.0, 0.0]), np.array([0.9, 0.0, 0.0])   # l2 on link 2
    data, dest = mujoco.MjData(true), mujoco.MjData(est)
    data.qpos[:] = experiment.q0
    K, Fs, vs, u_max = d_.K, d_.Fs, d_.static_friction_velocity, robot.u_max
    Tc, Ta, Tw, Tp = d_.Td_constant, d_.Td_amplitude, d_.Td_omega, d_.Td_phase
    n = true.nv
    M, jacp, jdot = np.zeros((n, n)), np.zeros((3, n)), np.zeros((3, n))
    path = experiment.trajectory
    steps = int(round(duration / lam)) + 1
    worst = 0.0
    dq_prev, u = data.qvel.copy(), np.zeros(n)

    def tip(model, d, point):
        p = d.xpos[link2] + d.xmat[link2].reshape(3, 3) @ point
        return p

    def passive(m, d):
        d.qfrc_passive[:] -= Fs * np.tanh(d.qvel / vs) + Tc + Ta * np.sin(Tw * d.time + Tp)

    mujoco.set_mjcb_passive(passive)
    start = time.perf_counter()
    for k in range(steps):
        t = k * lam
        q, dq = data.qpos.copy(), data.qvel.copy()
        mujoco.mj_kinematics(true, data)
        mujoco.mj_comPos(true, data)
        x = tip(true, data, tip_true)
        mujoco.mj_jac(true, data, jacp, None, x, link2)
        dx = (jacp @ dq)[:2]                          # measured Ẋ (the vision sensor)
        x = x[:2]
        x_des, dx_des, ddx_des = path(t)
        worst = max(worst, float(np.linalg.norm(x - x_des)))
        dest.qpos[:], dest.qvel[:] = q, dq            # the estimated model at the measured state
        mujoco.mj_kinematics(est, dest)
        mujoco.mj_comPos(est, dest)
        mujoco.mj_crb(est, dest)
        mujoco.mj_makeM(est, dest)                    # D̂(q) with the armature Jm/r²
        mujoco.mj_comVel(est, dest)
        mujoco.mj_fullM(est, dest, M)
        p_est = tip(est, dest, tip_est)
        mujoco.mj_jac(est, dest, jacp, None, p_est, link2)
        J = jacp[:2].copy()
        mujoco.mj_jacDot(est, dest, jdot, None, p_est, link2)
        e, de = x - x_des, dx - dx_des
        Z = de + mu * e                               # (22)
        gamma = -rho * Z / max(np.linalg.norm(Z), sigma)   # (33)
        nu = gamma - mu * de + ddx_des - jdot[:2] @ dq     # (34), with dĴ/dt·q̇
        h = K * u - M @ ((dq - dq_prev) / lam)        # (8)
        u = np.clip((M @ np.linalg.solve(J, nu) + h) / K, -u_max, u_max)   # (9)
        dq_prev = dq
        data.qfrc_applied[:] = K * u
        mujoco.mj_step(true, data)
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
             "mujoco rk4, held": lambda: mujoco_loop(duration, per_stage=False),
             "peer, own law": lambda: peer_loop(duration)}
    try:
        import mujoco  # noqa: F401
    except ImportError:
        print("mujoco is not installed (pip install mujoco): its loop is skipped")
        for name in ("tdbs mujoco plant", "mujoco rk4", "mujoco rk4, held", "peer, own law"):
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
