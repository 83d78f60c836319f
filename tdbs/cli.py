"""The ``tdbs`` command line. Exit codes: see :data:`tdbs.errors.EXIT_CODES`."""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
import warnings as _warnings
from pathlib import Path

from .errors import EXIT_CODES, TdbsError

_default_format = _warnings.formatwarning

STATUS_EXIT = {"ok": 0, "singular": 10, "diverged": 11, "off_track": 15, "interrupted": 130}


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="tdbs", description="Robust task-space control of electrically driven arms.",
        epilog="exit codes: " + "; ".join(f"{k} {v}" for k, v in EXIT_CODES.items()))
    from .provenance import tdbs_version

    p.add_argument("--version", action="version", version=f"tdbs {tdbs_version()}")
    sub = p.add_subparsers(dest="command", required=True)

    run = _command(sub, "run", help="simulate one config and write a run folder")
    run.add_argument("config", help="run configuration (YAML)")
    run.add_argument("--out", help="run folder (default runs/<config name>/)")
    run.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                     help="override a config key, e.g. --set controller.rho=10 (repeatable)")
    run.add_argument("--force", action="store_true", help="overwrite an earlier run's folder")
    run.add_argument("--no-plots", action="store_true", help="skip the plots")
    run.add_argument("--plot-format", choices=("png", "svg", "pdf"),
                     help="the plots' file format (default: output.plot_format, png)")
    run.add_argument("--html", nargs="?", const="replay.html", metavar="FILE",
                     help="also write a self-contained HTML replay (default FILE: "
                          "replay.html in the run folder)")

    cont = _command(sub, "continue", help="continue a run folder from its last sample")
    cont.add_argument("run_dir", help="a run folder written by 'tdbs run' (status ok or "
                                      "interrupted)")
    cont.add_argument("--until", type=_seconds, metavar="T",
                      help="simulated time to end at [s] (default: the configured duration)")
    cont.add_argument("--out", help="write the whole run there instead of back into RUN_DIR")
    cont.add_argument("--force", action="store_true", help="overwrite an earlier run in --out")
    cont.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    cont.add_argument("--allow-model-change", action="store_true",
                      help="continue although the robot's files changed since the run")

    sweep = _command(sub, "sweep", help="run configs over lists of values, in parallel")
    sweep.add_argument("configs", nargs="+", help="one or more run configurations")
    sweep.add_argument("--set", dest="sets", action="append", default=[],
                       metavar="KEY=V1,V2,...",
                       help="a swept key with comma-separated values (repeat for a product); "
                            "a single value is applied to every case")
    sweep.add_argument("--out", help="sweep folder (default runs/sweep-<first config>/)")
    sweep.add_argument("--jobs", type=_count, help="worker processes (default: all cores)")
    sweep.add_argument("--force", action="store_true", help="re-run cases already done")
    sweep.add_argument("--scheduler", help="Dask scheduler address (default: $TDBS_SCHEDULER, "
                                           "else local processes)")

    info = _command(sub, "info", help="print a robot's joints, masses, task frame and drives")
    info.add_argument("robot", help="robot folder (holding robot.yaml) or its robot.yaml")
    info.add_argument("--at", metavar="Q", help="also print X(q), the task frame's roll-pitch-"
                      "yaw and the Jacobian's singular values at q, e.g. --at 0.1,1.5 [rad]")

    _command(sub, "robots", help="list the robots and configs tdbs ships, by name, and the "
                                  "example-robot-data arms it can drive")

    init = _command(sub, "init", help="copy a shipped config and its robot folder into DIR, "
                                       "to start a study from")
    init.add_argument("dir", help="folder to copy into (made if missing)")
    init.add_argument("--from", dest="source", default="elbow", metavar="NAME",
                      help="the shipped config (default elbow; 'tdbs robots' lists them)")
    init.add_argument("--force", action="store_true", help="replace files already there")

    mc = _command(sub, "montecarlo", help="closed loops over sampled uncertainty")
    mc.add_argument("config", help="run configuration (YAML)")
    mc.add_argument("--samples", type=_count, default=100, help="number of samples")
    mc.add_argument("--seed", type=int, default=0, help="random seed (same seed, same table)")
    mc.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="override a config key for every sample (repeatable)")
    mc.add_argument("--out", help="output folder (default runs/montecarlo-<config name>/)")
    mc.add_argument("--jobs", type=_count, help="worker processes (default: all cores)")
    mc.add_argument("--scheduler", help="Dask scheduler address (default: $TDBS_SCHEDULER, "
                                        "else local processes)")
    mc.add_argument("--force", action="store_true", help="re-run samples already done")
    mc.add_argument("--keep-runs", action="store_true", help="also write each sample's run "
                    "folder (default: only the table and cases.jsonl)")

    compare = _command(sub, "compare", help="several controllers on one task")
    compare.add_argument("config", help="run configuration (YAML)")
    compare.add_argument("--controllers", nargs="+", required=True,
                         help="controller types to compare, e.g. tdc_backstepping "
                              "computed_torque jacobian_transpose_pd joint_pid")
    compare.add_argument("--set", dest="sets", action="append", default=[],
                         metavar="KEY=VALUE", help="override a config key (repeatable)")
    compare.add_argument("--out", help="output folder (default runs/compare-<config name>/)")
    compare.add_argument("--jobs", type=_count, help="worker processes (default: all cores)")
    compare.add_argument("--force", action="store_true", help="re-run cases already done")
    compare.add_argument("--scheduler", help="Dask scheduler address (default: "
                                             "$TDBS_SCHEDULER, else local processes)")

    chk = _command(sub, "check", help="before running: the time-delay estimate's stability, "
                                      "the voltage budget and singular margins along the path")
    chk.add_argument("config", help="run configuration (YAML), or a shipped config's name")
    chk.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                     help="override a config key (repeatable)")
    chk.add_argument("--samples", type=_count, default=400,
                     help="points along the path (default 400)")
    chk.add_argument("--plot", metavar="FILE", type=_plot_file,
                     help="also write the margins along the path (PNG, SVG or PDF by the "
                          "suffix)")
    chk.add_argument("--monte-carlo", type=_count0, metavar="N", help="with a montecarlo section: "
                     "also check N of its samples (default 20; 0: none)")
    chk.add_argument("--seed", type=int, default=0, help="of the Monte Carlo samples")

    tn = _command(sub, "tune", help="choose the law's gains mu, sigma, rho: least error "
                                    "after the transient, no period at the voltage limit")
    from .tune import DEFAULT_RANGES, POPSIZE

    tn.add_argument("config", help="run configuration (YAML), or a shipped config's name")
    tn.add_argument("--trials", type=_count, default=60,
                    help=f"closed-loop trials (whole generations of {3 * POPSIZE}, at least "
                         "two; default 60)")
    tn.add_argument("--seed", type=int, default=0, help="the search's seed (default 0)")
    tn.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="override a config key of every trial (repeatable)")
    for gain, (lo, hi) in DEFAULT_RANGES.items():
        tn.add_argument(f"--{gain}", metavar="LOW,HIGH",
                        help=f"search range of {gain} (default {lo:g},{hi:g}; log-uniform)")
    tn.add_argument("--robust", type=_count0, default=0, metavar="N",
                    help="score each trial over N Monte Carlo samples too (the config's "
                         "montecarlo section)")
    tn.add_argument("--objective", choices=("late", "max"), default="late",
                    help="minimise the error after the transient (late, default) or over the "
                         "whole run (max)")
    tn.add_argument("--out", help="output folder (default runs/tune-<config name>/)")
    tn.add_argument("--jobs", type=_count, help="worker processes (default: all cores)")
    tn.add_argument("--scheduler", help="Dask scheduler address (default: $TDBS_SCHEDULER, "
                                        "else local processes)")
    tn.add_argument("--force", action="store_true", help="re-run trials already done")
    tn.add_argument("--keep-runs", action="store_true", help="also write each trial's run "
                    "folder (default: only the tables and cases.jsonl)")

    export = _command(sub, "export", help="write a run's time series as .mat (MATLAB, "
                                           "Octave) or CSV, columns named with units")
    export.add_argument("run_dir", help="a run folder")
    export.add_argument("--format", choices=("mat", "csv"), default="mat",
                        help="mat: scipy.io MATLAB 5 file; csv: a header row of names and "
                             "units (default mat)")
    export.add_argument("--out", metavar="FILE",
                        help="file to write (default RUN_DIR/result.mat or result.csv)")
    export.add_argument("--force", action="store_true", help="replace an earlier export")

    replay = _command(sub, "replay", help="replay a run folder in the browser (meshcat)")
    replay.add_argument("run_dir", help="a run folder written by 'tdbs run'")
    replay.add_argument("--html", metavar="FILE",
                        help="write a self-contained HTML file instead of opening a live viewer")
    replay.add_argument("--speed", type=float, default=1.0, help="playback speed (1 = real time)")
    replay.add_argument("--fps", type=float, default=30.0, help="animation frames per second")
    replay.add_argument("--force", action="store_true",
                        help="let --html replace a file of a run folder")
    replay.add_argument("--geometry", choices=("visual", "collision"), default="visual",
                        help="draw the visual meshes (default) or the collision geometry "
                             "(primitives and coarse meshes: a far smaller --html file)")
    replay.add_argument("--max-faces", type=_count, metavar="N",
                        help="simplify each mesh to at most N triangles (e.g. 5000): a far "
                             "smaller --html file, the shape kept")
    replay.add_argument("--port", type=_port, default=None,
                        help="port of the live viewer (default: the first free one from 7000)")
    from .commands import commands

    for name, command in commands().items():   # the commands of tdbs/commands/, one module each
        command.arguments(sub.add_parser(
            name, help=command.help, epilog=f"example:\n  {command.example}\n\ndocs: "
            f"{command.docs}", formatter_class=argparse.RawDescriptionHelpFormatter))
    return p


