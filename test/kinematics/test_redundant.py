"""Redundant robots (n > 6 cables): the tension distribution of docs/method.md,
section 11, against independent evidence: the 2n + 6 equations' residuals, the
rigid limit's linear program (scipy's linprog, test/support/wrench_lp.py), a family that
cannot do better, and a solution that moves continuously along a path."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import null_space
from scipy.optimize import least_squares

from cdpr_workspace import solve_ik
from cdpr_workspace.kinematics import ik
from cdpr_workspace.model.cable import lowest_point
from cdpr_workspace.model.conditions import Limits
from cdpr_workspace.model.config_file import ConfigError
from cdpr_workspace.model.robot import load_robot, robot_from_dict, share_file
from cdpr_workspace.section.border import SectionRequest, cross_section

from test.support.robots import cogiro_with
from test.support.wrench_lp import far_grid_points, rigid_feasible

Z = 2.5
T_MIN, T_MAX = 100.0, 2000.0  # N, the limits of the weightless comparison


@pytest.fixture(scope="module")
def cogiro():
    return load_robot(share_file("config", "cogiro_8.yaml"))


def test_robot_files_take_3_to_12_cables_and_refuse_others():
    import yaml

    data = yaml.safe_load(share_file("config", "cogiro_8.yaml").read_text())
    assert robot_from_dict(data).n_cables == 8
    for count, reason in ((13, "3 to 12 points"), (2, "3 to 12 points")):
        bad = dict(data, winches=[[float(k), 0.0, 6.0] for k in range(count)],
                   attachments=[[0.0, 0.0, 0.0]] * count)
        with pytest.raises(ConfigError, match=rf"winches: .*{reason}"):
            robot_from_dict(bad)
    with pytest.raises(ConfigError, match="attachments: .*exactly 8 points"):
        robot_from_dict(dict(data, attachments=data["attachments"][:7]))


@pytest.mark.parametrize("position", [(7.5, 5.5, 2.5), (3.0, 3.0, 2.5), (11.0, 8.0, 4.0), (7.5, 5.5, 5.0)])
def test_the_reported_solution_solves_the_2n_plus_6_equations(cogiro, position):
    """Residuals by ik.residual (numpy, not the kernel) of all 22 equations."""
    (sol,) = solve_ik(cogiro, position)
    geometry = ik.pose_geometry(cogiro, [position])
    closure, equilibrium = ik.residual(cogiro, geometry, sol.unknowns[None])
    assert closure.shape == (1, 8, 2)
    assert np.abs(closure).max() < 1e-8  # m
    assert np.abs(equilibrium[0, :3]).max() < 1e-6 * cogiro.platform_weight
    assert np.all(sol.fx > 0) and not sol.flags


def _soft_min(robot, y):
    """Phi of section 11 at the robot's starting sharpness."""
    kappa = ik.distribution_sharpness(robot)
    t_max, floor = ik.distribution_limits(robot)
    w = robot.cable_weight
    fx, fz, l0 = y[:, 0], y[:, 1], y[:, 2]
    ta, tb = np.hypot(fx, fz - w * l0), np.hypot(fx, fz)
    sags = (fz >= 0) & (fz <= w * l0)
    low = np.where(sags, fx, np.minimum(ta, tb))
    m = np.concatenate([(low - floor) / t_max, (t_max - tb) / t_max, (t_max - ta) / t_max])
    return m.min() - math.log(np.exp(-kappa * (m - m.min())).sum()) / kappa


