"""The robot as the kernels take it (:class:`RobotData`), with the Newton budget
of a continuation step, shared by everything that follows a solution along a
segment (continuation_kernel): a path check, the polygons' edge events, the
forward kinematics, a check from a seed, and the propagation's poses."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..model.robot import Robot
from .ik import DEGENERATE_DISTANCE, MAX_LOG_STEP, TOLERANCE, Scales, distribution_limits, distribution_sharpness

#: Newton of a continuation step, as of the propagation: at most this many
#: iterations, and given up from the STALL_AFTER-th on when the residual stops
#: halving.
MAX_ITERATIONS = 12
STALL_AFTER = 4


class RobotData(NamedTuple):
    """The robot and a Newton budget as every kernel takes them (SI units); a
    slot means the same in every kernel (numba reads a slot by its name at no
    cost: it is a tuple)."""

    winches: np.ndarray  # (n, 3) cable exit points A_i, world frame [m]
    attachments: np.ndarray  # (n, 3) attachment points b_i, platform frame [m]
    platform_weight: float  # [N]
    cable_weight: np.ndarray  # (n,) w_i, per unit of unstrained length [N/m]
    stiffness: np.ndarray  # (n,) E_i A_i [N]
    tolerance: float  # Newton's stop: largest scaled residual
    max_iterations: int
    stall_after: int  # give up from this iteration on when the residual stops halving (< 0: never)
    max_log_step: float  # largest step of log fx and log L0
    force_scale: float  # [N]
    moment_scale: float  # [N m]
    length_scale: float  # [m]
    degenerate_distance: float  # a platform point this close below its winch: no pose [m]
    escape_rest_ratio: float  # the escape bound (docs/method.md, section 4)
    escape_fx_fraction: float
    fx_floor: float  # [N]
    kappa: float  # the soft minimum's sharpness at the start (ik.distribution_sharpness)
    free: np.ndarray  # int64: a crane's free angles (Robot.free_angles; crane_kernel), empty from six cables on


def kernel_model(robot: Robot, max_iterations: int = MAX_ITERATIONS, stall_after: int = STALL_AFTER) -> RobotData:
    """The robot's :class:`RobotData`, made once per robot and Newton budget
    (check_pose's is solve_ik's: 25 iterations, no stall detection, -1)."""
    return robot.derived(("kernel_model", max_iterations, stall_after),
                         lambda: _make_model(robot, max_iterations, stall_after))


def _make_model(robot: Robot, max_iterations: int, stall_after: int) -> RobotData:
    scales = Scales.of(robot)
    return RobotData(np.ascontiguousarray(robot.winches), np.ascontiguousarray(robot.attachments),
                     robot.platform_weight, robot.cable_weights, robot.stiffnesses, TOLERANCE, int(max_iterations),
                     int(stall_after), MAX_LOG_STEP, scales.force, scales.moment, scales.length, DEGENERATE_DISTANCE,
                     robot.escape_rest_ratio, robot.escape_fx_fraction, distribution_limits(robot)[1],
                     distribution_sharpness(robot), np.array(robot.free_angles, dtype=np.int64))


def with_limits(model: RobotData, robot: Robot, max_tension: float | np.ndarray | None,
                min_tension: float | None) -> RobotData:
    """``model`` whose tension distribution (n > 6 cables) keeps the cables
    between a request's limits [N]: ``min_tension`` (None: the escape bound's fx
    floor) and the sharpness for its ``max_tension`` (None: each cable's own; a
    number: every cable's; an (n,) array: each cable's), so that "in" is
    decided over the family with the request's tension limits (docs/method.md,
    section 11).  The cables' largest tensions themselves reach the kernels in
    the request's limits vector (conditions.limits_vector, last): an array in
    this tuple, passed to every kernel, made a six-cable section at 0.5 cm on
    two threads 7 to 18 % slower.  Six-cable kernels do not read these slots."""
    _, floor = distribution_limits(robot)
    return model._replace(fx_floor=float(floor if min_tension is None else min_tension),
                          kappa=distribution_sharpness(robot, max_tension, min_tension))
