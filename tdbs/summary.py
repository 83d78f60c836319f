"""The summary of a run: a frozen, typed record of what a run did, saved as ``summary.json``.

:class:`RunSummary` holds the figures tdbs computes (status, errors, voltages, times) as typed
attributes, and every key of ``summary.json`` (the config, the provenance, the pieces of a
continued run, ...) in its JSON view. It is read by attribute (``summary.status``,
``summary.max_error_m``); the JSON view also reads as a mapping (``summary["status"]``,
``summary.get("robot")``), which is what ``summary.json`` holds, key for key: code written
against the dict summaries of earlier versions reads it unchanged (it cannot write into it:
:meth:`RunSummary.replace` makes a changed copy). A continued run's summary is
:meth:`RunSummary.merge` of the earlier one and the new piece.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, fields
from types import MappingProxyType
from typing import Any

__all__ = ["RunSummary"]


@dataclass(frozen=True, eq=False)   # equal as mappings: JSON view to JSON view (or a dict)
class RunSummary(Mapping):
    """What a run did (SI units). A field is None when the run did not give it (no samples:
    no error figures; a run not made by a config: no robot path).

    Attributes:
        status: ``ok``, ``off_track``, ``singular``, ``diverged``, ``interrupted`` or, for a
            real-time run, ``lost`` (:data:`tdbs.results.STATUSES`); message: why, when not
            ok; judged_over: what the status judged (``after_transient``, or ``whole_run``
            for a run no longer than its transient).
        steps: samples logged; duration_s: simulated time [s]; wall_time_s: the time it
            took [s]; real_time_factor: their ratio.
        max_error_m, rms_error_m, final_error_m: ‖X − X_d‖ [m]; max_error_after_transient_m
            the largest after ``transient_s`` [s]; tolerance_m: the largest after the
            transient a run may keep and be ``ok``.
        max_abs_u_V: per joint [V]; saturation_fraction: of the periods with a drive at
            ±u_max.
        backend: which implementation ran the controller and the plant.
        robot: the robot's name.
    """

    status: str = "ok"
    message: str = ""
    steps: int = 0
    duration_s: float | None = None
    wall_time_s: float | None = None
    real_time_factor: float | None = None
    max_error_m: float | None = None
    rms_error_m: float | None = None
    final_error_m: float | None = None
    max_error_after_transient_m: float | None = None
    transient_s: float | None = None
    tolerance_m: float | None = None
    judged_over: str | None = None
    max_abs_u_V: tuple[float, ...] | None = None
    saturation_fraction: float | None = None
    backend: Mapping[str, str] | None = None
    robot: str | None = None
    #: the JSON view: every key of summary.json, in its order
    json: Mapping[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def from_json(cls, data: Mapping) -> RunSummary:
        """The summary of a ``summary.json`` (or of a dict of the same keys)."""
        if isinstance(data, RunSummary):
            return data
        data = dict(data)
        typed = {f.name: data[f.name] for f in fields(cls)
                 if f.name != "json" and data.get(f.name) is not None}
        if "max_abs_u_V" in typed:
            typed["max_abs_u_V"] = tuple(typed["max_abs_u_V"])
        if "backend" in typed:
            typed["backend"] = MappingProxyType(dict(typed["backend"]))
        return cls(**typed, json=MappingProxyType(data))

    def to_json(self) -> dict:
        """The JSON view as a new dict (what summary.json holds)."""
        return dict(self.json)

    def __reduce__(self):              # pickled (to a worker, a deep copy) as its JSON view
        return (RunSummary.from_json, (self.to_json(),))

    def replace(self, **changes) -> RunSummary:
        """A copy with some keys set (new ones too)."""
        return RunSummary.from_json({**self.json, **changes})

    # --- the JSON view, read as a mapping ----------------------------------------------------
    def __getitem__(self, key: str):
        return self.json[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self.json)

    def __len__(self) -> int:
        return len(self.json)

    def __getattr__(self, name: str):
        # keys beyond the typed ones (orientation errors, config, provenance, pieces, ...)
        if name != "json" and not name.startswith("_"):
            json = self.__dict__.get("json", {})
            if name in json:
                return json[name]
        raise AttributeError(f"the run summary has no '{name}'")

    @classmethod
    def merge(cls, earlier: Mapping, piece: Mapping, figures: Mapping, *, status: str,
              message: str, times, judged_over: str | None = None) -> RunSummary:
        """The summary of a continued run: the earlier run's settings (overrides, label,
        robot, q0), the figures of the whole run (``figures``, of
        :func:`~tdbs.results.summarize`), the status judged on the whole run, the wall time
        summed over the pieces, and what ran from the last piece (backend, config,
        provenance). ``times``: the sample times [s] of the earlier run and of the piece."""
        earlier, piece = cls.from_json(earlier), cls.from_json(piece)
        pieces = earlier.get("pieces") or [_piece(earlier, times[0])]
        pieces = [*pieces, _piece(piece, times[1])]
        out = {key: earlier[key] for key in ("overrides", "label", "robot", "robot_path",
                                            "q0_rad") if key in earlier}
        out.update(status=status, message=message, tolerance_m=piece.tolerance_m,
                   judged_over=judged_over)
        out.update(figures)
        wall = sum(p["wall_time_s"] for p in pieces)
        out["wall_time_s"] = wall
        out["real_time_factor"] = out["duration_s"] / wall if wall > 0 else None
        for key in ("backend", "robot", "joints", "joint_units", "task", "robot_path",
                    "robot_arm", "config", "config_dir", "provenance"):  # the last piece's
            if key in piece:
                out[key] = piece[key]
        out["pieces"] = pieces
        return cls.from_json(out)


def _piece(summary: RunSummary, t) -> dict:
    """One piece of a continued run: its first and last sample times [s], status and wall
    time [s]."""
    return {"t_start_s": float(t[0]) if len(t) else None,
            "t_end_s": float(t[-1]) if len(t) else None,
            "status": summary.get("status"), "wall_time_s": summary.get("wall_time_s", 0.0)}
