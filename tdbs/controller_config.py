"""The controller section of a run config: one config model per controller, each of which
builds its controller on the estimated model (:meth:`ControllerSection.build`).

A section's keys are its controller's constructor keywords of the same names (the config's
defaults are the controller's; docs/configuration.md lists them with their units), so a
model declares its keys once and :meth:`~ControllerSection.build` passes them on. Adding a
controller: its class in ``tdbs/control/``, its section here (a subclass of
:class:`ControllerSection` naming the class in ``law``) and one line in
:data:`CONTROLLER_CONFIGS`.
"""

from __future__ import annotations

import inspect
from typing import Annotated, ClassVar, Literal, Union

from pydantic import AfterValidator, Field, PositiveFloat, StrictBool

from ._yaml import Strict
from .control.adaptive import SlotineLiAdaptive
from .control.adrc import ActiveDisturbanceRejection
from .control.base import DEFAULT_PERIOD, VELOCITY_SOURCES, Controller
from .control.computed_torque import ComputedTorque
from .control.filters import FILTER_ORDERS
from .control.jacobian import STRATEGIES
from .control.joint_pid import JointPID
from .control.stsmc import SuperTwistingSlidingMode
from .control.tdc import TimeDelayControl
from .control.tdc_backstepping import INERTIA_MODELS, TDE_FILTER_INPUTS, TDCBackstepping
from .control.tde_asmc import TDEAdaptiveSlidingMode
from .control.transpose_pd import JacobianTransposePD

__all__ = ["ControllerSection", "TDCBacksteppingConfig", "ComputedTorqueConfig",
           "JacobianTransposePDConfig", "JointPIDConfig", "TDEFilterConfig", "TDCConfig",
           "TDEASMCConfig", "ADRCConfig", "STSMCConfig", "AdaptiveConfig",
           "CONTROLLER_CONFIGS", "CONTROLLER_TYPES", "ControllerConfig", "NonNegative", "Flag",
           "StrategyName", "VelocitySource"]

NonNegative = Annotated[float, Field(ge=0)]
#: a switch: true or false only (a number is refused, so `voltage_limit: 0` cannot lift the
#: limit by accident)
Flag = StrictBool


def _strategy(name: str, refused: tuple[str, ...] = ()) -> str:
    """``name`` if the registry holds it (read when a config is validated, so a strategy
    registered later is accepted too) and it is not ``refused``."""
    choices = [n for n in STRATEGIES if n not in refused]
    if name not in choices:
        raise ValueError("Input should be " + ", ".join(f"'{n}'" for n in choices))
    return name


#: the Jacobian strategies a config accepts: the names of the one registry
StrategyName = Annotated[str, AfterValidator(_strategy)]
#: computed torque needs a right inverse: every strategy but the transpose
InverseStrategyName = Annotated[str, AfterValidator(lambda n: _strategy(n, ("transpose",)))]
#: where a task-space law takes its task velocity from (tdbs.control.base)
VelocitySource = Literal[VELOCITY_SOURCES]  # type: ignore[valid-type]


class ControllerSection(Strict):
    """Base of a controller section: the keys every controller has, and :meth:`build`."""

    #: the controller class the section builds
    law: ClassVar[type[Controller]]
    #: keys of the section that are not keywords of the constructor (read by :meth:`arguments`)
    not_arguments: ClassVar[tuple[str, ...]] = ()
    #: the gains ``tdbs tune`` may search, each with its search range [low, high] (searched
    #: log-uniformly, in the key's units); empty: the controller is not tuned
    tuned: ClassVar[dict[str, tuple[float, float]]] = {}

    type: str                           # controller.type: its key in CONTROLLER_CONFIGS
    period: PositiveFloat = DEFAULT_PERIOD   # the control period λ [s]
    voltage_limit: Flag | None = None   # the law clips to ±û_max (Constraint 2.1); None:
    #                                     simulation.voltage_limit

    def arguments(self) -> dict:
        """The constructor's keywords: the section's keys of the same names."""
        skip = {"type", "voltage_limit", *self.not_arguments}
        return {key: getattr(self, key) for key in type(self).model_fields if key not in skip}

    def build(self, estimated, voltage_limit: bool, backend: str = "auto",
              trajectory=None) -> Controller:
        """The controller on the ``estimated`` model; ``voltage_limit``: the run's resolved
        choice (:attr:`tdbs.config.RunConfig.law_voltage_limit`); ``backend``: the backend
        request (``auto``, ``python``, ``compiled``), passed to a law that takes one (every
        shipped one does); ``trajectory``: the run's path, for a law that follows a
        joint-space one as it is."""
        return self.law(estimated, voltage_limit=voltage_limit, **self._backend(backend),
                        **self.arguments())

    def _backend(self, backend: str) -> dict:
        """``{"backend": backend}`` if the law's constructor takes it, else nothing."""
        takes = "backend" in inspect.signature(self.law).parameters
        return {"backend": backend} if takes else {}


