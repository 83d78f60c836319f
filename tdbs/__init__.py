"""tdbs: robust task-space control of electrically driven robot arms.

Time-delay control with a backstepping sliding surface (laws 34 and 36 of the paper in
``docs/``), on any serial arm loaded from a URDF and an actuator YAML into Pinocchio.
"""

from .config import RunConfig, load_config
from .continuation import continue_run
from .control import (
    ComputedTorque,
    Controller,
    DampedLeastSquares,
    InverseJacobian,
    JacobianTransposePD,
    JointPID,
    PseudoInverseJacobian,
    TDCBackstepping,
    TDCParameters,
    TimeDelayEstimator,
    TransposeJacobian,
)
from .errors import (
    ArgumentError,
    ArgumentTypeError,
    ConfigError,
    ContinueError,
    ControllerInputError,
    FrameNotFound,
    KernelError,
    OutputExists,
    ParameterLocked,
    RobotModelError,
    SingularJacobian,
    TaskError,
    TdbsError,
)
from .experiment import Experiment, build, run_experiment
from .model import (
    DCMotor,
    Disturbance,
    Drive,
    Drives,
    JointFriction,
    Robot,
    TaskSpace,
    Uncertainty,
    estimate,
    load_actuators,
    load_arm,
    load_robot,
    write_robot_folder,
)
from .model.ik import check_reachable, inverse_kinematics
from .provenance import tdbs_version
from .results import Result
from .sim import Plant, Sensors, simulate
from .trajectories import (
    Circle,
    Line,
    MinimumJerk,
    Pose,
    Trajectory,
    paper_circle,
    singular_circle,
)

__version__ = tdbs_version()  # the installed package's (pyproject.toml), as tdbs --version

__all__ = [
    "ArgumentError", "ArgumentTypeError", "Circle", "ComputedTorque", "ConfigError",
    "ContinueError", "Controller",
    "ControllerInputError", "KernelError", "ParameterLocked", "TDCParameters",
    "JacobianTransposePD", "JointPID", "DCMotor", "DampedLeastSquares", "Disturbance",
    "Drive", "Drives", "Experiment", "FrameNotFound", "InverseJacobian", "JointFriction",
    "Line", "MinimumJerk", "OutputExists", "Plant", "Pose", "PseudoInverseJacobian", "Result",
    "Robot", "RobotModelError", "RunConfig", "Sensors", "SingularJacobian", "TDCBackstepping",
    "TaskError", "TaskSpace", "TdbsError", "TimeDelayEstimator", "Trajectory",
    "TransposeJacobian", "Uncertainty", "build", "check_reachable", "estimate",
    "inverse_kinematics", "load_actuators", "load_arm", "load_config", "load_robot",
    "paper_circle", "write_robot_folder",
    "continue_run", "run_experiment", "simulate", "singular_circle", "__version__",
]
