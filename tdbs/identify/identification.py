r"""``tdbs identify`` as a function: logs and a nominal robot in, an identified robot folder out.

:func:`identify` reads and checks every log (:mod:`tdbs.identify.logs`), filters it, keeps the
last ``held_out`` of each out of the fit, fits (:mod:`tdbs.identify.fit`), fixes the scale
(:data:`SCALES`), builds the robot folder (:mod:`tdbs.identify.writer`) and loads it back as a
:class:`~tdbs.model.robot.Robot` (so what is written is known to load), then predicts the
held-out data: the voltages u = (D̂ q̈ + ĥ)/K̂ and the accelerations q̈ = D̂⁻¹(K̂ u − ĥ), each
against the filtered log by its NRMSE (RMS of the error over the standard deviation of the
measured signal, per joint). :meth:`Identification.write` writes the folder with
``identification.json`` and ``fit.png``, whole or not at all.
"""

from __future__ import annotations

import json
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import IdentificationError
from ..run_folder import run_files
from .fit import Fit, fit, predict_voltages
from .logs import filtered, read_log
from .regressor import INERTIAL, kappa_of, layout, static_shape
from .rosbag import POSITIONS_TOPIC, VOLTAGES_TOPIC
from .writer import robot_texts, write_folder

__all__ = ["Identification", "identify", "SCALES"]

#: a fit is poor when a joint's held-out NRMSE exceeds this [-]: of the voltage u (what the
#: model is fitted to), or of the acceleration q̈ on the samples where the joint moves (what
#: the controller's D̂ and ĥ predict). On the shipped elbow without its disturbance T_d,
#: 20 s of excitation give 0.2 % / 1.3 %; with it (as docs/identification.md's steps run it)
#: 21 % and 63 % on joint 1 (docs/identification.md, "A fit that does not predict")
POOR_FIT = {"voltage": 0.10, "acceleration_moving": 0.25}

#: how the common factor K₁ is fixed
SCALES = {"datasheet": "K₁ of the nominal's actuator file (Km/(r R), a datasheet)",
          "payload": "K₁ = 1/λ fitted with the runs that carry a known payload on the last "
                     "link (its torque's coefficient, tdbs/identify/payload.py)"}