#: per command: one example, and the docs page it belongs to
_EXAMPLES = {
    "run": ("tdbs run elbow --set controller.rho=10   (a shipped config by name, or a file)",
            "docs/configuration.md"),
    "continue": ("tdbs continue runs/elbow --until 20", "docs/configuration.md"),
    "sweep": ("tdbs sweep elbow --set controller.mu=5,10,20 --jobs 2", "docs/configuration.md"),
    "info": ("tdbs info panda --at 0,0,0,-1.5,0,1.5,0.8", "docs/models.md"),
    "robots": ("tdbs robots", "docs/new-arm.md"),
    "init": ("tdbs init my-study --from elbow && tdbs run my-study/elbow.yaml",
             "docs/new-arm.md"),
    "montecarlo": ("tdbs montecarlo elbow_montecarlo --samples 200 --jobs 2",
                   "docs/montecarlo.md"),
    "compare": ("tdbs compare elbow --controllers tdc_backstepping computed_torque",
                "docs/comparison.md"),
    "replay": ("tdbs replay runs/elbow --html elbow.html", "docs/replay.md"),
    "export": ("tdbs export runs/elbow --format csv", "docs/configuration.md"),
    "check": ("tdbs check elbow --plot check.png", "docs/theory.md"),
    "tune": ("tdbs tune elbow --trials 60 --seed 1 --jobs 2", "docs/theory.md"),
}