class _StrategyKeys(Strict):
    """The Jacobian strategies' options as config keys (the registry says which a strategy
    reads: its ``config_options``)."""

    singular_rcond: PositiveFloat = 1e-3                  # inverse: refuse below this
    pinv_rcond: PositiveFloat = 1e-6                      # pinv: singular-value cut-off
    damping: PositiveFloat = 0.05                         # dls: λ or λ_max [m]
    manipulability_threshold: PositiveFloat | None = None  # dls: w₀ [m²]

    def jacobian_options(self) -> dict:
        """The chosen strategy's options from its config keys."""
        return {option: getattr(self, key)
                for key, option in STRATEGIES[self.jacobian].config_options.items()}

    def arguments(self) -> dict:
        skip = set(_StrategyKeys.model_fields)
        return {**{k: v for k, v in super().arguments().items() if k not in skip},
                "jacobian_options": self.jacobian_options()}


class TDEFilterConfig(Strict):
    """Butterworth low-pass on the time-delay estimate (not in the paper; docs/sensors.md)."""

    cutoff: PositiveFloat               # [Hz], below the Nyquist frequency 1/(2λ)
    order: Literal[FILTER_ORDERS] = 1  # type: ignore[valid-type]
    # ĥ of Eq. (8), or q̈ in it
    input: Literal[TDE_FILTER_INPUTS] = "estimate"   # type: ignore[valid-type]


class TDCBacksteppingConfig(_StrategyKeys, ControllerSection):
    """Laws (34)/(36) of the paper: time-delay control with a backstepping sliding surface."""

    law: ClassVar = TDCBackstepping
    not_arguments: ClassVar = ("tde_filter",)
    tuned: ClassVar = {"mu": (1.0, 50.0), "sigma": (0.005, 1.0), "rho": (0.5, 200.0)}

    type: Literal["tdc_backstepping"] = "tdc_backstepping"
    jacobian: StrategyName = "inverse"
    velocity: VelocitySource = "measured"
    mu: PositiveFloat = 10.0            # [1/s]
    sigma: PositiveFloat = 0.1          # [m/s]
    rho: NonNegative = 5.0              # [m/s²]
    inertia: Literal[INERTIA_MODELS] = "estimated"  # type: ignore[valid-type]
    inertia_diagonal: list[PositiveFloat] | None = None   # [kg·m²]
    posture_gain: NonNegative = 0.0                       # null-space k_p [1/s²]; 0 = off
    posture_damping: NonNegative | None = None            # k_d [1/s]; default 2√k_p
    q_rest: list[float] | None = None                     # [rad]; default mid-limits
    tde_filter: TDEFilterConfig | None = None   # low-pass on the estimate of Eq. (8); None: off

    def arguments(self) -> dict:
        f = self.tde_filter
        return {**super().arguments(), **({} if f is None else {
            "tde_filter_cutoff": f.cutoff, "tde_filter_order": f.order,
            "tde_filter_input": f.input})}