@dataclass(frozen=True, kw_only=True)
class Identification:
    """What :func:`identify` found (a frozen value, built by keyword).

    Attributes:
        robot: the identified arm (loaded from the files it writes).
        nominal: the robot the fit started from.
        fit: the fit (φ scaled by 1/K₁, its covariance, what was seen).
        K1: the scale [N·m/V]; scale: how it was fixed (a key of :data:`SCALES`);
            K1_std: its standard deviation [N·m/V] (None from the datasheet: taken as
            exact); payload: the known payload (:class:`~tdbs.identify.payload.Payload`)
            or None.
        K: the identified K_i [N·m/V].
        nrmse_voltage, nrmse_acceleration: per joint, on the held-out data [-].
        nrmse_acceleration_moving: the same on the held-out samples where the joint moves
            at least ``min_speed`` (a slow joint's q̈ is where a friction model of q̇ misses
            most: docs/identification.md) [-].
        held_out: the held-out samples (:class:`~tdbs.identify.logs.Samples`), with
            ``predicted_u`` and ``predicted_ddq``.
        files: the robot folder's files, name → text.
        settings: the filter and fit settings, for the report.
    """

    robot: object
    nominal: object
    fit: Fit
    K1: float
    scale: str
    K: np.ndarray
    nrmse_voltage: np.ndarray
    nrmse_acceleration: np.ndarray
    held_out: list
    predicted_u: list
    predicted_ddq: list
    files: dict
    settings: dict = field(default_factory=dict)
    nrmse_acceleration_moving: np.ndarray | None = None
    K1_std: float | None = None
    payload: object = None

    def poor_fit(self) -> list[str]:
        """The held-out figures above :data:`POOR_FIT`, one phrase each ("joint1: u 21.1 %
        (> 10 %)"); empty for a fit that predicts its held-out data."""
        out = []
        for i, joint in enumerate(self.fit.layout.joints):
            for what, label, values in (
                    ("voltage", "u", self.nrmse_voltage),
                    ("acceleration_moving", "q̈ (moving)", self.nrmse_acceleration_moving)):
                if values is not None and not values[i] <= POOR_FIT[what]:
                    out.append(f"{joint}: {label} {100 * values[i]:.1f} % "
                               f"(> {100 * POOR_FIT[what]:.0f} %)")
        return out

    def poor_fit_error(self):
        """The :class:`~tdbs.errors.PoorFit` naming what is poor and the likely causes, or
        None."""
        from ..errors import PoorFit

        poor = self.poor_fit()
        if not poor:
            return None
        return PoorFit(
            f"the fit does not predict its held-out data (NRMSE {'; '.join(poor)}): likely "
            f"{likely_causes(self.settings.get('logs', []), self.nominal)}; nothing written",
            hint="pass --accept-poor-fit (accept_poor_fit=True) to write it anyway")

    def figures_text(self) -> str:
        """How ``fit.png`` and the NRMSE figures were made (printed, and kept in
        ``identification.json``)."""
        s = self.settings
        return (f"held out: the last {100 * s.get('held_out', 0):.0f} % of each log, not "
                f"fitted; measured: the log filtered (Butterworth order "
                f"{s.get('filter_order')}, {s.get('cutoff_Hz'):g} Hz, forwards and "
                f"backwards), q̈ by central differences; u the applied voltage, or "
                f"R i + K_b q̇/r of the logged motor currents (Present Current) where "
                f"the log has them; predicted: u = (D̂ q̈ + ĥ)/K̂ and "
                f"q̈ = D̂⁻¹(K̂ u − ĥ) of the identified model; NRMSE = RMS(predicted − "
                f"measured) / std(measured), per joint")

    def scale_text(self) -> str:
        """How K₁ was fixed, for the command's first line."""
        if self.scale == "payload":
            return (f"scale from the payload run: K1 = {self.K1:.4g} ± {self.K1_std:.2g} "
                    f"N·m/V (the nominal's {self.nominal.drives.K[0]:.4g})")
        return f"scale K1 = {self.K1:.4g} N·m/V from the datasheet (the nominal's actuator file)"

    @property
    def phi_physical(self) -> np.ndarray:
        """φ in physical units: the link and drive parameters times K₁ (κ unchanged)."""
        return _physical(self.fit.layout, self.fit.phi, self.K1)

    def parameters(self) -> dict:
        """name → {value, std, nominal, seen} in physical units (SI)."""
        lay = self.fit.layout
        std = _physical(lay, self.fit.std, self.K1)
        nominal = _physical(lay, self.fit.phi_nominal, self.K1)
        return {name: {"value": float(v), "std": None if not np.isfinite(s) else float(s),
                       "nominal": float(n0), "seen": round(float(seen), 4)}
                for name, v, s, n0, seen in zip(lay.names, self.phi_physical, std, nominal,
                                                self.fit.seen, strict=True)}

    def summary_lines(self) -> list[str]:
        """One line per joint: K, I_a, B_v, F_s with their standard deviations, and the
        held-out NRMSE."""
        lay, p = self.fit.layout, self.parameters()
        lines = []
        for i, joint in enumerate(lay.joints):
            def show(what, unit, joint=joint):
                e = p[f"{joint}.{what}"]
                s = "" if e["std"] is None else f" ± {e['std']:.2g}"
                return f"{what} {e['value']:.4g}{s} {unit}"
            kappa = p.get(f"{joint}.kappa")
            k_text = (f"K {self.K[i]:.4g}" + (f" ± {kappa['std'] * self.K1:.2g}"
                                               if kappa and kappa["std"] else "") + " N·m/V")
            lines.append(f"{joint}: {k_text}, {show('Ia', 'kg·m²')}, "
                         f"{show('Bv', 'N·m·s/rad')}, {show('Fs', 'N·m')}; held-out NRMSE "
                         f"u {100 * self.nrmse_voltage[i]:.1f} %, q̈ "
                         f"{100 * self.nrmse_acceleration[i]:.1f} %")
        return lines

    def report(self) -> dict:
        """The content of ``identification.json``."""
        lay = self.fit.layout
        T = _physical(lay, np.ones(lay.size), self.K1)        # scaled φ → SI units
        links = {}
        for link in lay.links:
            links[link] = {p: self.parameters()[f"{link}.{p}"] for p in INERTIAL}
        return {
            "format": 1,
            "nominal": (self.nominal.origin or {}).get("robot_path", self.nominal.name),
            "scale": self._scale_report(),
            "K_N_m_per_V": dict(zip(lay.joints, map(float, self.K), strict=True)),
            "parameters": self.parameters(),
            "links": links,
            "base_parameters": self.fit.base,
            "unseen": self.fit.unseen,
            "rank": self.fit.rank, "parameters_count": lay.size,
            "condition_number": self.fit.condition,
            "residual_std_V": dict(zip(lay.joints, map(float, self.fit.sigma), strict=True)),
            "held_out_nrmse": {"voltage": dict(zip(lay.joints, map(float, self.nrmse_voltage),
                                                   strict=True)),
                               "acceleration": dict(zip(lay.joints,
                                                        map(float, self.nrmse_acceleration),
                                                        strict=True)),
                               "acceleration_moving": dict(zip(
                                   lay.joints, map(float, self.nrmse_acceleration_moving),
                                   strict=True))},
            # of the parameters above in their units (SI), in the order of "parameters"
            "covariance": (self.fit.cov * np.outer(T, T)).tolist(),
            "settings": self.settings,
            "figures": self.figures_text(),
            "poor_fit": {"threshold": POOR_FIT, "above": self.poor_fit()},
            "files": sorted([*self.files, "identification.json", "fit.png"]),
            "units": "SI: kg, kg·m (m·c), kg·m² (inertia about the joint frame's origin), "
                     "N·m·s/rad (Bv), N·m (Fs, c), N·m/V (K); kappa = K_i/K_1 [-]",
        }

    def _scale_report(self) -> dict:
        out = {"how": self.scale, "meaning": SCALES[self.scale], "K1_N_m_per_V": self.K1,
               "K1_std_N_m_per_V": self.K1_std,
               "K1_nominal_N_m_per_V": float(self.nominal.drives.K[0]),
               "note": "the parameters' std and covariance are given K1: its own spread "
                       "scales every K, inertia and friction by one common factor and does "
                       "not enter K^-1 D"}
        if self.payload is not None:
            out["payload"] = {"mass_kg": self.payload.mass,
                              "com_m": self.payload.com.tolist(),
                              "inertia_kg_m2": self.payload.inertia.tolist(),
                              "frame": self.fit.layout.links[-1],
                              "logs": self.settings.get("payload_logs", [])}
        return out

    def write(self, out, force: bool = False, accept_poor_fit: bool = False) -> Path:
        """The robot folder with ``identification.json`` and ``fit.png``, whole or not at
        all, never over what it reads: the nominal's files and the logs
        (:func:`~tdbs.identify.writer.write_folder`).

        Raises:
            PoorFit: the fit does not predict its held-out data (:meth:`poor_fit`), unless
                ``accept_poor_fit``.
        """
        poor = self.poor_fit_error()
        if poor is not None and not accept_poor_fit:
            raise poor
        files = dict(self.files)
        files["identification.json"] = json.dumps(self.report(), indent=1) + "\n"
        files["fit.png"] = self.plot()
        return write_folder(out, files, force, reads=self.reads())

    def reads(self) -> list[str]:
        """The files the identification read: the nominal's (robot.yaml, URDF, actuator
        file) and the logs."""
        from ..run_folder import model_files

        nominal = (self.nominal.origin or {}).get("robot_path")
        files = list(model_files(nominal)) if nominal else []
        if getattr(self.nominal, "urdf", None):
            files.append(str(self.nominal.urdf))
        return files + list(self.settings.get("logs", [])) + list(
            self.settings.get("payload_logs", []))

    def plot(self) -> bytes:
        """fit.png: per joint, the held-out voltage and acceleration, measured against
        predicted."""
        import io
        import textwrap

        from ..plots import figure, legend

        lay = self.fit.layout
        fig, axes = figure((11, 1.9 * lay.n + 0.8), nrows=lay.n, ncols=2, squeeze=False,
                           sharex=True)
        fig.set_layout_engine("tight", rect=(0, 0.06, 1, 1))
        s, u, a = self.held_out[0], self.predicted_u[0], self.predicted_ddq[0]
        for i, joint in enumerate(lay.joints):
            for ax, measured, predicted, unit, nrmse in (
                    (axes[i, 0], s.u[:, i], u[:, i], "u [V]", self.nrmse_voltage[i]),
                    (axes[i, 1], s.ddq[:, i], a[:, i], "q̈ [rad/s²]",
                     self.nrmse_acceleration[i])):
                ax.plot(s.t, measured, lw=1.0, label="measured (filtered)")
                ax.plot(s.t, predicted, lw=1.0, ls="--", label="predicted")
                ax.set_ylabel(f"{joint}\n{unit}", fontsize=8)
                ax.set_title(f"NRMSE {100 * nrmse:.1f} %", fontsize=8, loc="right")
        for ax in axes[-1]:
            ax.set_xlabel("t [s]")
        legend(axes[0, 0], fontsize=7)
        fig.suptitle(f"{self.robot.name}: held-out data ({Path(s.source).name})", fontsize=10)
        fig.text(0.01, 0.01, textwrap.fill(self.figures_text(), 160), fontsize=6.5,
                 va="bottom")
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=90)
        return buffer.getvalue()