def _command(sub, name: str, **kwargs) -> argparse.ArgumentParser:
    """A subcommand whose --help ends with its example and docs page (:data:`_EXAMPLES`)."""
    example, page = _EXAMPLES[name]
    return sub.add_parser(name, epilog=f"example:\n  {example}\n\ndocs: {page}",
                          formatter_class=argparse.RawDescriptionHelpFormatter, **kwargs)


def _argument(convert, what: str, valid, rule: str):
    """An argparse type: ``convert`` the text, then refuse what ``valid`` rejects, saying
    ``rule``."""
    def parse(text: str):
        try:
            value = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not {what}") from None
        if not valid(value):
            raise argparse.ArgumentTypeError(f"{rule}, got {text}")
        return value

    return parse


#: worker counts and sample counts; TCP ports; simulated times [s]
_count = _argument(int, "a whole number", lambda v: v >= 1, "needs at least 1")
def _plot_file(text: str) -> str:
    from .plots import FORMATS

    if Path(text).suffix.lower().lstrip(".") not in FORMATS:
        raise argparse.ArgumentTypeError(f"a plot is written as {', '.join(FORMATS)}: name a "
                                         f"file ending in one of them, got {text!r}")
    return text


_count0 = _argument(int, "a whole number", lambda v: v >= 0, "needs 0 or more")
_port = _argument(int, "a port number", lambda v: 1 <= v <= 65535, "a TCP port is 1 to 65535")
_seconds = _argument(float, "a number of seconds", lambda v: 0 <= v < float("inf"),
                     "needs a finite time >= 0 [s]")


class _StopFlag:
    """Turns SIGINT/SIGTERM into a flag the simulation loop polls, so results are kept."""

    def __init__(self):
        self.raised = False

    def __call__(self) -> bool:
        return self.raised

    def install(self):
        def handler(signum, frame):
            self.raised = True

        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, handler)


def _progress_bar(total_label: str):
    from tqdm import tqdm

    bar = {"bar": None}

    def update(k, N):
        if bar["bar"] is None:
            bar["bar"] = tqdm(total=N, desc=total_label, unit="step", disable=None,
                              leave=False, file=sys.stderr)
        bar["bar"].n = k
        bar["bar"].refresh()

    def close():
        if bar["bar"] is not None:
            bar["bar"].close()

    return update, close


def cmd_run(args) -> int:
    from .config import load_config, parse_overrides
    from .experiment import run_experiment

    overrides = parse_overrides(args.sets)
    config = load_config(args.config, overrides)
    if args.plot_format:  # a choice of output, not of the run: not among the overrides
        config = config.model_copy(update={"output": config.output.model_copy(
            update={"plot_format": args.plot_format})})
    out = Path(args.out) if args.out else Path("runs") / config.name
    stop = _StopFlag()
    stop.install()
    update, close = _progress_bar(config.name)
    try:
        result = run_experiment(config, out, force=args.force, overrides=overrides,
                                progress=update, stop=stop,
                                plots=False if args.no_plots else None, on_built=_verdict)
    finally:
        close()
    _print_summary(config, result.summary)
    if args.html:
        from .replay import export_html

        html = Path(args.html)
        html = html if html.is_absolute() or args.html != "replay.html" else out / html
        export_html(out, html)
        print(f"  replay: {html}")
    print(f"  written to {out}/")
    return STATUS_EXIT.get(result.summary["status"], 1)