class ComputedTorqueConfig(_StrategyKeys, ControllerSection):
    """Task-space computed torque on the estimated model, no time-delay estimation.

    The defaults are the TDC's own linear gains inside its boundary layer with the paper's
    μ = 10, σ = 0.1, ρ = 5: k_d = μ + ρ/σ = 60 1/s, k_p = μ ρ/σ = 500 1/s².
    """

    law: ClassVar = ComputedTorque
    # about two decades around the matched gains (docs/comparison.md): [1/s²], [1/s]
    tuned: ClassVar = {"kp": (50.0, 5000.0), "kd": (5.0, 300.0)}

    type: Literal["computed_torque"]
    kp: PositiveFloat = 500.0           # [1/s²]
    kd: PositiveFloat = 60.0            # [1/s]
    velocity: VelocitySource = "measured"
    jacobian: InverseStrategyName = "inverse"


class JacobianTransposePDConfig(ControllerSection):
    """Jacobian-transpose PD in task space with gravity compensation (Takegaki–Arimoto).

    The defaults give the TDC's stiffness 500 1/s² to the elbow's largest task inertia on the
    paper's circle (16.8 kg): k_p = 8000 N/m, k_d = 1000 N·s/m.
    """

    law: ClassVar = JacobianTransposePD
    tuned: ClassVar = {"kp": (800.0, 80000.0), "kd": (100.0, 10000.0)}   # [N/m], [N·s/m]

    type: Literal["jacobian_transpose_pd"]
    kp: PositiveFloat = 8000.0          # [N/m]
    kd: NonNegative = 1000.0            # [N·s/m]
    velocity: VelocitySource = "estimated"
    gravity: Flag = True                # add Ĝ(q) of the estimated model


class JointPIDConfig(ControllerSection):
    """Joint-space PID on the inverse kinematics of the path, solved on the estimated model."""

    law: ClassVar = JointPID
    # [V/rad], [V/(rad·s)], [V·s/rad]
    tuned: ClassVar = {"kp": (3000.0, 300000.0), "ki": (3000.0, 3000000.0), "kd": (30.0, 3000.0)}

    type: Literal["joint_pid"]
    kp: PositiveFloat = 30000.0         # [V/rad]
    ki: NonNegative = 300000.0          # [V/(rad·s)]
    kd: NonNegative = 300.0             # [V·s/rad]
    gravity: Flag = False               # add Ĝ(q)/K̂ of the estimated model [V]

    def build(self, estimated, voltage_limit: bool, backend: str = "auto",
              trajectory=None) -> Controller:
        # a joint-space path (trajectory.type: fourier, tdbs excite) is followed as it is
        from .trajectories import JointFourier

        reference = trajectory.joint if isinstance(trajectory, JointFourier) else None
        return self.law(estimated, voltage_limit=voltage_limit, reference=reference,
                        **self._backend(backend), **self.arguments())


class _TaskLawKeys(_StrategyKeys, ControllerSection):
    """The keys of the task-space competitors (tdbs.control.task_law): the velocity, the
    Jacobian strategy and its options, the null-space posture of a redundant arm."""

    velocity: VelocitySource = "measured"
    jacobian: InverseStrategyName = "pinv"
    posture_gain: NonNegative = 0.0                       # null-space k_p [1/s²]; 0 = off
    posture_damping: NonNegative | None = None            # k_d [1/s]; default 2√k_p
    q_rest: list[float] | None = None                     # [rad]; default mid-limits


class TDCConfig(_TaskLawKeys):
    """Classical time-delay control (Youcef-Toumi and Ito 1990), constant M̄, PD errors.

    The defaults are law (34)'s linear gains inside its boundary layer with the paper's
    μ = 10, σ = 0.1, ρ = 5: k_d = μ + ρ/σ = 60 1/s, k_p = μ ρ/σ = 500 1/s².
    """

    law: ClassVar = TimeDelayControl
    tuned: ClassVar = {"kp": (10.0, 1e4), "kd": (1.0, 500.0)}

    type: Literal["tdc"]
    kp: PositiveFloat = 500.0           # [1/s²]
    kd: PositiveFloat = 60.0            # [1/s]
    inertia_scale: PositiveFloat = 0.5  # β of M̄ = β diag D̂(q₀) [-]
    inertia_diagonal: list[PositiveFloat] | None = None   # M̄ [kg·m²]; None: β diag D̂(q₀)


