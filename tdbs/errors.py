"""Errors of tdbs: one base class, named subclasses that carry where the problem is.

Every error a user can cause is a :class:`TdbsError`. It names the file, the key path, the
joint or the time it concerns, says how to fix it, and carries the exit code that the
command line returns for it (see ``docs/troubleshooting.md``).
"""

from __future__ import annotations

import re

__all__ = [
    "TdbsError",
    "ConfigError",
    "RobotModelError",
    "FrameNotFound",
    "TaskError",
    "SingularJacobian",
    "OutputExists",
    "ReplayError",
    "ContinueError",
    "ArgumentError",
    "ArgumentTypeError",
    "ControllerInputError",
    "ParameterLocked",
    "KernelError",
    "OutputError",
    "FolderLocked",
    "OutputIsInput",
    "IncompleteRun",
    "RealtimeError",
    "BackendNotice",
    "RunNotice",
    "IdentificationError",
    "PoorFit",
    "EXIT_CODES",
    "STATUS_EXIT",
    "EXIT_OK",
    "EXIT_INTERNAL",
    "EXIT_FAILED_CASES",
    "EXIT_CHECK_FAILED",
    "EXIT_TUNE_INFEASIBLE",
    "EXIT_INTERRUPTED",
    "status_exit",
]


#: a quoted value longer than this many characters is cut in a message (QUOTE_KEPT kept)
QUOTE_LIMIT, QUOTE_KEPT = 80, 60
#: a quoted name or value: no blank (prose's apostrophes are not quotes) and no '/' (a path
#: is kept whole: it says where the file is)
_QUOTED = re.compile(r"""(['"])([^'"\s/]{""" + str(QUOTE_LIMIT + 1) + r""",})\1""")


def clip_quotes(text):
    """``text`` with each quoted name or value ('…' or "…": no blank, no '/') longer than
    :data:`QUOTE_LIMIT` cut to its first :data:`QUOTE_KEPT` characters and "…": a name or
    value a user's file gives is quoted in an error, never echoed whole (a 5000-character
    name is still a short line); paths are kept whole."""
    if not isinstance(text, str):
        return text
    return _QUOTED.sub(lambda m: f"{m[1]}{m[2][:QUOTE_KEPT]}…{m[1]}", text)


def _clip(name):
    """A key path or joint name, cut as :func:`clip_quotes` cuts a quoted value."""
    if isinstance(name, str) and len(name) > QUOTE_LIMIT:
        return name[:QUOTE_KEPT] + "…"
    return name


class TdbsError(Exception):
    """Base of every tdbs error.

    Attributes:
        message: what is wrong.
        file: the file it concerns, if any.
        key: the key path in that file (``controller.rho``), if any.
        joint: the joint name, if any.
        time: the simulated time [s], if any.
        hint: how to fix it.
    """

    exit_code = 1

    def __init__(self, message, *, file=None, key=None, joint=None, time=None, hint=None):
        message, hint = clip_quotes(message), clip_quotes(hint)
        super().__init__(message)
        self.message = message
        self.file = None if file is None else str(file)
        self.key = _clip(key)
        self.joint = _clip(joint)
        self.time = time
        self.hint = hint

    def __str__(self) -> str:
        where = []
        if self.file:
            where.append(self.file)
        if self.key:
            where.append(f"key '{self.key}'")
        if self.joint:
            where.append(f"joint '{self.joint}'")
        if self.time is not None:
            where.append(f"t = {self.time:.4f} s")
        text = (": ".join(where) + ": " if where else "") + self.message
        if self.hint:
            text += f" ({self.hint})"
        return text


class ConfigError(TdbsError):
    """A run configuration, override or YAML file is wrong."""

    exit_code = 3


class RobotModelError(TdbsError):
    """A URDF, robot description or actuator file cannot give a physical model."""

    exit_code = 4


class FrameNotFound(RobotModelError):
    """The task frame does not exist; the message lists the frames that do."""


class TaskError(TdbsError):
    """The task cannot be done: the path leaves the workspace, or the start is off the path."""

    exit_code = 5