def cmd_continue(args) -> int:
    from .experiment import continue_run

    stop = _StopFlag()
    stop.install()
    update, close = _progress_bar(Path(args.run_dir).name)
    try:
        result = continue_run(args.run_dir, until=args.until, out=args.out, force=args.force,
                              progress=update, stop=stop,
                              plots=False if args.no_plots else None,
                              allow_model_change=args.allow_model_change)
    finally:
        close()
    from .config import RunConfig

    config = RunConfig.model_validate({**result.summary["config"],
                                       "base_dir": result.summary["config_dir"]})
    _print_summary(config, result.summary)
    print(f"  in {len(result.summary['pieces'])} pieces; written to "
          f"{args.out or args.run_dir}/")
    return STATUS_EXIT.get(result.summary["status"], 1)


def _print_summary(config, s: dict) -> None:
    """The figures of a run's summary, a few lines."""
    print(f"{config.name}: status {s['status']}" + (f" ({s['message']})" if s["message"] else ""))
    if s.get("steps"):
        late = s.get("max_error_after_transient_m")
        late_txt = f", after {s['transient_s']:g} s {late * 1e3:.3f} mm" if late is not None else ""
        print(f"  tracking error: max {s['max_error_m'] * 1e3:.3f} mm{late_txt}, "
              f"rms {s['rms_error_m'] * 1e3:.3f} mm")
        if "max_orientation_error_rad" in s:
            late = s.get("max_orientation_error_after_transient_rad")
            late_txt = (f", after {s['transient_s']:g} s {late * 1e3:.3f} mrad"
                        if late is not None else "")
            print(f"  orientation error: max {s['max_orientation_error_rad'] * 1e3:.3f} mrad"
                  f"{late_txt}, rms {s['rms_orientation_error_rad'] * 1e3:.3f} mrad")
        limited = config.amplifier_saturation
        print("  max |u|: " + ", ".join(f"{v:.1f}" for v in s["max_abs_u_V"]) +
              (" V; at the voltage limit " if limited else " V (limit lifted); at or over "
               "u_max ") + f"{100 * s['saturation_fraction']:.1f} % of steps")
        if limited and s["saturation_fraction"] > 0.05:
            print(f"  warning: {100 * s['saturation_fraction']:.0f} % of the periods at the "
                  "voltage limit: the drives cannot follow this path as asked (docs/"
                  "reproduction.md, Fig. 3)")
        rtf = s.get("real_time_factor")
        backend = s.get("backend") or {}
        print(f"  {s['duration_s']:.3f} s simulated in {s['wall_time_s']:.2f} s"
              + (f" (real-time factor {rtf:.0f})" if rtf else "")
              + (f"; controller {backend['controller']}, plant {backend['plant']}"
                 if backend else ""))


def _interrupt_on_sigterm() -> None:
    """SIGTERM stops a sweep as Ctrl-C does: the workers are stopped, the table written."""
    def handler(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, handler)


def _interrupted_exit(table, out) -> int | None:
    """130 and one line when a sweep was interrupted (its table is written), else None."""
    from .sweep import interrupted

    missing = interrupted(table)
    if not missing:
        return None
    print(f"tdbs: interrupted: {len(table) - missing} of {len(table)} cases finished; the "
          f"table of those is in {out}/ (run the same command to finish the rest)",
          file=sys.stderr)
    return 130


def cmd_sweep(args) -> int:
    from .sweep import make_cases, progress_bar, run_sweep

    _interrupt_on_sigterm()
    swept = [s for s in args.sets if "," in s.partition("=")[2]]
    fixed = [s for s in args.sets if s not in swept]
    cases = make_cases(args.configs, swept, fixed)
    out = Path(args.out) if args.out else Path("runs") / f"sweep-{Path(args.configs[0]).stem}"
    print(f"{len(cases)} cases into {out}/")
    update, close = progress_bar(len(cases), "sweep")
    try:
        table = run_sweep(cases, out, jobs=args.jobs, force=args.force, progress=update,
                          scheduler=args.scheduler)
    finally:
        close()
    failed = 0
    for row in table:
        err = row.get("max_error_m")
        tag = " (resumed)" if row.get("resumed") else ""
        if row.get("status") == "error":
            failed += 1
            print(f"  {row['case']}: error: {row.get('message')}")
        else:
            print(f"  {row['case']}: {row['status']}, max error {err * 1e3:.3f} mm{tag}"
                  if err is not None else f"  {row['case']}: {row['status']}{tag}")
    print(f"  table: {out / 'sweep.csv'}")
    stopped = _interrupted_exit(table, out)
    return stopped if stopped else 12 if failed else 0