def test_no_solution_of_the_family_near_the_reported_one_has_a_larger_soft_minimum(cogiro):
    """The reported solution maximises Phi over the family: moving along the
    family's tangent (the null space of the full 22 x 24 Jacobian, by SVD) and
    back onto the equations (the product's Newton with the family frozen is not
    used: MINPACK-free projection by Gauss-Newton on ik.residual) never raises
    Phi by more than rounding."""
    position = (3.0, 3.0, 2.5)
    (sol,) = solve_ik(cogiro, position)
    geometry = ik.pose_geometry(cogiro, [position])
    y0 = sol.unknowns
    phi0 = _soft_min(cogiro, y0)
    scale = np.tile([cogiro.platform_weight, cogiro.platform_weight, 1.0], 8)
    jac = ik.jacobian(cogiro, geometry, y0[None])[0] * scale  # columns in scaled unknowns
    tangent = null_space(jac)
    assert tangent.shape[1] == 2  # n - 6 directions
    for k in range(2):
        for sign in (1.0, -1.0):
            u = y0.ravel() / scale + sign * 1e-3 * tangent[:, k]
            for _ in range(8):  # Gauss-Newton back onto the 22 equations
                closure, eq = ik.residual(cogiro, geometry, (u * scale).reshape(1, 8, 3))
                f = np.r_[closure.ravel(), eq[0]]
                j = ik.jacobian(cogiro, geometry, (u * scale).reshape(1, 8, 3))[0] * scale
                u = u - np.linalg.lstsq(j, f, rcond=None)[0]
            assert np.abs(f).max() < 1e-9
            assert _soft_min(cogiro, (u * scale).reshape(8, 3)) <= phi0 + 1e-9


def _slack_member(robot, geometry, y, cable, fx):
    """A solution of the 2n + 6 equations in the family of ``y`` with cable
    ``cable``'s fx lowered to ``fx`` [N] (and cable 1's kept, fixing the second
    redundancy): scipy's least squares on the equations, fx lowered in steps."""
    v = y.ravel().copy()

    def equations(v, target):
        u = v.reshape(-1, 3).copy()
        u[cable, 0] = target
        closure, eq = ik.residual(robot, geometry, u[None])
        return np.r_[closure[0].ravel(), eq[0] / 100.0, (u[0, 0] - y[0, 0]) / 100.0]

    for target in np.geomspace(y[cable, 0], fx, 6)[1:]:
        v = least_squares(equations, v, args=(target,), xtol=1e-15, ftol=1e-15, gtol=1e-15).x
        v[3 * cable] = target
    return v.reshape(-1, 3)


def test_a_cable_lying_on_the_ground_is_lifted_along_its_curve(cogiro):
    """From a solution of the family whose cable 3 has 1 N of fx and lies on
    the ground (its rest length 4 times its chord), straight steps of the
    distribution all miss the equations (its rest length changes by metres for
    a newton of fx); the steps along the curve climb: Newton ends on the
    equations with that cable in the air and a larger smallest tension."""
    position = np.array([10.99, 8.35, Z])
    geometry = ik.pose_geometry(cogiro, position[None])
    fresh = solve_ik(cogiro, position)[0].unknowns
    seed = _slack_member(cogiro, geometry, fresh, 2, 1.0)
    closure, eq = ik.residual(cogiro, geometry, seed[None])
    assert max(np.abs(closure).max(), np.abs(eq).max()) < 1e-9
    altitude = cogiro.winches[:, 2]
    low = lowest_point(seed[:, 0], seed[:, 1], seed[:, 2], cogiro.cable_weights, cogiro.stiffnesses) + altitude
    chord = math.hypot(geometry.x_b[0, 2], geometry.z_b[0, 2])
    assert low[2] < cogiro.ground_altitude - 10.0 and seed[2, 2] > 4 * chord
    result = ik.newton(cogiro, geometry, seed[None], stall_after=2)
    y = result.y[0]
    assert result.converged[0] and result.residual[0] < 1e-9
    closure, eq = ik.residual(cogiro, geometry, y[None])
    assert max(np.abs(closure).max(), np.abs(eq).max()) < 1e-6  # m and N
    low = lowest_point(y[:, 0], y[:, 1], y[:, 2], cogiro.cable_weights, cogiro.stiffnesses) + altitude
    assert np.all(low > cogiro.ground_altitude + 2.0)
    assert y[2, 0] > 5.0 * seed[2, 0]


