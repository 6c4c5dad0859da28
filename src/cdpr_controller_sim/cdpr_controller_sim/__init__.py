"""cdpr_controller_sim — ROS-free virtual prototype and cable-length PID of a CDPR (paper §V-B).

``run_trajectory(robot, scene, trajectory, config)`` executes a planned cable-length
trajectory on :class:`VirtualPrototype` under :class:`CablePid` and returns an
:class:`ExperimentResult` with tracking errors, tensions, faults and the executed-vs-planned
comparison of margins and clearances. ``controller_node`` (ROS 2) wraps it.
"""
from .config import ControllerConfig, FaultLimits, PidGains, PrototypeParams
from .experiment import (STATE_FAULTED, STATE_IDLE, STATE_NAMES, STATE_RUNNING, STATE_SUCCEEDED,
                         ControllerSimulation, ControllerStatusData, ExperimentResult, PathComparison,
                         compare_paths, run_trajectory)
from .faults import (COLLISION, FAULT_CODES, MALFORMED_TRAJECTORY, OVER_TENSION, SLACK_CABLE, TRACKING_ERROR,
                     CheckedTrajectory, Fault, TrajectoryError, validate_trajectory)
from .pid import CablePid
from .prototype import PrototypeState, VirtualPrototype
from .tension import InfeasibleTensionError, TensionDistribution, distribute, feasible_tensions
from .trajectory import (SimpleTrajectory, TrajectoryLike, forward_kinematics, pose_trajectory,
                         trajectory_from_lengths)

__all__ = [
    "COLLISION", "FAULT_CODES", "MALFORMED_TRAJECTORY", "OVER_TENSION", "SLACK_CABLE", "TRACKING_ERROR",
    "STATE_FAULTED", "STATE_IDLE", "STATE_NAMES", "STATE_RUNNING", "STATE_SUCCEEDED",
    "CablePid", "CheckedTrajectory", "ControllerConfig", "ControllerSimulation", "ControllerStatusData",
    "ExperimentResult", "Fault", "FaultLimits", "InfeasibleTensionError", "PathComparison", "PidGains",
    "PrototypeParams", "PrototypeState", "SimpleTrajectory", "TensionDistribution", "TrajectoryError",
    "TrajectoryLike", "VirtualPrototype", "compare_paths", "distribute", "feasible_tensions", "pose_trajectory",
    "run_trajectory", "validate_trajectory", "forward_kinematics", "trajectory_from_lengths",
]