def cmd_info(args) -> int:
    from .kernel import status
    from .model import load_robot

    robot = load_robot(args.robot, check_meshes=False)
    print(robot_info(robot))
    print(f"compiled backend: {status(robot)}")
    if args.at is not None:
        print(configuration_info(robot, _parse_q(args.at, robot.n)))
    return 0


def _parse_q(text: str, n: int):
    import numpy as np

    from .errors import ConfigError

    try:
        q = np.array([float(v) for v in text.replace("[", "").replace("]", "").split(",")])
    except ValueError:
        raise ConfigError(f"--at '{text}' is not a comma-separated list of numbers") from None
    if q.size != n:
        raise ConfigError(f"--at needs {n} joint values [rad], got {q.size}")
    if not np.all(np.isfinite(q)):
        raise ConfigError(f"--at '{text}' holds a value that is not finite")
    return q


def configuration_info(robot, q) -> str:
    """X(q), the task frame's orientation and σ(J) at one configuration."""
    import numpy as np
    import pinocchio as pin

    pose = robot.task_pose(q)
    sigma = np.linalg.svd(robot.jacobian(q), compute_uv=False)
    return "\n".join([
        "", "at q [rad] = " + ", ".join(f"{v:.4f}" for v in q),
        "  task frame position [m]: " + ", ".join(f"{v:.4f}" for v in pose.translation),
        "  task frame roll, pitch, yaw [rad]: " +
        ", ".join(f"{v:.4f}" for v in pin.rpy.matrixToRpy(pose.rotation)),
        "  X(q): " + ", ".join(f"{v:.4f}" for v in robot.task_position(q)),
        "  singular values of J(q): " + ", ".join(f"{v:.4g}" for v in sigma)])


def robot_info(robot) -> str:
    """A text report of a robot's joints, limits, masses, task frame and drive constants."""
    m = robot.model
    task = ("6-D pose" if robot.task.kind == "pose"
            else f"position, axes {''.join(robot.task.axes)}")
    lines = [f"robot: {robot.name}  ({robot.n} driven joints, task frame '{robot.task.frame}',"
             f" {task}, m = {robot.m})",
             f"{'mjcf' if robot.is_mjcf else 'urdf'}: {robot.urdf}",
             "gravity [m/s²]: " + ", ".join(f"{g:g}" for g in robot.gravity), "",
             f"{'joint':<16}{'lower [rad]':>12}{'upper [rad]':>12}{'body mass [kg]':>16}"]
    for j in range(1, m.njoints):
        lines.append(f"{m.names[j]:<16}{m.lowerPositionLimit[j - 1]:>12.4f}"
                     f"{m.upperPositionLimit[j - 1]:>12.4f}{m.inertias[j].mass:>16.4f}")
    lines += ["", f"{'drive':<16}{'K [N·m/V]':>11}{'B [N·m·s/rad]':>15}{'Jm/r² [kg·m²]':>15}"
              f"{'u_max [V]':>11}{'Fd':>8}{'Fs [N·m]':>10}"]
    d = robot.drives
    for i, name in enumerate(d.joint_names):
        lines.append(f"{name:<16}{d.K[i]:>11.4g}{d.B[i]:>15.4g}{d.armature[i]:>15.4g}"
                     f"{d.u_max[i]:>11.4g}{d.Fd[i]:>8.3g}{d.Fs[i]:>10.3g}")
    lines.append(f"static friction model: {d.static_friction}"
                 + (f" (v_s = {d.static_friction_velocity} rad/s)"
                    if d.static_friction == "tanh" else ""))
    return "\n".join(lines)


def cmd_robots(args) -> int:
    """``tdbs robots``: the shipped robots and configs by name, and the example-robot-data
    arms tdbs can drive."""
    from . import _shipped
    from .model import example_robot_data_names

    for title, items in (("shipped robots ('tdbs info NAME', 'robot: NAME' in a config)",
                          {n: p / "robot.yaml" for n, p in _shipped.robots().items()}),
                         ("shipped run configs ('tdbs run NAME', 'tdbs init DIR --from NAME')",
                          _shipped.configs())):
        print(title + ":")
        for name, path in items.items():
            print(f"  {name:<20} {_first_comment(path)}")
        if not items:
            print("  (none found: this installation lacks its robots/ and configs/)")
    print("example-robot-data arms, fixed base ('example_robot_data: NAME' in a robot.yaml; "
          "docs/new-arm.md):")
    import textwrap

    print(textwrap.fill(", ".join(example_robot_data_names()), width=96, initial_indent="  ",
                        subsequent_indent="  "))
    print("  (a gripper's <mimic> fingers go in locked_joints; tdbs info on a robot folder "
          "names any URDF data tdbs refuses, e.g. a non-physical inertia)")
    return 0


