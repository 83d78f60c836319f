"""A new arm, from a URDF you bring to a tracked 6-D pose trajectory (docs/new-arm.md).

The URDF here is UFactory's xArm7 as example-robot-data ships it (7 revolute joints, meshes
behind ``package://`` URIs): an arm tdbs does not ship. Its drives are in
``xarm7_actuators.yaml`` beside this script. Run from anywhere:

    python docs/examples/new_arm.py                     # 6 s, writes runs/new_arm/
    python docs/examples/new_arm.py --duration 2 --out runs/new_arm_2s --no-html

Another URDF: ``--urdf FILE --actuators FILE --frame LINK [--package-dir DIR]`` and a start
posture ``--q-start`` (one value per joint [rad]) away from singular configurations.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pinocchio as pin

import tdbs
from tdbs.model.arm import load_arm, write_robot_folder
from tdbs.plots import plot_run

HERE = Path(__file__).resolve().parent


def xarm7_urdf() -> tuple[Path, Path]:
    """The xArm7 URDF of example-robot-data and the folder its package:// URIs resolve in."""
    import example_robot_data

    loader = example_robot_data.ROBOTS["xarm7"]()
    # URIs read package://example-robot-data/robots/...: the folder holding that package
    return Path(loader.df_path), Path(loader.model_path).parent.parent


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--urdf", type=Path, help="the URDF (default: example-robot-data's xArm7)")
    p.add_argument("--package-dir", type=Path, action="append", default=[],
                   help="a folder holding the package of the URDF's package:// URIs")
    p.add_argument("--actuators", type=Path, default=HERE / "xarm7_actuators.yaml")
    p.add_argument("--frame", default="link_eef", help="the task frame (a link of the URDF)")
    p.add_argument("--q-start", type=float, nargs="+", default=[0, 0.3, 0, 0.8, 0, 0.5, 0],
                   help="start posture [rad]")
    p.add_argument("--duration", type=float, default=6.0, help="simulated time [s]")
    p.add_argument("--out", type=Path, default=Path("runs") / "new_arm")
    p.add_argument("--no-html", action="store_true", help="skip the HTML replay")
    args = p.parse_args(argv)

    # 1. The true plant: your URDF plus your actuator file, the task frame and its kind.
    urdf, package_dirs = args.urdf, args.package_dir
    if urdf is None:
        urdf, share = xarm7_urdf()
        package_dirs = package_dirs or [share]
    robot = load_arm(urdf, args.actuators, frame=args.frame, kind="pose",
                     package_dirs=package_dirs, name="xarm7" if args.urdf is None else None)
    print(f"robot: {robot.name}, {robot.n} joints ({', '.join(robot.joint_names)}), "
          f"task '{robot.task.frame}' {robot.task.kind}, m = {robot.m}")

    # 2. What the controller believes: every link parameter at 0.9 (the paper's Section 7).
    estimated = tdbs.estimate(robot, tdbs.Uncertainty.links(0.9))

    # 3. The path, from the start pose: a 0.1 m/s horizontal circle of radius 0.05 m, and the
    #    orientation turned by 0.4 rad about the world z axis from t = 1 s to 3 s.
    q_start = np.array(args.q_start, dtype=float)
    start = robot.task_pose(q_start)
    radius = 0.05  # [m]
    circle = tdbs.Circle(start.translation - [radius, 0.0, 0.0], radius, omega=2.0)
    goal = pin.rpy.rpyToMatrix(0.0, 0.0, 0.4) @ start.rotation
    path = tdbs.Pose(circle, start.rotation, goal, duration=2.0, t0=1.0)
    q0, residual = tdbs.inverse_kinematics(robot, path(0.0)[0], q_start)
    tdbs.check_reachable(robot, path, args.duration, q0)  # raises TaskError if not

    # 4. The controller: law (34)'s structure with the pseudo-inverse (the arm is redundant,
    #    n = 7 > m = 6) and the null-space posture term holding the elbow near q_start.
    controller = tdbs.TDCBackstepping(estimated, mu=10.0, sigma=0.1, rho=5.0, period=1e-3,
                                      jacobian="pinv", posture_gain=25.0, q_rest=q_start)

    # 5. Simulate the closed loop on the true plant.
    result = tdbs.simulate(robot, controller, path, duration=args.duration,
                           q0=q0)
    s = result.summary

    # 6. Save, plot, and describe the arm as a robot folder so that `tdbs replay` finds it.
    folder = write_robot_folder(args.out / "robot", urdf, args.actuators, frame=args.frame,
                                kind="pose", package_dirs=package_dirs, name=robot.name)
    s = result.summary = s.replace(robot_path=str(folder.resolve()))   # a frozen summary
    result.save(args.out)
    plot_run(result, args.out, u_max=robot.u_max, title=robot.name)

    print(f"status: {s['status']} {s['message']}".rstrip())
    print(f"start residual: {residual * 1e3:.6f} mm")
    print(f"max position error: {s['max_error_m'] * 1e3:.3f} mm")
    print(f"max position error after 1 s: {s['max_error_after_transient_m'] * 1e3:.3f} mm")
    print(f"max orientation error: {s['max_orientation_error_rad'] * 1e3:.3f} mrad")
    print(f"max orientation error after 1 s: "
          f"{s['max_orientation_error_after_transient_rad'] * 1e3:.3f} mrad")
    print("peak voltages: " + ", ".join(f"{v:.1f}" for v in s["max_abs_u_V"]) + " V")
    print(f"written to {args.out}/")

    # 7. A replay in the browser, as one self-contained HTML file.
    if not args.no_html:
        from tdbs.replay import export_html

        html = export_html(result, args.out / "replay.html", robot=robot)
        print(f"replay: {html}")
    return 0 if s["status"] == "ok" else 1


if __name__ == "__main__":
    raise SystemExit(main())