def test_the_1_cm_section_of_an_8_cable_robot_is_bounded_only_round_its_frame(cogiro):
    """CoGiRo-size-8 with tension + ground at 1 cm: its border runs round the
    frame, within 1 m of its sides, and its area is the 2 cm section's to
    0.5 %.  Before the distribution stepped along slack cables' curves, solutions
    with a cable on the ground spread from the corners over a third of the frame
    and in and out poses interleaved there (98 878 border poses; 11 180 now)."""
    request = dict(altitude=Z, start=(7.5, 5.5), conditions=("tension", "ground"))
    fine = cross_section(cogiro, SectionRequest(alpha=0.01, **request))
    coarse = cross_section(cogiro, SectionRequest(alpha=0.02, **request))
    frame = cogiro.winches[:, :2]
    inset = np.minimum.reduce([fine.x - frame[:, 0].min(), frame[:, 0].max() - fine.x,
                               fine.y - frame[:, 1].min(), frame[:, 1].max() - fine.y])
    assert inset.max() < 1.0, f"a border pose {inset.max():.2f} m inside the frame"
    assert fine.polygons.area == pytest.approx(coarse.polygons.area, rel=5e-3)


def _meets_the_tension_limits(robot, position, y):
    """``y`` solves the 2n + 6 equations at ``position`` (ik.residual, numpy)
    and keeps every tension within the distribution's limits: the tensions at
    both ends (the largest along a cable) at most t_max, fx (at most the
    smallest) at least the floor."""
    geometry = ik.pose_geometry(robot, np.asarray(position, dtype=float)[None])
    closure, equilibrium = ik.residual(robot, geometry, y[None])
    t_max, floor = ik.distribution_limits(robot)
    fx, fz, l0 = y[:, 0], y[:, 1], y[:, 2]
    ends = np.r_[np.hypot(fx, fz), np.hypot(fx, fz - robot.cable_weights * l0)]
    return bool(np.abs(closure).max() < 1e-8 and np.abs(equilibrium).max() < 1e-6 * robot.platform_weight
                and np.all(ends <= np.r_[t_max, t_max]) and fx.min() >= floor)


@pytest.fixture(scope="module")
def frame_8():
    return load_robot(share_file("config", "frame_8_fully_constrained.yaml"))


def test_an_over_tensioned_member_climbs_within_a_sections_budget(frame_8):
    """frame-8-fully-constrained at (13.1, 7.2, 3) m, from a member of the
    family with cable 2 above its 13.73 kN limit (scipy's least squares on the
    equations, cable 2's fx raised to 13.05 kN: the solution a section's out
    neighbour handed on).  With a section's budget (12 iterations, stall after
    4), Newton ends on a member that meets every tension limit, checked in
    numpy.  The tree before, whose long ascents were halved until they stayed
    near the equations, stopped after 13 iterations with cable 2 at 13.82 kN:
    the section called the pose out."""
    position = np.array([13.1, 7.2, 3.0])
    geometry = ik.pose_geometry(frame_8, position[None])
    fresh = solve_ik(frame_8, position)[0].unknowns
    assert _meets_the_tension_limits(frame_8, position, fresh)
    seed = _slack_member(frame_8, geometry, fresh, 1, 13050.0)
    closure, eq = ik.residual(frame_8, geometry, seed[None])
    assert max(np.abs(closure).max(), np.abs(eq).max()) < 1e-9
    assert np.hypot(seed[1, 0], seed[1, 1]) > frame_8.max_tension
    result = ik.newton(frame_8, geometry, seed[None], max_iterations=12, stall_after=4)
    assert result.converged[0]
    assert _meets_the_tension_limits(frame_8, position, result.y[0])


