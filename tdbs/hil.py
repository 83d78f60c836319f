"""The real-time application, beside :mod:`tdbs.experiment` (``tdbs run``'s): a config's
controller in real time against a plant into a run folder (``tdbs hil``, :func:`run_hil`),
and a config's true plant served on the wall clock (``tdbs serve-plant``,
:func:`plant_server`). The wire, the I/O interface and the loop are :mod:`tdbs.realtime`'s;
the run is recorded as ``tdbs run`` records its own (:mod:`tdbs.recording`).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from .errors import RealtimeError
from .results import Result

__all__ = ["run_hil", "compare_offline", "plant_server", "ERROR_FIGURES"]

#: the tracking-error figures compared with the offline run's [m]
ERROR_FIGURES = ("max_error_m", "rms_error_m", "max_error_after_transient_m")


def run_hil(config, plant: str, out, *, force: bool = False, overrides=(), stop=None,
            on_open=None, offline: bool = True, plots=None, deadline: float = 0.5,
            timeout: int | None = None, priority: int | None = None,
            key: bytes | None = None) -> Result:
    """Run ``config``'s controller (built as ``tdbs run`` builds it, on the compiled backend
    when it is built) against the plant at ``plant`` (a URL of a registered scheme,
    :mod:`tdbs.realtime.adapters`: ``udp://HOST:PORT``), save the run folder ``out``
    (result.npz, summary.json with its ``realtime`` section, the plots and timing.png) and
    return the result.

    Args:
        offline: also simulate the config offline afterwards (``tdbs run``'s loop) and put
            its error figures over the same span beside the run's (``summary["offline"]``).
        on_open: called with the :class:`~tdbs.realtime.io.RobotIO` before the loop starts
            (``tdbs hil`` makes SIGINT and SIGTERM send zero voltage through it).
        deadline, timeout: as for :func:`~tdbs.realtime.run_loop` (timeout None: the
            defaults of this machine and scheduler, :mod:`tdbs.realtime.limits`).
        priority: run the loop under SCHED_FIFO at this priority
            (:func:`~tdbs.realtime.loop.set_priority`); None: the ordinary scheduler.
        key: the shared key (protocol version 2), or None.

    Raises:
        ArgumentError: ``plant`` is not a URL of a registered scheme (before anything runs).
        RealtimeError: the plant was lost, refused the session or tripped its watchdog
            (status ``lost``); raised after the periods run so far are saved.
    """
    from .realtime.adapters import adapter_for
    from .run_folder import model_files, writing

    adapter = adapter_for(plant)             # a usage error before the folder is touched
    reads = model_files(config.robot_path, config.source)
    with writing(out, force, reads) as out:   # the folder locked until the run is saved
        return _run(config, adapter, plant, out, reads, overrides, stop, on_open, offline,
                    plots, deadline, timeout, priority, key)


def _run(config, adapter, plant, out, reads, overrides, stop, on_open, offline, plots,
         deadline, timeout, priority, key) -> Result:
    from .experiment import build
    from .plots import plot_timing
    from .realtime.loop import run_loop, set_priority
    from .recording import record, save_run

    experiment = build(config)
    controller = experiment.controller
    io = adapter.open(plant, experiment.plant, key)
    if on_open is not None:
        on_open(io)
    sim = config.simulation
    scheduler = set_priority(priority)
    result = run_loop(controller, io, experiment.trajectory, duration=sim.duration,
                      robot=experiment.estimated, deadline=deadline, timeout=timeout,
                      max_error=sim.max_error, transient=sim.transient,
                      tolerance=sim.tolerance, stop=stop)
    summary = result.summary
    recorded = record(config, overrides, reads, label=" (real time)")
    bus = getattr(io, "report", None)         # the adapter's own link figures, if any
    recorded.update(plant_address=plant, realtime={**summary["realtime"],
                                                   "scheduler": scheduler,
                                                   **({"bus": bus} if bus else {})},
                    config=config.model_dump(exclude={"base_dir"}),
                    config_dir=config.base_dir)
    if offline and result.arrays["t"].size:
        recorded["offline"] = compare_offline(experiment, result)
    result.summary = summary = summary.replace(**recorded)

    def timing(staging, fmt):               # beside the plots of tdbs run
        plot_timing(result.arrays, Path(staging) / f"timing.{fmt}",
                    period=controller.period, title=summary["label"], format=fmt)

    save_run(result, experiment, out, False if not result.arrays["t"].size else plots,
             timing)
    if summary.status == "lost":
        raise RealtimeError(f"{summary.message}; zero voltage was sent, the "
                            f"{summary.steps} periods run are saved", file=out,
                            hint=getattr(io, "lost_hint",
                                         "check that 'tdbs serve-plant' (or the arm) runs and "
                                         "answers at --plant, and the machine's load"))
    return result


def compare_offline(experiment, result: Result) -> dict:
    """The offline run's error figures [m] of the same config (``tdbs run``'s loop, a fresh
    controller) over the span the real-time run covered, and the ratio of the real-time
    run's to them. With sensors in the config, of the X they measured (``of``: ``measured
    X``), as the real-time run's are of the X the arm sent."""

    from .experiment import build
    from .results import summarize

    summary = result.summary
    offline = build(experiment.config, experiment.backend).simulate()
    t, span = offline.arrays["t"], result.arrays["t"]
    half = 0.5 * experiment.controller.period
    keep = (t >= span[0] - half) & (t <= span[-1] + half)
    arrays = {k: v[keep] for k, v in offline.arrays.items()}
    measured = "x_meas" in arrays
    if measured:
        # the real-time run's errors are of the X the arm reported (its sensors, or the
        # forward kinematics of its encoders): the offline run's likewise, of the X its
        # sensors gave, not of the true X no arm reports
        p = 3 if experiment.plant.task.kind == "pose" else arrays["x_des"].shape[1]
        arrays["error_norm"] = np.linalg.norm(arrays["x_meas"][:, :p]
                                              - arrays["x_des"][:, :p], axis=1)
    figures = summarize(arrays, experiment.plant.u_max,
                        transient=experiment.config.simulation.transient_s)
    figures = {key: figures.get(key) for key in ERROR_FIGURES}
    figures["t_end_s"] = float(np.max(t[keep]))
    ratios = {key: (summary[key] / figures[key] if figures[key] and summary.get(key)
                    is not None else None) for key in ERROR_FIGURES}
    return {"status": offline.summary["status"], **figures, "ratio": ratios,
            "of": "measured X" if measured else "X"}