class TDEASMCConfig(_TaskLawKeys):
    """TDE with an adaptive sliding-mode gain (after Baek, Jin and Han 2016)."""

    law: ClassVar = TDEAdaptiveSlidingMode
    tuned: ClassVar = {"kp": (10.0, 1e4), "kd": (1.0, 500.0), "alpha": (1e-6, 1.0),
                       "epsilon": (1e-5, 0.1)}

    type: Literal["tde_asmc"]
    kp: PositiveFloat = 500.0           # [1/s²]
    kd: PositiveFloat = 60.0            # [1/s]
    alpha: PositiveFloat = 0.02         # α, inverse adaptation rate [s²]: σ/ρ of the paper
    epsilon: PositiveFloat = 0.01       # ε, vicinity of the sliding manifold [m/s]: σ/10
    gain_min: PositiveFloat = 0.05      # K_min, floor and start of the gain [m/s²]
    inertia_scale: PositiveFloat = 0.5  # β of M̄ = β diag D̂(q₀) [-]
    inertia_diagonal: list[PositiveFloat] | None = None   # M̄ [kg·m²]; None: β diag D̂(q₀)


class ADRCConfig(_TaskLawKeys):
    """Linear ADRC per task axis (Gao 2003), b₀ = Ĵ D̂⁻¹ K̂ of the estimated model."""

    law: ClassVar = ActiveDisturbanceRejection
    tuned: ClassVar = {"omega_c": (2.0, 200.0), "omega_o": (10.0, 2000.0)}

    type: Literal["adrc"]
    omega_c: PositiveFloat = 22.4       # controller bandwidth ω_c [rad/s]
    omega_o: PositiveFloat = 112.0      # observer bandwidth ω_o [rad/s]


class STSMCConfig(_TaskLawKeys):
    """Super-twisting sliding mode (Levant 1993) on computed torque, gains by Moreno and
    Osorio's conditions from the perturbation rate L unless k1, k2 are given."""

    law: ClassVar = SuperTwistingSlidingMode
    tuned: ClassVar = {"c": (1.0, 100.0), "perturbation_rate": (0.1, 1e4)}

    type: Literal["stsmc"]
    c: PositiveFloat = 10.0             # slope of s = ė + c e [1/s]
    perturbation_rate: PositiveFloat = 20.0   # L, bound on |δ̇| [m/s³]
    k1: PositiveFloat | None = None     # [(m/s)^½/s]; None: 2√L
    k2: PositiveFloat | None = None     # [m/s³]; None: 1.1 (3L + 2L²/k1²)


class AdaptiveConfig(_TaskLawKeys):
    """Slotine–Li adaptive control in task space on the identification's regressor, the
    estimate kept physically consistent."""

    law: ClassVar = SlotineLiAdaptive
    tuned: ClassVar = {"surface_gain": (1.0, 100.0), "k_s": (1.0, 500.0),
                       "adaptation": (1e-4, 1e2)}

    type: Literal["adaptive"]
    surface_gain: PositiveFloat = 10.0  # Λ of q̇_r = 𝒥(Ĵ)(Ẋ_d − Λ e) [1/s]
    k_s: PositiveFloat = 50.0           # K_D = k_s diag D̂(q₀) [1/s]
    adaptation: PositiveFloat = 1.0     # γ, the adaptation gain's scale [-]


#: controller.type → its section (the controller it builds is the section's ``law``)
CONTROLLER_CONFIGS = {
    "tdc_backstepping": TDCBacksteppingConfig,
    "computed_torque": ComputedTorqueConfig,
    "jacobian_transpose_pd": JacobianTransposePDConfig,
    "joint_pid": JointPIDConfig,
    "tdc": TDCConfig,
    "tde_asmc": TDEASMCConfig,
    "adrc": ADRCConfig,
    "stsmc": STSMCConfig,
    "adaptive": AdaptiveConfig,
}

CONTROLLER_TYPES = tuple(CONTROLLER_CONFIGS)

#: the controller section of a run config: the section of its ``type``
ControllerConfig = Annotated[Union[tuple(CONTROLLER_CONFIGS.values())],  # noqa: UP007
                             Field(discriminator="type")]