def test_a_section_calls_no_pose_out_where_check_pose_holds_a_witness(frame_8):
    """Every out border pose of frame-8-fully-constrained's 10 cm section
    (tension + ground) is checked alone by check_pose; where that says in, its
    solution is verified in numpy (equations, tension limits, lowest points
    above the ground).  No such witness may exist: the section would have called
    a reachable pose out.  The tree before had 43 of 728 border poses so
    (scripts/section_vs_check.py)."""
    from cdpr_workspace.reach.pose_check import check_pose

    conditions = ("tension", "ground")
    section = cross_section(frame_8, SectionRequest(altitude=3.0, alpha=0.1, start=(7.5, 5.5),
                                                    conditions=conditions))
    altitude = frame_8.winches[:, 2]
    witnesses = []
    for k in np.flatnonzero(~section.inside):
        position = (float(section.x[k]), float(section.y[k]), 3.0)
        check = check_pose(frame_8, position, conditions=conditions)
        if not check.reachable:
            continue
        y = check.solution.unknowns
        low = lowest_point(y[:, 0], y[:, 1], y[:, 2], frame_8.cable_weights, frame_8.stiffnesses) + altitude
        if _meets_the_tension_limits(frame_8, position, y) and low.min() >= frame_8.ground_altitude:
            witnesses.append(position[:2])
    assert (~section.inside).sum() > 200
    assert witnesses == []


def test_a_section_goes_on_where_the_family_it_follows_ends(frame_8):
    """frame-8-fully-constrained at z = 3 m, 2 cm, tension + ground, about
    (13.74, 5.56) m: the family the section follows from (13, 5.56) m ends
    between 13.72 and 13.74 m (Newton fails from it, in sub-steps too), while
    another family holds the platform there.  The tree before called that pose
    and the band beyond it no_solution (252 such false outs over the whole 2 cm
    section, scripts/section_vs_check.py).  Now the failed border poses are
    solved alone: (13.74, 5.56) m is in with a solution of its own, which
    solves the 2n + 6 equations within the tension limits (numpy), and no
    border pose still labelled no_solution or singular has a solution that
    check_pose finds.  The border poses out by tension are polished: without
    that, 20 of them here were reachable for check_pose; now none is."""
    from cdpr_workspace.reach.pose_check import check_pose

    conditions = ("tension", "ground")
    section = cross_section(frame_8, SectionRequest(altitude=3.0, alpha=0.02, start=(13.0, 5.56),
                                                    conditions=conditions, region=(12.4, 14.6, 4.4, 6.6)))
    assert section.stats["poses_reached_alone"] > 0
    assert len(set(zip(section.x.tolist(), section.y.tolist()))) == section.x.size  # each border pose once
    k = int(np.flatnonzero(np.isclose(section.x, 13.74) & np.isclose(section.y, 5.56))[0])
    assert section.inside[k] and section.own_solution[k]
    assert _meets_the_tension_limits(frame_8, (13.74, 5.56, 3.0), section.solutions[k])
    assert section.stats["poses_polished_in"] > 0
    failed = np.isin(section.condition, ("no_solution", "singular"))
    over = section.condition == "tension"
    assert over.sum() > 50
    for k in np.flatnonzero(failed | over):
        check = check_pose(frame_8, (float(section.x[k]), float(section.y[k]), 3.0), conditions=conditions)
        if failed[k]:
            assert check.solution is None or "escaped" in check.solution.flags, (section.x[k], section.y[k])
        else:
            assert not check.reachable, (section.x[k], section.y[k])


@pytest.mark.parametrize("max_poses", [500, 1500])
def test_a_pose_budget_bounds_the_poses_solved_alone_too(frame_8, max_poses):
    """The same section cut by a pose budget: during the propagation (500),
    no pose is solved alone; during the poses solved alone (1500: the section
    solves 2113 poses without a budget, 86 of them alone), they stop at the
    budget.
    Either way the section says it was cut, and solves no more poses than
    the budget."""
    section = cross_section(frame_8, SectionRequest(altitude=3.0, alpha=0.02, start=(13.0, 5.56),
                                                    conditions=("tension", "ground"), region=(12.4, 14.6, 4.4, 6.6),
                                                    max_poses=max_poses, polygon_tolerance=None))
    assert section.truncated and "pose budget" in section.stats["truncated_reason"]
    assert section.stats["poses_solved"] <= max_poses
    if max_poses == 500:
        assert section.stats["poses_solved_alone"] == 0
    else:
        assert section.stats["poses_solved_alone"] > 0