class SingularJacobian(TdbsError):
    """The inverse-Jacobian strategy met a singular (or nearly singular) estimated Jacobian."""

    exit_code = 10

    @classmethod
    def of_inverse(cls, rcond: float, limit: float, t: float) -> SingularJacobian:
        """The error of the inverse strategy at time ``t`` [s], where Ĵ's reciprocal condition
        number ``rcond`` is below ``limit`` (the Python and the compiled law raise it)."""
        return cls(f"estimated Jacobian is singular (reciprocal condition number {rcond:.2e} < "
                   f"{limit:.0e}); the inverse law (34) cannot pass this point", time=t,
                   hint="use the transpose law (36) or 'dls' for paths through singular points")


class OutputExists(TdbsError):
    """An earlier run's folder would be overwritten."""

    exit_code = 6


class ReplayError(TdbsError):
    """A run cannot be replayed: no result file, no robot model, no samples, or no viewer."""

    exit_code = 7


class ContinueError(TdbsError):
    """A run folder cannot be continued: no checkpoint, or nothing left to run."""

    exit_code = 8


class ArgumentError(TdbsError, ValueError):
    """A Python call was given a wrong argument (a negative duration, a q0 of the wrong
    length, a non-finite value, a trajectory that returns the wrong shapes): the message
    names the argument. A ValueError too, for callers that catch those."""

    exit_code = 9


class ArgumentTypeError(ArgumentError, TypeError):
    """An argument of the wrong type (a robot that is not a :class:`~tdbs.model.Robot`) or
    an unknown keyword: the message names it. A TypeError (and ValueError) too."""


class ControllerInputError(ArgumentError):
    """A ``reset``/``step`` argument has the wrong length, is not numeric, or is not finite.

    Raised by :class:`~tdbs.control.Controller` before any backend runs, so every backend
    gives the same error for the same call."""

    exit_code = 9


class ParameterLocked(TdbsError, AttributeError):
    """A controller parameter was set after the controller was built: parameters are fixed
    when it is built, so every backend runs the gains it reports."""

    exit_code = 9


class KernelError(TdbsError):
    """The optional compiled backend cannot be built or loaded (``tdbs kernel build``)."""

    exit_code = 13


class OutputError(TdbsError):
    """Results cannot be written: the output path is a file, the folder is read-only, the
    disk is full or a file-size limit is hit. Nothing of an earlier run is lost."""

    exit_code = 14


class OutputIsInput(OutputError):
    """The output folder is one the command reads from, or holds one (the nominal robot's
    folder, ``robots/`` around it, the config's folder): tdbs never writes among its own
    inputs (tdbs.run_folder.not_an_input). Nothing is written."""


class FolderLocked(OutputError):
    """Another tdbs process (named by pid, host and start time) is writing the run or study
    folder: two writers never share one (tdbs.run_folder)."""

    exit_code = 18


class IncompleteRun(TdbsError):
    """A run folder does not hold one whole run: its save was cut short (or a file changed
    since), so its files do not match its manifest.json (tdbs.run_folder)."""

    exit_code = 19


class RealtimeError(TdbsError):
    """A real-time loop stopped for its link to the arm (``tdbs hil``, ``tdbs serve-plant``):
    the plant stopped answering or ended the session, its watchdog tripped, or the two ends
    do not agree (joints, period, address). Zero voltage was sent first; the periods run so
    far are saved."""

    exit_code = 20


class IdentificationError(TdbsError):
    """A log cannot be identified from (``tdbs identify``, docs/identification.md): too short,
    NaN, time not increasing, a missing column, joint names that do not match the nominal
    robot's, a voltage column in another unit, a ROS 2 bag without the topic, message type or
    joint asked for, an excitation that leaves a parameter unseen, or a known payload that
    does not fix the scale K₁. Nothing is written."""

    exit_code = 21


class PoorFit(IdentificationError):
    """``tdbs identify``: the fit does not predict its held-out data (a held-out NRMSE above
    :data:`tdbs.identify.identification.POOR_FIT`); the line names the joints, the figures
    and the likely causes. Nothing is written unless ``--accept-poor-fit``."""