def likely_causes(logs, nominal) -> str:
    """The likely causes of a poor fit, most specific first: a tdbs run among ``logs`` made
    with its plant's disturbance T_d (a torque the model does not have), then the general
    ones."""
    causes = []
    for log in logs:
        where = run_files(log, check=False) if Path(log).is_dir() else None
        if where is None:               # a bag or a CSV: no config recorded
            continue
        try:
            summary = json.loads((where / "summary.json").read_text(encoding="utf-8"))
            factor = float(summary["config"]["plant"]["disturbance"])
        except (OSError, ValueError, KeyError, TypeError):
            continue
        times = np.linspace(0.0, 10.0, 41)
        if factor > 0 and any(np.any(nominal.drives.disturbance_torque(float(t)))
                              for t in times):
            causes.append(f"{log} was run with the plant's disturbance T_d (plant.disturbance "
                          f"= {factor:g}), a torque the model does not have: run the "
                          "excitation with --set plant.disturbance=0")
    causes += ["an unmodelled torque in the log (a disturbance T_d, a payload, a contact)",
               "friction the model does not have (stiction, Stribeck)",
               "too little excitation (a longer tdbs excite --duration)"]
    return ", or ".join(causes)


def _physical(lay, values, K1) -> np.ndarray:
    out = np.asarray(values, dtype=float) * K1
    for i in range(1, lay.n):
        k = lay.ratio_index(i)
        if k is not None:
            out[k] = values[k]
    return out


