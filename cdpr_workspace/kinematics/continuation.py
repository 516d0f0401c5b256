"""The continuation's robot data and Newton budget, shared by everything that
follows a solution along a segment (continuation_kernel): a path check, the
polygons' edge events, the forward kinematics and a check from a seed."""

from __future__ import annotations

import numpy as np

from ..model.robot import Robot
from .ik import DEGENERATE_DISTANCE, MAX_LOG_STEP, TOLERANCE, Scales

#: Newton of a continuation step, as of the propagation: at most this many
#: iterations, and given up from the STALL_AFTER-th on when the residual stops
#: halving.
MAX_ITERATIONS = 12
STALL_AFTER = 4


_MODELS: dict[tuple[int, int, int], tuple[Robot, tuple]] = {}


def kernel_model(robot: Robot, max_iterations: int = MAX_ITERATIONS, stall_after: int = STALL_AFTER) -> tuple:
    """The robot's data as the path and FK kernels take it (a tuple), made once per
    robot and Newton budget (check_pose's is solve_ik's: 25 iterations, no stall
    detection, -1)."""
    key = (id(robot), max_iterations, stall_after)
    known = _MODELS.get(key)
    if known is not None and known[0] is robot:
        return known[1]
    model = _make_model(robot, max_iterations, stall_after)
    if len(_MODELS) > 64:
        _MODELS.clear()
    _MODELS[key] = (robot, model)
    return model


def _make_model(robot: Robot, max_iterations: int, stall_after: int) -> tuple:
    scales = Scales.of(robot)
    return (np.ascontiguousarray(robot.winches), robot.platform_weight, robot.cable_weight, robot.stiffness,
            TOLERANCE, int(max_iterations), int(stall_after), MAX_LOG_STEP, scales.force, scales.moment, scales.length,
            DEGENERATE_DISTANCE, robot.escape_rest_ratio, robot.escape_fx_fraction,
            np.ascontiguousarray(robot.attachments))