@pytest.fixture(scope="module")
def weightless_section():
    """CoGiRo-size-8 with cables 10^4 times lighter, its section at 10 cm with
    tensions between T_MIN and T_MAX."""
    robot = cogiro_with(linear_density=0.079e-4)
    limits = Limits(min_tension=T_MIN, max_tension=T_MAX)
    section = cross_section(robot, SectionRequest(altitude=Z, alpha=0.1, start=(7.5, 5.5),
                                                  conditions=("tension", "min_tension"), limits=limits))
    return robot, section


def test_the_weightless_8_cable_section_is_the_linear_program_workspace(weightless_section):
    """Away from the border (farther than 2 alpha), the section's inside (its
    closed chains, holes subtracted) and the LP's wrench-feasible poses agree
    on at least 99.5 % of a 0.25 m grid."""
    robot, section = weightless_section
    assert section.polygons.area > 1.0
    agree = total = 0
    grid = np.arange(0.25, 15.0, 0.25), np.arange(0.25, 11.0, 0.25)
    for x, y, inside in far_grid_points(section, *grid, 2 * section.alpha):
        total += 1
        agree += inside == rigid_feasible(robot, (x, y, Z), [(T_MIN, T_MAX)] * robot.n_cables)
    assert total > 500
    assert agree / total >= 0.995, f"{agree} of {total} grid points agree"


def test_the_reported_rest_lengths_move_continuously_along_a_path(cogiro):
    """5 m along a line at 1 cm steps, each solve seeded by the previous one (as
    a controller streams them): no rest length jumps by 1 cm or more."""
    previous, jumps = None, []
    for x in np.arange(5.0, 10.0001, 0.01):
        (sol,) = solve_ik(cogiro, (x, 4.0, 2.5), initial_guess=previous)
        if previous is not None:
            jumps.append(np.abs(sol.rest_length - previous[:, 2]).max())
        previous = sol.unknowns
    assert max(jumps) < 0.01


def _smallest_margin(robot, sol) -> float:
    """The tension distribution's smallest margin of a solution (docs/method.md,
    section 11): every cable within [fx floor, max tension], over max tension."""
    t_max, floor = ik.distribution_limits(robot)
    highest = np.maximum(sol.tension_at_winch, sol.tension_at_platform)
    return float(min(((t_max - highest) / t_max).min(), ((sol.fx - floor) / t_max).min()))


@pytest.mark.parametrize("name,position,escaped", [
    ("cogiro_8.yaml", (7.0, 5.0, 3.0), 0),
    ("frame_8_fully_constrained.yaml", (7.5, 5.5, 3.0), 0),
    # a nearly slack cable with the smallest margin: the distribution is flat along the others' forces
    ("frame_8_fully_constrained.yaml", (10.85, 4.93, 5.03), 0),
    ("frame_8_fully_constrained.yaml", (9.41, 4.32, 3.02), 1),  # and a family with a slack cable kilometres long
])
def test_all_solutions_lists_one_member_per_family(name, position, escaped):
    """all_solutions on a redundant pose: the search's members are points of
    continuous families (several, distinct to 1e-6: the raw search), the answer
    one member per family. Each solves the 2n + 6 equations (numpy), the first
    meets the tension limits at least as well as the single answer, and the
    others are the escaped branches, flagged."""
    robot = load_robot(share_file("config", name))
    geometry = ik.pose_geometry(robot, [position], np.eye(3))
    raw, _ = ik.search_solutions(robot, geometry, solve_ik(robot, position)[0].unknowns)
    assert len(raw.y) > 1 + escaped
    (first,) = solve_ik(robot, position)
    every = solve_ik(robot, position, all_solutions=True)
    assert len(every) == 1 + escaped
    for sol in every:
        closure, equilibrium = ik.residual(robot, geometry, sol.unknowns[None])
        assert np.abs(closure).max() < 1e-8 and np.abs(equilibrium).max() < 1e-6 * robot.platform_weight
    assert every[0].flags == () and _smallest_margin(robot, every[0]) >= _smallest_margin(robot, first) - 1e-9
    np.testing.assert_allclose(every[0].rest_length, first.rest_length, rtol=0.1)
    assert all("escaped" in sol.flags for sol in every[1:])