def nrmse(measured, predicted) -> np.ndarray:
    """Per column: RMS(predicted − measured) / std(measured) [-]."""
    err = np.sqrt(np.mean((predicted - measured) ** 2, axis=0))
    return err / np.maximum(measured.std(axis=0), 1e-300)


def identify(logs, nominal, *, cutoff: float = 20.0, order: int = 4, held_out: float = 0.2,
             ratios: bool = False, allow_unseen: bool = False, joint_map=None,
             scale: str | None = None, name: str | None = None,
             min_speed: float = 0.05, payload=None, payload_logs=(), current: bool = True,
             positions_topic: str = POSITIONS_TOPIC,
             voltages_topic: str = VOLTAGES_TOPIC) -> Identification:
    """Identify the arm of ``logs`` (paths) from the ``nominal`` robot (a Robot, or what
    :func:`tdbs.load_robot` takes).

    Args:
        cutoff: the zero-phase low-pass filter's cut-off [Hz] (:mod:`tdbs.identify.logs`).
        order: its Butterworth order.
        held_out: the fraction at the end of each log kept out of the fit, to test on.
        ratios: identify K_i/K₁ too (default: every K_i the nominal's, a datasheet's; with
            ratios K̂⁻¹D̂ is as good, but a distal joint's K_i, and so its friction in N·m,
            can be poorly seen: docs/identification.md).
        allow_unseen: keep the nominal's values where the excitation sees nothing, rather
            than stop.
        joint_map: log joint name → nominal joint name.
        positions_topic, voltages_topic: a ROS 2 bag's topics, both
            ``sensor_msgs/msg/JointState``: ``position`` [rad] and ``effort`` holding the
            applied voltage [V] (:mod:`tdbs.identify.rosbag`).
        scale: how K₁ is fixed (:data:`SCALES`); default ``payload`` when ``payload_logs``
            are given, else ``datasheet``.
        name: the identified robot's name (default ``<nominal>_identified``).
        min_speed: joint i's samples at |q̇_i| below it [rad/s] are left out of the fit
            (where dry friction may stick: :mod:`tdbs.identify.fit`, step 1).
        payload: the known payload the ``payload_logs`` were recorded with
            (:class:`~tdbs.identify.payload.Payload`, or a mapping of its fields ``mass``
            [kg], ``com`` [m], ``inertia`` [kg·m²]); it fixes K₁.
        payload_logs: the runs with that payload on the last link (as ``logs``).
        current: take each log's motor currents (Present Current), when it has them, as the
            input in place of the applied voltage: u = R i + K_b q̇ / r with the nominal's
            R, K_b, r (:mod:`tdbs.identify.logs`); False: the applied voltage always.

    Raises:
        IdentificationError: a bad log, a poor excitation or a payload that does not fix K₁
            (see :mod:`tdbs.identify.logs` and :mod:`tdbs.identify.fit`).
    """
    from ..model import load_robot

    payload_logs = [str(p) for p in payload_logs]
    scale, payload = _checked(scale, payload, payload_logs, min_speed, held_out)
    robot = nominal if hasattr(nominal, "drives") else load_robot(nominal)
    logs = [str(p) for p in logs]
    if not logs and not payload_logs:
        raise IdentificationError("no log given")
    lay = layout(robot, ratios)
    read = [read_log(p, robot.joint_names, robot.u_max, joint_map, positions_topic,
                     voltages_topic) for p in [*logs, *payload_logs]]
    motors = [d.motor for d in robot.drives.drives]
    electrical = ([m.R for m in motors], [m.Kb / m.r for m in motors]) if current else None
    parts = [filtered(log, cutoff, order, friction=lambda dq: static_shape(lay, dq),
                      electrical=electrical).split(held_out) for log in read]
    loaded = [None] * len(logs) + [payload] * len(payload_logs)
    fits, held = [a for a, _ in parts], [b for _, b in parts]
    result = fit(robot, lay, fits, allow_unseen=allow_unseen, sources=logs + payload_logs,
                 min_speed=min_speed,
                 payload_torques=_torques(robot, lay, loaded, fits) if payload else None,
                 payload_sources=payload_logs)
    K1, K1_std = _scale(robot, result, payload)
    K = K1 * kappa_of(lay, result.phi, robot.drives.K / robot.drives.K[0])
    files = robot_texts(robot, lay, _physical(lay, result.phi, K1), K,
                        name=name or f"{robot.name}_identified",
                        note=f" from {len(logs) + len(payload_logs)} log(s), nominal "
                             f"{robot.name}")
    identified, u_pred, a_pred = _predict(robot, lay, result, files, held, loaded)
    u_all = np.concatenate([b.u for b in held])
    a_all = np.concatenate([b.ddq for b in held])
    a_pred_all = np.concatenate(a_pred)
    settings = {"logs": logs, "payload_logs": payload_logs, "cutoff_Hz": cutoff,
                "filter_order": order, "held_out": held_out, "ratios_identified": ratios,
                "static_friction": lay.static_friction,
                "static_friction_velocity_rad_s": lay.static_friction_velocity,
                "min_speed_rad_s": min_speed,
                "rows": result.rows,
                "input": {log.source: part.input for log, (part, _) in zip(read, parts,
                                                                            strict=True)},
                "log_notes": {log.source: log.note for log in read if log.note}}
    return Identification(
        robot=identified, nominal=robot, fit=result, K1=K1, K1_std=K1_std, scale=scale, K=K,
        payload=payload, nrmse_voltage=nrmse(u_all, np.concatenate(u_pred)),
        nrmse_acceleration=nrmse(a_all, a_pred_all),
        nrmse_acceleration_moving=_moving_nrmse(
            a_all, a_pred_all, np.concatenate([b.dq for b in held]), min_speed),
        held_out=held, predicted_u=u_pred, predicted_ddq=a_pred, files=files,
        settings=settings)


