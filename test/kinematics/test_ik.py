"""IK of the 18 equations: Jacobian, Newton step, solutions re-checked by an
independent evaluation of closure and platform equilibrium."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from cdpr_workspace.model import cable
from cdpr_workspace.kinematics import ik
from cdpr_workspace.model.pose import PoseError, rpy_to_matrix
from cdpr_workspace.model.robot import robot_from_dict

from test.support.robots import robot_dict


def independent_check(robot, position, rotation, solution):
    """Closure by integrating the profile, equilibrium by explicit 3-D vector sums.

    Returns (largest closure error [m], largest force error [N], largest moment
    error [N m]).
    """
    w, ea = robot.cable_weight, robot.stiffness
    total_force = np.array([0.0, 0.0, -robot.platform_weight])
    total_moment = np.zeros(3)
    closure_error = 0.0
    for i in range(6):
        b_world = position + rotation @ robot.attachments[i]
        fx, fz, l0 = solution.fx[i], solution.fz[i], solution.rest_length[i]

        def t(s):
            return np.hypot(fx, fz + w * (s - l0))

        x, _ = quad(lambda s: fx * (1 / ea + 1 / t(s)), 0, l0, epsabs=1e-12)
        z, _ = quad(lambda s: (fz + w * (s - l0)) * (1 / ea + 1 / t(s)), 0, l0, epsabs=1e-12)
        horizontal = (b_world - robot.winches[i])[:2]
        u = horizontal / np.linalg.norm(horizontal)
        end = robot.winches[i] + np.array([x * u[0], x * u[1], z])
        closure_error = max(closure_error, np.abs(end - b_world).max())
        force_on_platform = -np.array([fx * u[0], fx * u[1], fz])
        total_force += force_on_platform
        total_moment += np.cross(b_world - position, force_on_platform)
    return closure_error, np.abs(total_force).max(), np.abs(total_moment).max()


def test_start_pose_converges_and_balances(robot, start_position):
    solutions = ik.solve_ik(robot, start_position)
    assert len(solutions) == 1
    sol = solutions[0]
    assert sol.residual < 1e-9 and np.all(sol.fx > 0) and np.all(sol.rest_length > 0)
    closure_error, force_error, moment_error = independent_check(robot, start_position, np.eye(3), sol)
    assert closure_error < 1e-8
    assert force_error < 1e-6 and moment_error < 1e-6
    # Short, nearly straight cables: rest length close to the chord.
    chord = np.linalg.norm(start_position + robot.attachments - robot.winches, axis=1)
    assert np.all(np.abs(sol.rest_length - chord) < 0.01 * chord)


def test_non_identity_orientation_balances(robot):
    position = np.array([3.0, 8.0, 2.0])
    rotation = rpy_to_matrix([0.1, -0.05, 0.3])
    solutions = ik.solve_ik(robot, position, rotation)
    assert solutions, "no IK solution at a tilted pose inside the workspace"
    errors = independent_check(robot, position, rotation, solutions[0])
    assert errors[0] < 1e-8 and errors[1] < 1e-6 and errors[2] < 1e-6
    # The same orientation given as a quaternion (x, y, z, w) gives the same answer.
    from scipy.spatial.transform import Rotation

    quaternion = Rotation.from_matrix(rotation).as_quat()
    again = ik.solve_ik(robot, position, quaternion)
    np.testing.assert_allclose(again[0].rest_length, solutions[0].rest_length, rtol=1e-9)


def test_orientations_agree_with_scipy_and_reflections_are_refused():
    """One quaternion (a service request's) gives scipy's rotation and, bit for bit,
    the batched conversion's; a 3x3 matrix of determinant -1 is refused, and so is
    one whose |R R^T - I| (computed by numpy, independently) exceeds 1e-6."""
    from scipy.spatial.transform import Rotation

    from cdpr_workspace.model.pose import as_rotation, quaternion_to_matrix, quaternions_to_matrices

    rng = np.random.default_rng(4)
    for _ in range(200):
        q = rng.normal(size=4) * 10.0 ** rng.uniform(-3, 3)  # not normalised
        matrix = quaternion_to_matrix(q)
        np.testing.assert_allclose(matrix, Rotation.from_quat(q).as_matrix(), atol=1e-12)
        assert np.array_equal(matrix, quaternions_to_matrices(q[None] / math.hypot(*q))[0])
        assert np.array_equal(as_rotation(matrix), matrix)
        with pytest.raises(PoseError, match="determinant -1"):
            as_rotation(matrix @ np.diag([1.0, 1.0, -1.0]))
        # Orthonormal within 1e-6 (the largest entry of |R R^T - I|), as numpy computes it.
        noisy = matrix + rng.normal(size=(3, 3)) * 10.0 ** rng.uniform(-9, -4)
        error = np.abs(noisy @ noisy.T - np.eye(3)).max()
        if error < 0.9e-6:
            assert np.array_equal(as_rotation(noisy), noisy)
        elif error > 1.1e-6:
            with pytest.raises(PoseError, match="orthonormal"):
                as_rotation(noisy)
    for bad in (np.full((3, 3), np.nan), np.where(np.eye(3) > 0, np.inf, 0.0), 2.0 * np.eye(3)):
        with pytest.raises(PoseError, match="finite orthonormal"):
            as_rotation(bad)


def test_full_jacobian_matches_central_differences(robot, start_position):
    geometry = ik.pose_geometry(robot, start_position[None])
    y = ik.solve_ik(robot, start_position)[0].unknowns[None] * 1.01  # off the solution
    jac = ik.jacobian(robot, geometry, y)[0]

    def flat_residual(v):
        r_c, eq = ik.residual(robot, geometry, v.reshape(1, 6, 3))
        return np.concatenate([r_c[0].ravel(), eq[0]])

    v = y.ravel()
    for k in range(18):
        h = 1e-6 * max(1.0, abs(v[k]))
        up, down = v.copy(), v.copy()
        up[k] += h
        down[k] -= h
        numeric = (flat_residual(up) - flat_residual(down)) / (2 * h)
        np.testing.assert_allclose(jac[:, k], numeric, rtol=1e-5, atol=1e-9)


def test_reduced_newton_step_equals_full_newton_step(robot, start_position):
    geometry = ik.pose_geometry(robot, start_position[None])
    y = ik.solve_ik(robot, start_position)[0].unknowns[None] * np.array([1.05, 0.97, 1.002])
    r_c, eq = ik.residual(robot, geometry, y)
    full = np.linalg.solve(ik.jacobian(robot, geometry, y)[0], -np.concatenate([r_c[0].ravel(), eq[0]]))
    one_step = ik.newton(robot, geometry, y, max_iterations=1).y[0]
    full = full.reshape(6, 3)
    # fz is updated additively, fx and L0 multiplicatively: Newton in log fx, log L0.
    np.testing.assert_allclose(one_step[:, 1] - y[0, :, 1], full[:, 1], rtol=1e-8)
    np.testing.assert_allclose(np.log(one_step[:, 0] / y[0, :, 0]), full[:, 0] / y[0, :, 0], rtol=1e-8)
    np.testing.assert_allclose(np.log(one_step[:, 2] / y[0, :, 2]), full[:, 2] / y[0, :, 2], rtol=1e-8)


def test_batched_newton_equals_pose_by_pose(robot, start_position):
    rng = np.random.default_rng(3)
    positions = start_position + np.c_[rng.uniform(-0.05, 0.05, (20, 2)), np.zeros(20)]
    seed = np.repeat(ik.solve_ik(robot, start_position)[0].unknowns[None], 20, axis=0)
    batch = ik.newton(robot, ik.pose_geometry(robot, positions), seed)
    assert batch.converged.all()
    for j in range(20):
        one = ik.newton(robot, ik.pose_geometry(robot, positions[j : j + 1]), seed[j : j + 1])
        np.testing.assert_allclose(batch.y[j], one.y[0], rtol=1e-12)
        assert batch.iterations[j] == one.iterations[0]


def test_newton_from_a_far_guess_fails_cleanly(robot, start_position):
    geometry = ik.pose_geometry(robot, start_position[None])
    bad = np.tile([1e-3, 1e4, 1e3], (1, 6, 1))
    result = ik.newton(robot, geometry, bad, max_iterations=5)
    assert not result.converged[0] and result.iterations[0] <= 5


def test_symmetric_robot_gives_symmetric_solution():
    # Mirror pairs about the plane x = 0: cables (0, 1), (2, 3), (4, 5).
    winches = [[-6, -4, 9], [6, -4, 9], [-7, 3, 10], [7, 3, 10], [-3, 9, 8.5], [3, 9, 8.5]]
    attachments = [[-0.3, -0.5, 0], [0.3, -0.5, 0], [-0.4, 0.2, -0.1], [0.4, 0.2, -0.1],
                   [-0.2, 0.6, 0.05], [0.2, 0.6, 0.05]]
    robot = robot_from_dict(robot_dict(winches=winches, attachments=attachments))
    sol = ik.solve_ik(robot, [0.0, 2.0, 3.0])[0]
    for i, j in [(0, 1), (2, 3), (4, 5)]:
        assert sol.rest_length[i] == pytest.approx(sol.rest_length[j], rel=1e-9)
        assert sol.fx[i] == pytest.approx(sol.fx[j], rel=1e-9)
        assert sol.fz[i] == pytest.approx(sol.fz[j], rel=1e-9)


def test_slack_cable_pose_found_through_search(robot):
    # Straight massless cables would need a negative tension in cable 6 here.
    position = np.array([3.0, 8.0, 5.0])
    tensions, feasible = ik.rigid_statics(robot, ik.pose_geometry(robot, position[None]))
    assert not feasible[0]
    sol = ik.solve_ik(robot, position)[0]
    errors = independent_check(robot, position, np.eye(3), sol)
    assert errors[0] < 1e-7 and errors[1] < 1e-6 and errors[2] < 1e-6


def test_continuation_reaches_the_direct_solution(robot, start_position):
    geometry = ik.pose_geometry(robot, start_position[None])
    tensions, _ = ik.rigid_statics(robot, geometry)
    result, spent = ik.continuation(robot, geometry, ik.straight_guess(geometry, tensions))
    assert result.converged[0] and spent > result.iterations[0]
    direct = ik.solve_ik(robot, start_position)[0]
    np.testing.assert_allclose(result.y[0, :, 2], direct.rest_length, rtol=1e-9)


def test_all_solutions_are_distinct_valid_and_include_the_first(robot, start_position):
    solutions = ik.solve_ik(robot, start_position, all_solutions=True)
    first = ik.solve_ik(robot, start_position)[0]
    assert len(solutions) >= 2  # kilometre-long slack branches exist besides the short one
    np.testing.assert_allclose(solutions[0].rest_length, first.rest_length, rtol=1e-9)
    for a in range(len(solutions)):
        errors = independent_check(robot, start_position, np.eye(3), solutions[a])
        assert errors[0] < 1e-6 and errors[1] < 1e-5 and errors[2] < 1e-5
        for b in range(a):
            assert np.abs(solutions[a].rest_length - solutions[b].rest_length).max() > 1e-4
    long_ones = [s for s in solutions if s.rest_length.max() > 50]
    assert long_ones and all("below_ground" in s.flags for s in long_ones)


def test_reported_quantities_are_consistent(robot, start_position):
    sol = ik.solve_ik(robot, start_position)[0]
    w = robot.cable_weight
    np.testing.assert_allclose(sol.tension_at_platform, np.hypot(sol.fx, sol.fz))
    np.testing.assert_allclose(sol.tension_at_winch, np.hypot(sol.fx, sol.fz - w * sol.rest_length))
    # Hanging below the winches, taut: the lowest point of each cable is B.
    b_z = start_position[2] + robot.attachments[:, 2]
    np.testing.assert_allclose(sol.lowest_point_z, b_z, atol=1e-9)
    assert 1 <= sol.condition_number < ik.SINGULAR_CONDITION


def test_condition_number_grows_towards_a_singularity(robot):
    # A tiny platform whose attachment points all coincide cannot resist moments:
    # the reduced Jacobian loses rank as the attachments shrink.
    conds = []
    for size in (0.5, 0.05, 0.005):
        shrunk = robot_from_dict(robot_dict(attachments=(np.array(robot_dict()["attachments"]) * size / 0.5).tolist()))
        geometry = ik.pose_geometry(shrunk, [[3.0, 8.0, 2.0]])
        sol = ik.solve_ik(shrunk, [3.0, 8.0, 2.0])[0]
        conds.append(ik.condition_number(shrunk, geometry, sol.unknowns[None])[0][0])
    assert conds[0] < conds[1] < conds[2]


def test_degenerate_pose_is_refused(robot):
    below = robot.winches[0] - robot.attachments[0] - np.array([0, 0, 5.0])
    with pytest.raises(PoseError, match="straight below"):
        ik.solve_ik(robot, below)


def test_no_solution_far_outside(robot):
    assert ik.solve_ik(robot, [40.0, 40.0, 2.0]) == []


def test_an_escaped_solution_is_a_solution_but_not_in_the_workspace():
    """At (-0.5, 7, 2) on MARIONET-CRANE the first solution has cable 5 about 1.8 km
    long: the 18 equations hold there (re-evaluated), solve_ik returns it flagged
    ``escaped`` (its rest length over its chord, computed here, is above the
    bound), and check_pose answers no_solution."""
    from cdpr_workspace import load_robot
    from cdpr_workspace.reach.pose_check import check_pose

    robot = load_robot("config/marionet_crane.yaml")
    position = np.array([-0.5, 7.0, 2.0])
    solution = ik.solve_ik(robot, position)[0]
    geometry = ik.pose_geometry(robot, position[None])
    closure, equilibrium = ik.residual(robot, geometry, solution.unknowns[None])
    assert ik.scaled_residual(robot, closure, equilibrium)[0] < 1e-8
    chord = np.linalg.norm(position + robot.attachments - robot.winches, axis=1)
    assert (solution.rest_length / chord).max() > robot.escape_rest_ratio
    assert "escaped" in solution.flags
    check = check_pose(robot, position)
    assert not check.reachable and check.condition == "no_solution"
    near = ik.solve_ik(robot, [3.0, 8.0, 2.0])[0]  # the start pose, cables a chord long
    assert "escaped" not in near.flags and (near.rest_length / np.linalg.norm(
        [3.0, 8.0, 2.0] + robot.attachments - robot.winches, axis=1)).max() < 2
    # The bound is the robot's: just above this solution's ratio, or none, and
    # the same solution is in; just below, it has escaped.
    ratio = (solution.rest_length / chord).max()
    for loose in (robot.with_escape_bound(1.01 * ratio), robot.with_escape_bound(math.inf)):
        same = ik.solve_ik(loose, position, initial_guess=solution.unknowns)[0]
        np.testing.assert_allclose(same.unknowns, solution.unknowns, rtol=1e-9)
        assert "escaped" not in same.flags
        assert check_pose(loose, position, seed=solution.unknowns).condition != "no_solution"
    tight = robot.with_escape_bound(0.99 * ratio)
    assert "escaped" in ik.solve_ik(tight, position, initial_guess=solution.unknowns)[0].flags