class RunNotice(UserWarning):
    """Not an error: how a run differs from what its config literally says (a duration that
    is not a whole number of control periods ends at the nearest whole one). One line; the
    command line prints it as ``tdbs: note: ...``."""


class BackendNotice(UserWarning):
    """Not an error: the compiled backend cannot run something (it lacks a feature, or the
    built module is damaged), so the Python code runs it (same results, slower). One line;
    the command line prints it as ``tdbs: note: ...``."""


#: Exit codes of the ``tdbs`` command, also listed in docs/troubleshooting.md.
EXIT_CODES = {
    0: "success (run status 'ok')",
    1: "internal error (a bug: please report it with the traceback)",
    2: "command-line usage error",
    3: "configuration error (ConfigError)",
    4: "robot model error (RobotModelError, FrameNotFound)",
    5: "task error (TaskError): unreachable path or start off the path",
    6: "output folder exists (OutputExists): pass --force to overwrite",
    7: "replay error (ReplayError): the run or its robot cannot be shown",
    8: "continue error (ContinueError): the run folder cannot be continued",
    9: "misuse from Python: a wrong argument (ArgumentError), controller input "
       "(ControllerInputError) or a locked parameter (ParameterLocked)",
    10: "run stopped at a singular Jacobian (status 'singular'); results so far saved",
    11: "run diverged (status 'diverged'); results so far saved",
    12: "sweep finished with failed cases (see the table)",
    13: "the compiled kernel cannot be built or loaded (KernelError)",
    14: "results cannot be written (OutputError): not a folder, read-only, disk full; or "
        "the output folder is one the command reads from, or holds one (OutputIsInput)",
    15: "run off track (status 'off_track'): it ran to the end, but the error after the "
        "transient exceeds simulation.tolerance; results saved",
    16: "tdbs check: a margin is negative (the table says which: the time-delay estimate, "
        "the voltage budget, a singular point, ...); tdbs run is not stopped by it",
    17: "tdbs tune: no trial kept the constraints (a period at the voltage limit, or a run "
        "that did not end ok); the table of trials is written",
    18: "the folder is being written by another tdbs (FolderLocked): the error names its pid "
        "and host",
    19: "incomplete run (IncompleteRun): the folder's files do not match its manifest.json "
        "(a save cut short); re-run it",
    20: "real-time loop stopped (RealtimeError): the plant was lost, stale or refused the "
        "session, or its watchdog tripped; zero voltage sent first, periods so far saved",
    21: "tdbs identify: a log cannot be identified from (IdentificationError): too short, "
        "NaN, time not increasing, missing or mis-named columns, voltages in another unit, "
        "a ROS 2 bag without the topic, message type or joint asked for, an excitation "
        "that leaves parameters unseen (named), or a known payload that does not fix the "
        "scale (its runs named), or a fit that does not predict its held-out data "
        "(PoorFit: --accept-poor-fit keeps it); nothing is written; or "
        "tdbs check: an identified folder's identification.json cannot be read",
    130: "run interrupted (SIGINT/SIGTERM, status 'interrupted'); results so far saved",
}

#: the exit codes the commands return themselves (not an error's ``exit_code``)
EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_FAILED_CASES = 12
EXIT_CHECK_FAILED = 16
EXIT_TUNE_INFEASIBLE = 17
EXIT_INTERRUPTED = 130

#: a run's status → the exit code of ``tdbs run`` / ``tdbs continue`` (:data:`EXIT_CODES`)
STATUS_EXIT = {"ok": EXIT_OK, "singular": SingularJacobian.exit_code, "diverged": 11,
               "off_track": 15, "interrupted": EXIT_INTERRUPTED,
               "lost": RealtimeError.exit_code}


def status_exit(status: str) -> int:
    """The exit code of a run that ended with ``status`` (1, a bug, for a status unknown)."""
    return STATUS_EXIT.get(status, EXIT_INTERNAL)