def _checked(scale, payload, payload_logs, min_speed, held_out):
    """The scale and the payload (a :class:`~tdbs.identify.payload.Payload`), the options
    checked."""
    from .payload import Payload

    scale = scale or ("payload" if payload_logs else "datasheet")
    if scale not in SCALES:
        raise IdentificationError(f"scale '{scale}' is not one of {', '.join(SCALES)}")
    if (scale == "payload") != bool(payload_logs) or bool(payload_logs) != (payload is not None):
        raise IdentificationError(
            "a payload run needs the payload (mass, centre of mass), and the scale "
            "'payload' needs a payload run", hint="give --payload LOG with --payload-mass "
            "and --payload-com, or neither")
    if isinstance(payload, dict):
        payload = Payload(**payload)
    if not min_speed >= 0.0:
        raise IdentificationError(f"min_speed must be >= 0 rad/s, got {min_speed}")
    if not 0.0 < held_out < 0.9:
        raise IdentificationError(f"held_out must be in (0, 0.9), got {held_out}")
    return scale, payload


def _torques(robot, lay, loaded, samples):
    """τ_p of each run's samples (None where it has no payload)."""
    return [None if load is None else load.torque(robot.model, lay.links[-1], s.q, s.dq, s.ddq)
            for load, s in zip(loaded, samples, strict=True)]