def _first_comment(path: Path, width: int = 72) -> str:
    """The first sentence of a YAML file's leading comment: what it is, in its author's
    words, shortened to ``width`` characters."""
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError:
        return ""
    block = []
    for line in lines:
        if not line.startswith("#"):
            break
        block.append(line.lstrip("# ").strip())
    sentence = " ".join(block).split(". ")[0].rstrip(".")
    return sentence if len(sentence) <= width else sentence[:width - 1].rstrip(" ,;:") + "…"


def _bring_in(robot: Path, copy: Path) -> None:
    """Files the robot.yaml names outside its folder (``actuators: ../panda/actuators.yaml``)
    copied into the copy's folder, and the keys pointed at them, so the copy stands alone."""
    import shutil

    from ._yaml import read_yaml
    from .model.loading import ROBOT_FILE

    spec, _ = read_yaml(robot / ROBOT_FILE)
    text = (copy / ROBOT_FILE).read_text(encoding="utf-8")
    for key in ("urdf", "mjcf", "actuators"):
        value = spec.get(key)
        if isinstance(value, str) and not (robot / value).resolve().is_relative_to(robot):
            shutil.copy2(robot / value, copy / Path(value).name)
            text = text.replace(f"{key}: {value}", f"{key}: {Path(value).name}", 1)
    (copy / ROBOT_FILE).write_text(text, encoding="utf-8")


def cmd_init(args) -> int:
    """``tdbs init DIR --from NAME``: a shipped config and its robot folder copied into DIR,
    to start a new study from."""
    import shutil

    from . import _shipped
    from ._yaml import read_yaml
    from .config import load_config
    from .errors import ConfigError, OutputError
    from .model.loading import ROBOT_FILE

    configs = _shipped.configs()
    if args.source not in configs:
        raise ConfigError(f"'{args.source}' is not a config tdbs ships", key="--from",
                          hint="shipped configs: " + ", ".join(configs))
    source = configs[args.source]
    data, _ = read_yaml(source)
    robot = load_config(source).robot_path      # as a run resolves it (a bare name: shipped)
    target = Path(args.dir)
    config = target / source.name
    robot_target = target / "robots" / robot.name
    for path in (config, robot_target):
        if path.exists() and not args.force:
            raise OutputError("exists already", file=path, hint="pass --force to replace it, "
                              "or choose another DIR")
    try:
        target.mkdir(parents=True, exist_ok=True)
        shutil.copytree(robot, robot_target, dirs_exist_ok=True)
        _bring_in(robot, robot_target)
        text = source.read_text(encoding="utf-8")
        config.write_text(text.replace(f"robot: {data['robot']}",
                                       f"robot: robots/{robot.name}", 1), encoding="utf-8")
    except OSError as exc:
        raise OutputError(f"cannot write here: {exc.strerror or exc}", file=target) from None
    print(f"{config}  (from the shipped config '{args.source}')")
    print(f"{robot_target / ROBOT_FILE}  (and the robot's other files)")
    print(f"next: tdbs run {config}")
    return 0


def _verdict(experiment) -> None:
    """The one-line verdict of ``tdbs check``, printed before a run (docs/theory.md)."""
    from .check import check

    try:
        verdict = check(experiment, samples=200).verdict()
    except Exception as exc:  # advisory: a check that cannot be made never stops the run
        verdict = f"check: not made ({type(exc).__name__}: {exc})"
    print(f"{experiment.config.name}: {verdict}", flush=True)


def cmd_check(args) -> int:
    """``tdbs check``: the table of tdbs/check.py; exit 16 when a margin is negative."""
    from .check import check_config
    from .config import load_config, parse_overrides
    from .results import output_file

    fixed = parse_overrides(args.sets)
    config = load_config(args.config, fixed)
    report = check_config(config.source, fixed, samples=args.samples,
                          monte_carlo=args.monte_carlo, seed=args.seed)
    print(f"{report.name}: along the path, {args.samples + 1} points over "
          f"{config.simulation.duration:g} s (docs/theory.md)")
    print(report.table())
    print(report.verdict())
    if args.plot:
        path = output_file(args.plot)
        report.plot(path)
        print(f"written to {path}")
    return 0 if report.ok else 16


