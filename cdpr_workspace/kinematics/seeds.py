"""Seeds from which a check continues to its pose: a table of IK solutions on a
fixed grid of positions (a function of the robot alone), and Newton from a seed
with solve_ik's budget in one compiled call."""

from __future__ import annotations

import math
import threading
from collections import OrderedDict

import numpy as np

from ..model import conditions as cond
from ..model.pose import PoseError
from ..model.robot import Robot
from . import continuation_kernel
from .continuation import kernel_model, with_limits
from .ik import newton, pose_geometry, solve_ik

#: Seeds of the multi-start search when neither the seed nor the straight-cable
#: start reaches a solution: a third of solve_ik's 600, and it still finds the
#: slack-cable solutions of the tests.
SEARCH_SEEDS = 200
#: Newton iterations from a seed: solve_ik's (ik.newton's default).
NEWTON_ITERATIONS = 25


class SeedTable:
    """IK solutions on a fixed grid of positions (identity orientation), a function
    of the robot alone, from which a check continues to its pose.

    The solution at node n (position n * spacing) is ``solve_ik`` at that node
    (first solution, SEARCH_SEEDS-seed search where needed), computed the first
    time a check needs it and memoized (up to ``capacity`` nodes, least recently
    used dropped).  A check's seed is then a function of the robot and its pose
    only, whatever was asked before, while most checks cost one short Newton run
    instead of the first-solution search (which needs a 200-seed search for about
    half the poses near MARIONET-CRANE's start pose).
    """

    SPACING = 0.25  # m
    SUBSTEPS = 4

    def __init__(self, robot: Robot, spacing: float = SPACING, capacity: int = 100_000):
        self.robot, self.spacing, self.capacity = robot, float(spacing), int(capacity)
        self._nodes: OrderedDict[tuple[int, int, int], np.ndarray | None] = OrderedDict()
        self._lock = threading.Lock()

    def node_solution(self, key: tuple[int, int, int]) -> np.ndarray | None:
        with self._lock:
            if key in self._nodes:
                self._nodes.move_to_end(key)
                return self._nodes[key]
        try:
            found = solve_ik(self.robot, np.array(key, dtype=float) * self.spacing, search_seeds=SEARCH_SEEDS)
            y = found[0].unknowns if found else None
        except PoseError:  # a node straight below a winch
            y = None
        with self._lock:  # computed outside the lock: two threads compute the same value
            self._nodes[key] = y
            while len(self._nodes) > self.capacity:
                self._nodes.popitem(last=False)
        return y

    def guess(self, position: np.ndarray, rotation: np.ndarray) -> np.ndarray | None:
        """(6, 3) unknowns continued from the nearest node to the pose, or None."""
        key = tuple(int(v) for v in np.round(position / self.spacing))
        y = self.node_solution(key)
        if y is None:
            return None
        # One step when it converges (compiled), else SUBSTEPS sub-steps of position
        # and rotation.
        current = y.copy()
        if compiled_newton(self.robot, position, rotation, current)[0]:
            return current
        from scipy.spatial.transform import Rotation  # 0.18 s to import: only when a seed is continued

        node = np.array(key, dtype=float) * self.spacing
        turn = Rotation.from_matrix(rotation).as_rotvec()
        current = y
        for k in range(1, self.SUBSTEPS + 1):
            t = k / self.SUBSTEPS
            geometry = pose_geometry(self.robot, (node + t * (position - node))[None],
                                     Rotation.from_rotvec(t * turn).as_matrix())
            result = newton(self.robot, geometry, current[None])
            if not result.converged[0]:
                return None
            current = result.y[0]
        return current


_NO_CODES = np.zeros(0, dtype=np.int64)


def _robot_limits(robot: Robot) -> np.ndarray:
    """The robot's limits vector without a request's limits, built once per
    robot (20 us; a seed's continuation needs it for a redundant robot's
    distribution)."""
    return robot.derived("limits_vector", lambda: cond.limits_vector(robot, cond.Limits()))


def compiled_newton(robot: Robot, position, rotation, y, codes=_NO_CODES, limits=None):
    """Newton from ``y`` (6, 3, updated in place) at the pose with solve_ik's
    budget, in one compiled call (continuation_kernel.check_from_seed); (reached within
    the escape bound, condition number, bits of ``codes`` violated, cable terms
    (5, 6), iterations)."""
    terms, counters = np.empty((5, robot.n_cables)), np.zeros(2, dtype=np.int64)
    model = kernel_model(robot, NEWTON_ITERATIONS, -1)
    if limits is None:  # (the robot's: its cables' largest tensions for a redundant robot's distribution)
        limits = _robot_limits(robot)
    else:  # a redundant robot's distribution within the request's tension limits
        model = with_limits(model, robot, cond.cable_limits(limits, robot.n_cables),
                            None if math.isnan(limits[2]) else float(limits[2]))
    reached, condition, bits = continuation_kernel.check_from_seed(
        model, codes, limits, np.ascontiguousarray(position, dtype=float),
        np.ascontiguousarray(rotation, dtype=float), y, terms, counters)
    return bool(reached), float(condition), int(bits), terms, int(counters[continuation_kernel.N_ITERATIONS])