def _scale(robot, result, payload) -> tuple[float, float | None]:
    """K₁ [N·m/V] and its standard deviation: the datasheet's (exact, None) or 1/λ of the
    payload runs."""
    if payload is None:
        return float(robot.drives.K[0]), None
    return 1.0 / result.inv_K1, result.inv_K1_std / result.inv_K1**2


def _predict(robot, lay, result, files, held, loaded):
    """The identified robot, loaded from its files (so what is written is known to load),
    and its predictions of the held-out samples: u = (D̂ q̈ + ĥ)/K̂ per run, and
    q̈ = D̂⁻¹(K̂ u − ĥ) (with the payload on the runs that carry it)."""
    from ..model import load_robot

    with tempfile.TemporaryDirectory(prefix="tdbs-identified-") as folder:
        for file, text in files.items():
            (Path(folder) / file).write_text(text, encoding="utf-8")
        identified = load_robot(folder, check_meshes=False)
        u_pred = [predict_voltages(robot.model, result, b, robot.drives.K / robot.drives.K[0],
                                   tau, result.inv_K1)
                  for b, tau in zip(held, _torques(robot, lay, loaded, held), strict=True)]
        arms = [identified if load is None else load.on(identified, lay.links[-1])
                for load in loaded]
        a_pred = [np.array([arm.forward_dynamics(q, dq, u)
                            for q, dq, u in zip(b.q, b.dq, b.u, strict=True)])
                  for arm, b in zip(arms, held, strict=True)]
    return identified, u_pred, a_pred


def _moving_nrmse(measured, predicted, dq, min_speed) -> np.ndarray:
    """:func:`nrmse` of q̈ on the samples where the joint moves at least ``min_speed``, over
    the standard deviation of all its samples [-]."""
    moving = np.abs(dq) >= min_speed
    err = np.where(moving, predicted - measured, 0.0)
    return np.sqrt(np.sum(err**2, axis=0) / np.maximum(moving.sum(axis=0), 1)) \
        / np.maximum(measured.std(axis=0), 1e-300)
