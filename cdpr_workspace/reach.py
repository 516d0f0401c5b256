"""Reachability of one pose: is it in the workspace, and with which IK solution?

What a controller asks at tens of hertz.  The same outside conditions as the
cross-section (:mod:`.conditions`); a seed (the previous answer's solution) makes
consecutive nearby poses cost one short Newton solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import conditions as cond
from .conditions import Limits, Solutions
from .ik import SINGULAR_CONDITION, IKSolution, pose_geometry, solve_ik
from .pose import PoseError, as_position, as_rotation
from .robot import Robot


#: Seeds of the multi-start search when neither the seed nor the straight-cable
#: start reaches a solution: about 60 ms instead of 200 ms for solve_ik's 600,
#: and it still finds the slack-cable solutions of the tests.
SEARCH_SEEDS = 200


@dataclass(frozen=True)
class PoseCheck:
    """``reachable``; ``condition``: primary outside condition ("none" when
    reachable); ``violated``: every one that holds; ``solution``: the IK solution
    used, None when none was reached."""

    reachable: bool
    condition: str
    violated: tuple[str, ...]
    solution: IKSolution | None


def check_pose(
    robot: Robot,
    position,
    orientation=None,
    conditions=(),
    limits: Limits = Limits(),
    seed: np.ndarray | None = None,
) -> PoseCheck:
    """Check one pose against the always-on and the named outside conditions.

    ``seed``: (6, 3) unknowns of a nearby solution, tried first.  Raises
    :class:`PoseError` for a malformed pose and :class:`conditions.ConditionError`
    for an unknown condition name.
    """
    chosen = cond.resolve(conditions)
    position = as_position(position)
    rotation = as_rotation(orientation)
    solutions = solve_ik(robot, position, rotation, initial_guess=seed, search_seeds=SEARCH_SEEDS)
    if not solutions:
        return PoseCheck(False, "no_solution", ("no_solution",), None)
    solution = solutions[0]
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


__all__ = ["PoseCheck", "PoseError", "check_pose"]
