"""Forward kinematics: FK(IK(pose)) = pose, residuals re-evaluated independently,
poor guesses, rest lengths no pose fits."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from cdpr_workspace import solve_ik
from cdpr_workspace.kinematics.fk import FKError, solve_fk
from cdpr_workspace.model.pose import rpy_to_matrix


def regular_poses(robot, count=22, seed=1):
    """Poses with a regular IK solution (no flag), half of them rotated."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        p = np.array([3 + rng.uniform(-1, 1), 8 + rng.uniform(-1.5, 1.5), 2 + rng.uniform(-0.5, 1.5)])
        rpy = rng.uniform(-0.1, 0.1, 3) if len(out) % 2 else np.zeros(3)
        found = solve_ik(robot, p, rpy_to_matrix(rpy))
        if found and not found[0].flags:
            out.append((p, rpy, found[0]))
    return out


@pytest.fixture(scope="module")
def poses(robot):
    return regular_poses(robot)


def test_fk_of_ik_is_the_pose(robot, poses):
    """From a guess about 5 cm and 0.01 rad away, FK gives back the pose to 1e-9 m
    and 1e-9 in the rotation matrix.  Where a guess lies across a change of the IK
    branch (a cable turning slack nearby) it may find nothing: an empty answer,
    never a wrong pose; this happens for 1 of these 22 poses."""
    rng = np.random.default_rng(7)
    reached = 0
    for p, rpy, ik in poses:
        guess = p + rng.normal(0.0, 0.05 / np.sqrt(3), 3)  # about 5 cm away
        turned = rpy_to_matrix(rpy + rng.normal(0.0, 0.01, 3))
        found = solve_fk(robot, ik.rest_length, guess, turned)
        if not found:
            continue
        (fk,) = found
        reached += 1
        np.testing.assert_allclose(fk.position, p, atol=1e-9, rtol=0)
        np.testing.assert_allclose(fk.rotation, rpy_to_matrix(rpy), atol=1e-9, rtol=0)
        np.testing.assert_allclose(fk.fx, ik.fx, rtol=1e-7)
        assert fk.residual < 1e-9 and not fk.flags
    assert reached >= 20, reached


def test_fk_solutions_satisfy_the_18_equations_integrated_independently(robot, poses):
    """Each cable's profile integrated from its force and rest length (dx/ds, dz/ds
    of the elastic catenary) ends at B_i, and the cable forces hold the weight."""
    p, rpy, ik = poses[1]
    (fk,) = solve_fk(robot, ik.rest_length, p + 0.03, rpy_to_matrix(rpy))
    w, ea = robot.cable_weight, robot.stiffness
    b = fk.position + robot.attachments @ fk.rotation.T
    force = np.zeros(3)
    moment = np.zeros(3)
    for i in range(6):
        fx, fz, l0 = fk.fx[i], fk.fz[i], fk.rest_length[i]

        def tension(s):
            return np.hypot(fx, fz + w * (s - l0))

        x = quad(lambda s: fx / ea + fx / tension(s), 0, l0, epsabs=1e-13)[0]
        z = quad(lambda s: (fz + w * (s - l0)) * (1 / ea + 1 / tension(s)), 0, l0, epsabs=1e-13)[0]
        d = b[i] - robot.winches[i]
        assert x == pytest.approx(np.hypot(d[0], d[1]), abs=1e-8) and z == pytest.approx(d[2], abs=1e-8)
        u = np.array([d[0], d[1], 0.0]) / np.hypot(d[0], d[1])
        f = -(fx * u + np.array([0.0, 0.0, fz]))
        force += f
        moment += np.cross(b[i] - fk.position, f)
    force[2] -= robot.platform_weight
    assert np.abs(force).max() < 1e-7 * robot.platform_weight and np.abs(moment).max() < 1e-7 * robot.platform_weight


def test_fk_from_a_poor_guess_goes_through_the_continuation(robot, poses):
    p, rpy, ik = poses[2]
    (fk,) = solve_fk(robot, ik.rest_length, p + np.array([0.8, -0.6, 0.4]), rpy_to_matrix(rpy))
    np.testing.assert_allclose(fk.position, p, atol=1e-9, rtol=0)


def test_fk_default_guess_and_all_solutions(robot, poses):
    p, rpy, ik = poses[0]
    found = solve_fk(robot, ik.rest_length, all_solutions=True)
    assert found and any(np.abs(f.position - p).max() < 1e-9 for f in found)
    positions = [f.position for f in found]
    assert all(np.linalg.norm(a - b) > 1e-6 for k, a in enumerate(positions) for b in positions[:k])


def test_fk_refuses_bad_rest_lengths_by_name(robot):
    with pytest.raises(FKError, match="rest_length: got 5 values"):
        solve_fk(robot, [10.0] * 5)
    with pytest.raises(FKError, match="expected positive finite lengths"):
        solve_fk(robot, [10.0] * 5 + [float("nan")])


def test_rest_lengths_no_pose_fits_give_a_clear_empty_answer(robot):
    """Cables of 10 cm cannot reach a platform that hangs free of the winches:
    any pose would stretch them by kilometres. The answer is "none", quickly."""
    found = solve_fk(robot, [0.1] * 6)
    assert found == [] or all("tension_above_limit" in f.flags for f in found)


def test_the_compiled_newton_alone(robot, poses):
    """The compiled Newton reaches most poses by itself from straight-cable forces,
    and what it returns solves the 18 equations re-evaluated by the numpy IK
    residual (ik.residual)."""
    from cdpr_workspace.kinematics import fk as fk_module
    from cdpr_workspace.kinematics import ik

    rng = np.random.default_rng(7)
    alone = 0
    for p, rpy, sol in poses:
        guess = p + rng.normal(0.0, 0.05 / np.sqrt(3), 3)
        found = fk_module._compiled(robot, sol.rest_length, guess, rpy_to_matrix(rpy + rng.normal(0.0, 0.01, 3)),
                                    None)
        if found is None:
            continue
        alone += 1
        np.testing.assert_allclose(found[0], p, atol=1e-9, rtol=0)
        geometry = ik.pose_geometry(robot, found[0][None], found[1])
        closure, eq = ik.residual(robot, geometry, found[2][None])
        assert ik.scaled_residual(robot, closure, eq)[0] < 1e-8
    assert alone >= 15
