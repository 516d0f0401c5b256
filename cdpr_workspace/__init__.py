"""cdpr_workspace: workspace of cable-driven parallel robots with 6 sagging cables.

Pure numerical core (no ROS import): robot model (:mod:`.robot`), Irvine cable
model (:mod:`.cable`), inverse kinematics (:mod:`.ik`).  SI units everywhere.
"""

from .ik import IKSolution, NewtonResult, newton, pose_geometry, solve_ik
from .pose import PoseError
from .robot import ConfigError, Robot, load_robot

__all__ = [
    "ConfigError",
    "IKSolution",
    "NewtonResult",
    "PoseError",
    "Robot",
    "load_robot",
    "newton",
    "pose_geometry",
    "solve_ik",
]
