"""Controllers: the TDC-backstepping laws (34)/(36), the Jacobian strategies, and the
baselines they are compared with (computed torque, Jacobian-transpose PD, joint PID)."""

from .base import Controller
from .computed_torque import ComputedTorque
from .jacobian import (
    STRATEGIES,
    DampedLeastSquares,
    InverseJacobian,
    JacobianStrategy,
    PseudoInverseJacobian,
    TransposeJacobian,
    make_strategy,
)
from .joint_pid import JointPID
from .tdc_backstepping import (
    BackendNotice,
    TDCBackstepping,
    TDCParameters,
    TimeDelayEstimator,
)
from .transpose_pd import JacobianTransposePD

__all__ = [
    "Controller", "TDCBackstepping", "TDCParameters", "TimeDelayEstimator", "BackendNotice",
    "JacobianStrategy",
    "InverseJacobian", "TransposeJacobian", "PseudoInverseJacobian", "DampedLeastSquares",
    "make_strategy", "STRATEGIES", "ComputedTorque", "JacobianTransposePD", "JointPID",
]