def cmd_tune(args) -> int:
    """``tdbs tune``: differential evolution over mu, sigma, rho (tdbs/tune.py)."""
    from .config import load_config, parse_overrides
    from .errors import ConfigError
    from .sweep import progress_bar
    from .tune import GAINS, POPSIZE, tune

    fixed = parse_overrides(args.sets)
    config = load_config(args.config, fixed)
    ranges = {}
    for gain in GAINS:
        text = getattr(args, gain)
        if text is not None:
            try:
                lo, hi = (float(v) for v in text.split(","))
            except ValueError:
                raise ConfigError(f"--{gain} '{text}' is not LOW,HIGH",
                                  hint=f"e.g. --{gain} 1,50") from None
            ranges[gain] = (lo, hi)
    out = Path(args.out) if args.out else Path("runs") / f"tune-{config.name}"
    generation = POPSIZE * len(GAINS)
    generations = max(2, args.trials // generation)
    update, close = progress_bar((generations * generation + 1) * (1 + args.robust), "tune",
                                 "run")
    _interrupt_on_sigterm()
    try:
        report = tune(config.source, out, trials=args.trials, seed=args.seed, fixed=fixed,
                      ranges=ranges, robust=args.robust, objective=args.objective,
                      jobs=args.jobs,
                      scheduler=args.scheduler, force=args.force, progress=update,
                      keep_runs=args.keep_runs)
    except KeyboardInterrupt:
        print(f"tdbs: interrupted: the trials that finished are in {out}/ (run the same "
              "command to resume)", file=sys.stderr)
        return 130
    finally:
        close()
    best, base = report["best_row"], report["baseline"]

    def line(label, row):
        late = row["max_error_after_transient_m"]
        return (f"  {label}: mu {row['mu']:.4g}, sigma {row['sigma']:.4g}, rho {row['rho']:.4g}"
                f" -> after the transient {1e3 * late:.4g} mm, max {1e3 * row['max_error_m']:.4g}"
                f" mm, peak |u| {row['max_abs_u_V']:.1f} V, {row['status']}"
                + ("" if row["feasible"] else " (breaks a constraint)"))

    print(f"{config.name}: {len(report['trials']) - 1} trials, seed {args.seed}")
    print(line("the config's gains", base))
    print(line("best", best))
    print(f"  written to {out}/ (tuned.yaml: " + " ".join(
        f"--set controller.{g}={best[g]:.6g}" for g in GAINS) + ")")
    return 0 if best["feasible"] else 17


def cmd_export(args) -> int:
    """``tdbs export``: the run's arrays as .mat or CSV (tdbs/export.py)."""
    from .errors import OutputError, OutputExists
    from .export import export_csv, export_mat
    from .replay import load_run
    from .results import output_file

    result = load_run(args.run_dir)
    path = Path(args.out) if args.out else Path(args.run_dir) / f"result.{args.format}"
    if path.exists() and not args.force:  # an earlier export, or any file: told to replace
        raise OutputExists("exists already", file=path, hint="pass --force to replace it")
    path = output_file(path, args.force)
    try:
        (export_mat if args.format == "mat" else export_csv)(result, path)
    except OSError as exc:
        raise OutputError(f"cannot write it: {exc.strerror or exc}", file=path) from None
    print(f"{path}: {len(result.arrays['t'])} samples of {len(result.arrays)} arrays")
    return 0


def cmd_replay(args) -> int:
    """``tdbs replay``: write ``--html FILE``, or serve a live viewer until Ctrl-C."""
    from .replay import LiveViewer, _require_viewer, _size_text, export_html, load_run, robot_of

    result = load_run(args.run_dir)
    robot = robot_of(result)
    if args.html:
        path = export_html(result, args.html, robot, args.fps, speed=args.speed,
                           force=args.force, geometry=args.geometry,
                           max_faces=args.max_faces)
        print(f"{path}: {_size_text(path.stat().st_size)}; open it in a web browser "
              "(no network needed)")
        return 0
    _require_viewer()
    with LiveViewer(port=args.port) as viewer:
        info = viewer.load(result, robot, fps=args.fps, speed=args.speed,
                           geometry=args.geometry, max_faces=args.max_faces)
        print(f"replay of {args.run_dir} ({info['frames']} frames, {info['duration_s']:g} s at "
              f"speed {info['speed']:g}): open {viewer.url}")
        print("  meshcat's Open Controls > Animations: play, pause, time; Ctrl-C stops",
              flush=True)
        _wait(viewer)
    print("viewer stopped")
    return 0


def _wait(viewer) -> None:
    """Sleep until Ctrl-C or SIGTERM (a normal stop), or until the server dies (an error)."""

    def stop(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        while viewer.running:
            time.sleep(0.2)
        from .errors import ReplayError

        raise ReplayError("the meshcat server stopped unexpectedly")
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)


def cmd_montecarlo(args) -> int:
    """``tdbs montecarlo CONFIG --samples N --seed S ...``; exit 12 if a sample could not run."""
    _interrupt_on_sigterm()
    from .config import parse_overrides
    from .montecarlo import make_samples, run_montecarlo
    from .sweep import pending_cases, progress_bar, scheduler_address

    fixed = parse_overrides(args.sets)
    out = Path(args.out) if args.out else Path("runs") / f"montecarlo-{Path(args.config).stem}"
    _, cases, _ = make_samples(args.config, args.samples, args.seed, fixed)
    todo, _ = pending_cases(cases, out, args.force, args.keep_runs)
    where = scheduler_address(args.scheduler) or f"{args.jobs or 'all'} local cores"
    print(f"{len(cases)} samples (seed {args.seed}) into {out}/, {len(cases) - len(todo)} "
          f"already done; running on {where}")
    update, close = progress_bar(len(todo), "montecarlo", unit="sample")
    try:
        report = run_montecarlo(args.config, out, samples=args.samples, seed=args.seed,
                                fixed=fixed, jobs=args.jobs, force=args.force,
                                scheduler=args.scheduler, progress=update,
                                keep_runs=args.keep_runs)
    finally:
        close()
    s = report["statistics"]
    rate = "—" if s["failure_rate"] is None else f"{100 * s['failure_rate']:.1f} %"
    print(f"  failure rate {rate} ({s['failed']} of {s['samples']}; "
          + ", ".join(f"{k} {v}" for k, v in sorted(s["statuses"].items())) + ")")
    for metric, label in (("max_error_m", "max error"),
                          ("max_error_after_transient_m", "after the transient")):
        if s.get(metric):
            print(f"  {label}: median {1e3 * s[metric]['p50']:.3f} mm, 95th percentile "
                  f"{1e3 * s[metric]['p95']:.3f} mm, worst {1e3 * s[metric]['max']:.3f} mm")
    if s.get("most_influential"):
        key = s["most_influential"]
        print(f"  most influential: {key} (Spearman {s['spearman'][key]:+.2f} with "
              f"{s['influence_on']})")
    print(f"  table: {out / 'montecarlo.csv'}")
    errors = s["statuses"].get("error", 0)
    stopped = _interrupted_exit(report["table"], out)
    return stopped if stopped else 12 if errors else 0


def cmd_compare(args) -> int:
    """``tdbs compare CONFIG --controllers A B ...``; exit 12 if an entry could not run."""
    _interrupt_on_sigterm()
    from .compare import _mm, run_compare
    from .sweep import progress_bar

    out = Path(args.out) if args.out else Path("runs") / f"compare-{Path(args.config).stem}"
    print(f"{len(args.controllers)} controllers on {args.config} into {out}/")
    update, close = progress_bar(len(args.controllers), "compare")
    try:
        table = run_compare(args.config, args.controllers, out, sets=args.sets,
                            jobs=args.jobs, force=args.force, progress=update,
                            scheduler=getattr(args, "scheduler", None))
    finally:
        close()
    width = max(len(r["controller"]) for r in table)
    print(f"  {'controller':<{width}}  {'status':<9}{'max [mm]':>10}{'after [mm]':>12}"
          f"{'rms [mm]':>10}{'max |u| [V]':>16}{'at u_max':>10}")
    errors = 0
    for r in table:
        if r["status"] == "error":
            errors += 1
            print(f"  {r['controller']:<{width}}  error: {r['message']}")
            continue
        u = "/".join(f"{v:.0f}" for v in (r["max_abs_u_V"] or []))
        sat = r["saturation_fraction"]
        print(f"  {r['controller']:<{width}}  {r['status']:<9}{_mm(r['max_error_m']):>10}"
              f"{_mm(r['max_error_after_transient_m']):>12}{_mm(r['rms_error_m']):>10}"
              f"{u:>16}{'' if sat is None else f'{100 * sat:.1f} %':>10}")
    print(f"  table: {out / 'compare.csv'}; plots: errors.png, paths.png, voltages.png")
    stopped = _interrupted_exit(table, out)
    return stopped if stopped else 12 if errors else 0


COMMANDS = {"run": cmd_run, "continue": cmd_continue, "sweep": cmd_sweep, "info": cmd_info,
            "robots": cmd_robots, "replay": cmd_replay, "montecarlo": cmd_montecarlo,
            "compare": cmd_compare, "init": cmd_init,
            "export": cmd_export, "check": cmd_check, "tune": cmd_tune}


def _one_line_notices(message, category, filename, lineno, file=None, line=None):
    """tdbs's notices (the compiled backend falling back to Python) as one line each."""
    from .control import BackendNotice
    from .run_folder import RunFolderNotice

    if issubclass(category, (BackendNotice, RunFolderNotice)):
        return f"tdbs: note: {message}\n"
    return _default_format(message, category, filename, lineno, line)


def main(argv=None) -> int:
    import json
    import warnings

    from .provenance import COMMAND_VARIABLE

    argv = sys.argv[1:] if argv is None else list(argv)
    args = _parser().parse_args(argv)
    os.environ[COMMAND_VARIABLE] = json.dumps(["tdbs", *argv])  # recorded in each run
    warnings.formatwarning = _one_line_notices
    try:
        if args.command in COMMANDS:
            return COMMANDS[args.command](args)
        from .commands import commands

        return commands()[args.command].run(args)
    except TdbsError as exc:
        print(f"tdbs: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("tdbs: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. piped into head: the reader left, nothing to report
        sys.stderr.close()
        return 0
    except Exception as exc:  # a bug: one line, the traceback on request
        if os.environ.get("TDBS_DEBUG"):
            raise
        print(f"tdbs: internal error: {type(exc).__name__}: {exc} (a bug; set TDBS_DEBUG=1 "
              "for the traceback and please report it)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
