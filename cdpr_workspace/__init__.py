"""cdpr_workspace: workspace of cable-driven parallel robots with 6 sagging cables.

The layers, each a subpackage importing only those below it (test_layering):
compiled (numba and the ahead-of-time module) <- model (robot, pose, cable
formulas, conditions) <- kinematics (IK, FK, continuation, seeds) <- section
(cross-sections), reach (pose and path checks), certify (certificates) <- atlas
<- report (JSON documents, figures) <- the front ends: cli and ros.  The core
imports no ROS module.  SI units everywhere.
"""

from .errors import InputError, OperationError
from .kinematics.crane import solve_ik
from .kinematics.ik import IKSolution, NewtonResult, newton, pose_geometry
from .model.pose import PoseError
from .model.robot import ConfigError, Robot, load_robot

__all__ = [
    "ConfigError",
    "IKSolution",
    "InputError",
    "NewtonResult",
    "OperationError",
    "PoseError",
    "Robot",
    "load_robot",
    "newton",
    "pose_geometry",
    "solve_ik",
]
