"""check_pose: the compiled path from a seed against the solve_ik path."""

from __future__ import annotations

import numpy as np
import pytest

from cdpr_workspace import load_robot, solve_ik
from cdpr_workspace.model.conditions import Condition, Limits
from cdpr_workspace.model import conditions as cond
from cdpr_workspace.model.pose import rpy_to_matrix
from cdpr_workspace.reach.pose_check import _check_from_seed, _check_solved, check_pose


@pytest.fixture(scope="module")
def robot():
    return load_robot()


CONDITION_SETS = [("tension", "ground"), ("ground", "min_tension", "rest_length"), ()]
LIMITS = Limits(min_tension=10.0, max_rest_length=20.0)


@pytest.mark.parametrize("names", CONDITION_SETS)
def test_the_compiled_check_from_a_seed_gives_the_solve_ik_answer(robot, names):
    """At 120 random poses over the section's region (z from 1.5 to 3 m, random
    orientations up to 0.1 rad), each seeded by solve_ik's solution 3 cm away (a
    controller's previous pose): where the compiled path answers, its answer,
    solution (to rounding), condition number, iterations and flags are those of
    solve_ik from the same seed with the conditions' own functions; both in and
    out answers are met."""
    rng = np.random.default_rng(len(names))
    chosen = cond.resolve(names)
    answered, reachable, out = 0, 0, 0
    for _ in range(120):
        position = rng.uniform([0.0, 4.0, 1.5], [4.0, 12.0, 3.0])
        rotation = rpy_to_matrix(rng.uniform(-0.1, 0.1, 3))
        near = solve_ik(robot, position + [0.03, 0.0, 0.0], rotation)
        if not near:
            continue
        seed = near[0].unknowns
        fast = _check_from_seed(robot, position, rotation, chosen, LIMITS, seed)
        slow = _check_solved(robot, position, rotation, chosen, LIMITS, seed)
        if fast is None:  # Newton from the seed did not reach a solution: solve_ik decides
            continue
        answered += 1
        assert (fast.reachable, fast.condition, fast.violated) == (slow.reachable, slow.condition, slow.violated)
        a, b = fast.solution, slow.solution
        np.testing.assert_allclose(a.unknowns, b.unknowns, rtol=1e-12, atol=1e-10)
        for field in ("tension_at_winch", "tension_at_platform", "lowest_point_z"):
            np.testing.assert_allclose(getattr(a, field), getattr(b, field), rtol=1e-12, atol=1e-12)
        # the pose geometry is computed twice (compiled, numpy): unknowns agree to rounding
        assert a.residual <= 1e-9 and abs(a.residual - b.residual) < 1e-12
        assert a.condition_number == pytest.approx(b.condition_number, rel=1e-12)
        assert (a.iterations, a.flags) == (b.iterations, b.flags)
        reachable += fast.reachable
        out += not fast.reachable
    assert answered >= 30
    assert reachable >= 5 and (out >= 5 or not names)


def test_a_custom_condition_or_a_bad_seed_takes_the_solve_ik_path(robot):
    seed = solve_ik(robot, [3.0, 8.0, 2.0])[0].unknowns
    high = Condition("high", "G above 2.5 m", violated=lambda robot, limits, s: s.positions[:, 2] > 2.5)
    position, rotation = np.array([3.0, 8.0, 2.6]), np.eye(3)
    assert _check_from_seed(robot, position, rotation, cond.resolve(["ground", high]), Limits(), seed) is None
    assert _check_from_seed(robot, position, rotation, cond.resolve(["ground"]), Limits(), seed[:5]) is None
    check = check_pose(robot, position, conditions=["ground", high], seed=seed)
    assert (check.reachable, check.condition) == (False, "high")