def plant_server(experiment, *, host="127.0.0.1", port=0, watchdog=None, sessions=0,
                 log_dir=None, out=sys.stderr, key: bytes | None = None, peers=None):
    """A server (bound, not serving yet: call
    :meth:`~tdbs.realtime.plant_server.PlantServer.serve`) of an
    :class:`~tdbs.experiment.Experiment`'s true plant: its engine, amplifier, sensors and
    start state, as ``tdbs run`` simulates it; ``key``, ``peers``: see
    :class:`~tdbs.realtime.plant_server.PlantServer`."""
    from .experiment import build_sensors
    from .realtime.plant_server import PlantServer
    from .sim.simulate import make_plant

    config = experiment.config
    robot, period = experiment.plant, config.controller.period
    substeps = config.substeps

    def make():
        plant = make_plant(robot, period / substeps, config.amplifier_saturation,
                           experiment.backend, config.plant.engine, config.plant.options,
                           experiment.payload)
        dq0 = np.zeros(robot.n) if experiment.dq0 is None else experiment.dq0
        plant.reset(0.0, experiment.q0, dq0)
        sensors = build_sensors(config, robot)
        if sensors is not None:         # as simulate sets them up
            sensors.attach(plant)
            sensors.reset(plant.q, plant.dq)
        return plant, sensors

    return PlantServer(make, robot, period, substeps=substeps, host=host, port=port,
                       watchdog=watchdog, sessions=sessions, log_dir=log_dir, out=out,
                       key=key, peers=peers)
