"""Reachability of one pose: is it in the workspace, and with which IK solution?

What a controller asks at tens of hertz.  The same outside conditions as the
cross-section (:mod:`.conditions`).  The answer is a function of the robot and
the request alone: without a seed, the first solution (as solve_ik); a caller
that follows a path passes its current solution as the seed, explicitly.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from . import conditions as cond
from . import path_kernel
from .conditions import Limits, Solutions
from .ik import SINGULAR_CONDITION, IKSolution, newton, pose_geometry, solution_flags, solve_ik
from .pose import PoseError, as_position, as_rotation
from .robot import N_CABLES, Robot


#: Seeds of the multi-start search when neither the seed nor the straight-cable
#: start reaches a solution: about 60 ms instead of 200 ms for solve_ik's 600,
#: and it still finds the slack-cable solutions of the tests.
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
    half the poses near MARIONET-CRANE's start pose, ~50 ms).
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
        if _compiled_newton(self.robot, position, rotation, current)[0]:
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


@dataclass(frozen=True)
class PoseCheck:
    """``reachable``; ``condition``: primary outside condition ("none" when
    reachable); ``violated``: every one that holds; ``solution``: the IK solution
    used, None when none was reached."""

    reachable: bool
    condition: str
    violated: tuple[str, ...]
    solution: IKSolution | None

    @property
    def message(self) -> str:
        return "reachable" if self.reachable else "out: " + ", ".join(self.violated)


def check_pose(
    robot: Robot,
    position,
    orientation=None,
    conditions=(),
    limits: Limits = Limits(),
    seed: np.ndarray | None = None,
    table: SeedTable | None = None,
) -> PoseCheck:
    """Check one pose against the always-on and the named outside conditions.

    ``seed``: (6, 3) unknowns of a nearby solution (the caller's current state),
    tried first.  Else ``table``'s guess for this pose; else solve_ik's first
    solution.  Either way the answer depends on the arguments only.  Raises
    :class:`PoseError` for a malformed pose and :class:`conditions.ConditionError`
    for an unknown condition name.
    """
    chosen = cond.resolve(conditions)
    limits.check()
    position = as_position(position)
    rotation = as_rotation(orientation)
    if seed is None and table is not None:
        seed = table.guess(position, rotation)
    if seed is not None:
        fast = _check_from_seed(robot, position, rotation, chosen, limits, seed)
        if fast is not None:
            return fast
    return _check_solved(robot, position, rotation, chosen, limits, seed)


def _check_solved(robot: Robot, position, rotation, chosen, limits: Limits, seed) -> PoseCheck:
    """check_pose through solve_ik (from the seed, else its first solution) and
    the conditions' own functions: every request, custom conditions included."""
    solutions = solve_ik(robot, position, rotation, initial_guess=seed, search_seeds=SEARCH_SEEDS)
    if not solutions:
        return PoseCheck(False, "no_solution", ("no_solution",), None)
    solution = solutions[0]
    if "escaped" in solution.flags:  # beyond the escape bound: no solution of the workspace
        return PoseCheck(False, "no_solution", ("no_solution",), None)
    if not solution.condition_number < SINGULAR_CONDITION:
        return PoseCheck(False, "singular", ("singular",), solution)
    geometry = pose_geometry(robot, position[None], rotation)
    quantities = Solutions.of(robot, position[None], solution.unknowns[None], geometry.z_b)
    violated = tuple(
        c.name for c in chosen if not c.solver and bool(np.asarray(c.violated(robot, limits, quantities))[0])
    )
    if violated:
        return PoseCheck(False, violated[0], violated, solution)
    return PoseCheck(True, "none", (), solution)


_NO_CODES = np.zeros(0, dtype=np.int64)


def _compiled_newton(robot: Robot, position, rotation, y, codes=_NO_CODES, limits=None):
    """Newton from ``y`` (6, 3, updated in place) at the pose with solve_ik's
    budget, in one compiled call (path_kernel.check_from_seed); (reached within
    the escape bound, condition number, bits of ``codes`` violated, cable terms
    (5, 6), iterations)."""
    from .path import kernel_model  # path imports this module

    terms, counters = np.empty((5, N_CABLES)), np.zeros(2, dtype=np.int64)
    limits = np.zeros(5) if limits is None else limits
    reached, condition, bits = path_kernel.check_from_seed(
        kernel_model(robot, NEWTON_ITERATIONS, -1), codes, limits, np.ascontiguousarray(position, dtype=float),
        np.ascontiguousarray(rotation, dtype=float), y, terms, counters)
    return bool(reached), float(condition), int(bits), terms, int(counters[path_kernel.N_ITERATIONS])


def _check_from_seed(robot: Robot, position, rotation, chosen, limits: Limits, seed) -> PoseCheck | None:
    """The same answer as :func:`_check_solved` in one compiled call
    (path_kernel.check_from_seed: Newton from the seed with solve_ik's budget,
    the built-in conditions' margins), about 20 us instead of 260; None when it
    cannot decide (a custom condition, a malformed seed, or Newton from the seed
    reaching no solution within the escape bound: solve_ik then decides)."""
    names = [c.name for c in chosen if not c.solver]
    if any(n not in cond.MARGIN_CODES for n in names):
        return None
    y = np.array(seed, dtype=float)
    if y.shape != (N_CABLES, 3):
        return None
    codes = np.array([cond.MARGIN_CODES[n] for n in names], dtype=np.int64)
    reached, condition, bits, terms, iterations = _compiled_newton(robot, position, rotation, y, codes,
                                                                   cond.limits_vector(robot, limits))
    if not reached:
        return None
    # Rows of fresh arrays (terms is this call's own): no copies needed.
    q = {"tension_at_winch": terms[0], "tension_at_platform": terms[1], "lowest_point_z": terms[3]}
    fx, fz, rest_length = y.T.copy()
    solution = IKSolution(fx=fx, fz=fz, rest_length=rest_length, residual=float(terms[4, 0]),
                          condition_number=condition, iterations=iterations,
                          flags=tuple(solution_flags(robot, q, condition)), **q)
    if not condition < SINGULAR_CONDITION:
        return PoseCheck(False, "singular", ("singular",), solution)
    violated = tuple(n for k, n in enumerate(names) if bits >> k & 1)
    if violated:
        return PoseCheck(False, violated[0], violated, solution)
    return PoseCheck(True, "none", (), solution)


__all__ = ["PoseCheck", "PoseError", "SeedTable", "check_pose"]
