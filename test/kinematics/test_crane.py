"""Under-constrained cranes (3 and 4 cables, kinematics/crane.py): the IK with
free angles against independent evidence: the 2n + 6 residuals, and the
orientation a direct minimisation of the potential energy gives; sections,
paths, FK, pose checks, the stream and the atlas with an orientation per
pose; a start solution and the certificates refused with the reason."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation

from cdpr_workspace import solve_ik
from cdpr_workspace.kinematics import ik
from cdpr_workspace.model.pose import rpy_to_matrix
from cdpr_workspace.model.robot import load_robot, robot_from_dict, share_file
from cdpr_workspace.reach.path import Follower, PathRequest, check_path
from cdpr_workspace.atlas.levels import AtlasRequest, atlas
from cdpr_workspace.kinematics.fk import solve_fk
from cdpr_workspace.model.pose import PoseError
from cdpr_workspace.reach.pose_check import check_pose
from cdpr_workspace.section.border import SectionError, SectionRequest, cross_section

CRANES = {3: ("marionet_crane_3.yaml", (0.0, 0.0, 0.0)), 4: ("marionet_crane_4.yaml", (0.0, 0.0, -0.5))}


@pytest.mark.parametrize("n", [3, 4])
@pytest.mark.parametrize("position", [(3.0, 8.0, 2.0), (2.0, 6.0, 4.0)])
def test_the_crane_ik_solves_its_2n_plus_6_equations_with_the_imposed_angles_kept(n, position):
    name, rpy = CRANES[n]
    robot = load_robot(share_file("config", name))
    (sol,) = solve_ik(robot, position, rpy)
    assert sol.free_angles == (("roll", "pitch", "yaw") if n == 3 else ("roll", "pitch"))
    if n == 4:
        assert sol.rpy[2] == pytest.approx(rpy[2], abs=1e-12)  # the imposed yaw
    geometry = ik.pose_geometry(robot, [position], rpy_to_matrix(sol.rpy))
    closure, equilibrium = ik.residual(robot, geometry, sol.unknowns[None])
    assert np.abs(closure).max() < 1e-8 and np.abs(equilibrium).max() < 1e-6 * robot.platform_weight
    assert np.all(sol.fx > 0) and sol.as_dict()["rpy"] == list(sol.rpy)


@pytest.mark.parametrize("n", [3, 4])
def test_every_equilibrium_the_search_finds_solves_the_equations_with_the_imposed_angles_kept(n):
    """all_solutions on a crane: the first solution and the other equilibria the
    multi-start search reaches (turned-over platforms among them), each solving
    the 2n + 6 equations (ik.residual, numpy, at the reported rpy), distinct,
    shortest cables first, and reproducible."""
    name, rpy = CRANES[n]
    robot = load_robot(share_file("config", name))
    position = (3.0, 8.0, 2.0)
    (first,) = solve_ik(robot, position, rpy)
    every = solve_ik(robot, position, rpy, all_solutions=True)
    assert len(every) >= 2
    assert any(np.allclose(s.rest_length, first.rest_length, rtol=1e-9) and np.allclose(s.rpy, first.rpy, atol=1e-9)
               for s in every)
    sums = [float(s.rest_length.sum()) for s in every]
    assert sums == sorted(sums)
    rotations = [Rotation.from_euler("ZYX", s.rpy[::-1]) for s in every]
    for k, sol in enumerate(every):
        if n == 4:
            assert sol.rpy[2] == pytest.approx(rpy[2], abs=1e-9)  # the imposed yaw, also on a turned platform
        geometry = ik.pose_geometry(robot, [position], rpy_to_matrix(sol.rpy))
        closure, equilibrium = ik.residual(robot, geometry, sol.unknowns[None])
        assert np.abs(closure).max() < 1e-8 and np.abs(equilibrium).max() < 1e-6 * robot.platform_weight
        for j in range(k):
            apart = (rotations[k] * rotations[j].inv()).magnitude()
            assert apart > 1e-6 or not np.allclose(sol.rest_length, every[j].rest_length, rtol=1e-6)
    # a turned-over platform: its z axis points down
    assert any(r.apply([0.0, 0.0, 1.0])[2] < 0.0 for r in rotations)
    again = solve_ik(robot, position, rpy, all_solutions=True)
    assert [s.rest_length.tolist() for s in again] == [s.rest_length.tolist() for s in every]


def _weightless(name):
    data = yaml.safe_load(share_file("config", name).read_text())
    data["cable"].update(linear_density=0.079e-4, young_modulus=1e13)
    return robot_from_dict(data, source=name)


@pytest.mark.parametrize("n", [3, 4])
def test_the_free_orientation_minimises_the_potential_energy(n):
    """Weightless, nearly inextensible cables at the rest lengths the IK gives:
    the platform's potential energy m g z_G is smallest, over every pose whose
    cables are no longer than those lengths (SLSQP over position and rotation
    vector, from a pose 5 cm and 0.05 rad away; scipy's Rotation, not the
    product's rpy), at the IK's pose: the equilibrium found is the stable one
    a hanging load takes."""
    name, rpy = CRANES[n]
    robot = _weightless(name)
    position = np.array([3.0, 8.0, 2.0])
    (sol,) = solve_ik(robot, position, rpy)
    rotation = Rotation.from_euler("ZYX", sol.rpy[::-1])
    lengths = sol.rest_length * (1.0 + sol.tension_at_platform / robot.stiffness)  # stretched, to 1e-9 m

    def cable_lengths(q):
        b = q[:3] + Rotation.from_rotvec(q[3:]).apply(np.array(robot.attachments))
        return np.linalg.norm(b - robot.winches, axis=1)

    start = np.r_[position + 0.05, (Rotation.from_rotvec([0.05, -0.05, 0.05]) * rotation).as_rotvec()]
    found = minimize(lambda q: q[2], start, method="SLSQP",
                     constraints=[{"type": "ineq", "fun": lambda q: lengths - cable_lengths(q)}],
                     options={"ftol": 1e-14, "maxiter": 500})
    assert found.success, found.message
    np.testing.assert_allclose(found.x[:3], position, atol=2e-4)
    angle = (Rotation.from_rotvec(found.x[3:]) * rotation.inv()).magnitude()
    assert angle < 2e-3


def _section(n, alpha=0.1, robot=None, conditions=()):
    name, rpy = CRANES[n]
    robot = robot or load_robot(share_file("config", name))
    request = SectionRequest(altitude=2.0, alpha=alpha, start=(3.0, 8.0), rotation=rpy_to_matrix(rpy),
                             conditions=conditions, polygon_tolerance=1e-3, threads=1)
    return robot, cross_section(robot, request)


@pytest.mark.parametrize("n", [3, 4])
def test_a_crane_section_solves_every_pose_with_its_own_orientation(n):
    """Every in border pose's kept solution, at the orientation the section
    reports for it, solves the 2n + 6 equations (numpy's residuals, not the
    kernel's); the imposed yaw of the 4-cable crane is kept; the orientation
    varies over the section (it is solved per pose, not copied)."""
    robot, section = _section(n)
    assert section.polygons.area > 10.0 and not section.truncated
    inside = section.inside & section.own_solution
    assert inside.sum() > 300
    rpy = section.orientation[inside]
    positions = np.c_[section.x[inside], section.y[inside], np.full(inside.sum(), 2.0)]
    rotations = np.array([rpy_to_matrix(r) for r in rpy])
    closure, equilibrium = ik.residual(robot, ik.pose_geometry(robot, positions, rotations), section.solutions[inside])
    assert np.abs(closure).max() < 1e-8 and np.abs(equilibrium).max() < 1e-6 * robot.platform_weight
    if n == 4:
        np.testing.assert_array_equal(rpy[:, 2], -0.5)
    assert np.ptp(rpy[:, 0]) > 0.1 and np.ptp(rpy[:, 1]) > 0.1
    points = section.to_dict()["points"]
    assert all(("rpy" in p) == bool(own) for p, own in zip(points, section.own_solution))


def test_a_weightless_3_cable_section_is_where_rigid_statics_hold_the_platform():
    """Cables 10^4 times lighter: the section's in region (its polygons) against
    an independent criterion on a 25 cm grid, farther than 2 alpha from the
    border: the 6 rigid-statics equations in the 3 free angles and the 3
    tensions (straight cables, MINPACK from the level platform) have a root
    with positive tensions, that the crane IK then continues to the sagging
    cables."""
    from shapely.geometry import Point, Polygon

    from cdpr_workspace.kinematics.crane import _rigid_start

    alpha = 0.05
    robot, section = _section(3, alpha, robot=_weightless(CRANES[3][0]))
    (chain,) = section.polygons.chains
    shape = Polygon(chain.vertices)
    agree = total = 0
    for x in np.arange(-4.0, 10.0, 0.25):
        for y in np.arange(-1.0, 18.0, 0.25):
            if shape.exterior.distance(Point(x, y)) <= 2 * alpha:
                continue
            held = _rigid_start(robot, np.array([x, y, 2.0]), np.zeros(3), robot.free_angles) is not None
            total += 1
            agree += held == shape.contains(Point(x, y))
    assert total > 1500 and agree / total >= 0.995, (agree, total)


@pytest.mark.parametrize("n", [3, 4])
def test_a_crane_path_follows_the_ik_of_every_waypoint_to_the_section_border(n):
    """Along y = 8 m from the start toward the -x border: each reached
    waypoint's solution (continued, with its orientation) equals the crane IK
    solved afresh there from the rigid statics; the branch ends where the
    section's polygonal border crosses the line (to 2 cm)."""
    from shapely.geometry import LineString, Polygon

    robot, section = _section(n)
    rpy = CRANES[n][1]
    xs = np.linspace(3.0, -4.0, 8)
    positions = np.c_[xs, np.full(8, 8.0), np.full(8, 2.0)]
    result = check_path(robot, PathRequest(positions, np.array([rpy_to_matrix(rpy)] * 8)))
    assert result.reached[:3].all() and not result.reached[-1]
    for k in np.flatnonzero(result.reached):
        (fresh,) = solve_ik(robot, positions[k], rpy)
        np.testing.assert_allclose(result.y[k], fresh.unknowns, rtol=1e-7)
        np.testing.assert_allclose(result.solution(k).rpy, fresh.rpy, atol=1e-8)
    line = LineString([positions[0, :2], positions[-1, :2]])
    crossings = [line.intersection(Polygon(c.vertices).exterior) for c in section.polygons.chains]
    end = result.branch_end or result.first_violation
    x_end = end.position[0]
    nearest = min(abs(p.x - x_end) for c in crossings for p in getattr(c, "geoms", [c]) if not c.is_empty)
    assert nearest < 0.02, (x_end, crossings)


@pytest.mark.parametrize("n", [3, 4])
def test_the_crane_fk_returns_the_pose_and_orientation_its_ik_rest_lengths_hold(n):
    """FK is square for every n (2n forces and 6 pose unknowns): from a guess
    30 cm and the level orientation away, the IK's rest lengths give back the
    IK's position and solved orientation, the 2n + 6 residuals vanish (numpy's),
    and the condition number is the IK's."""
    name, rpy = CRANES[n]
    robot = load_robot(share_file("config", name))
    position = np.array([2.0, 6.0, 4.0])
    (sol,) = solve_ik(robot, position, rpy)
    (pose,) = solve_fk(robot, sol.rest_length, position + [0.3, -0.2, 0.1], rpy)
    np.testing.assert_allclose(pose.position, position, atol=1e-9)
    np.testing.assert_allclose(pose.rotation, rpy_to_matrix(sol.rpy), atol=1e-9)
    geometry = ik.pose_geometry(robot, [pose.position], pose.rotation)
    y = np.stack([pose.fx, pose.fz, pose.rest_length], axis=-1)
    closure, equilibrium = ik.residual(robot, geometry, y[None])
    assert np.abs(closure).max() < 1e-8 and np.abs(equilibrium).max() < 1e-6 * robot.platform_weight
    assert pose.condition_number == pytest.approx(sol.condition_number, rel=1e-6)


def test_a_crane_pose_check_and_stream_answer_with_the_solved_orientation():
    """check_pose at the start: reachable, its solution the IK's (orientation
    included); 20 m away: no solution.  The stream's follower continues along
    y = 8 m, each answer the IK afresh at that pose (to 1e-7), until the
    branch is lost."""
    name, rpy = CRANES[4]
    robot = load_robot(share_file("config", name))
    check = check_pose(robot, (3.0, 8.0, 2.0), rpy, ("tension", "ground"))
    (fresh,) = solve_ik(robot, (3.0, 8.0, 2.0), rpy)
    assert check.reachable and check.solution.rpy == pytest.approx(fresh.rpy, abs=1e-12)
    assert check_pose(robot, (30.0, 8.0, 2.0), rpy).condition == "no_solution"
    with pytest.raises(PoseError, match="seed: a seed is not taken for a robot of 4 cables"):
        check_pose(robot, (3.0, 8.0, 2.0), rpy, seed=fresh.unknowns)
    follower = Follower(robot, ("tension", "ground"))
    answers = []
    for x in (3.0, 2.9, 2.5, 1.0, -1.0):
        result, continued = follower.query(np.array([x, 8.0, 2.0]), rpy_to_matrix(rpy))
        answers.append(bool(result.reached[-1]))
        if result.reached[-1]:
            (fresh,) = solve_ik(robot, (x, 8.0, 2.0), rpy)
            np.testing.assert_allclose(result.y[-1], fresh.unknowns, rtol=1e-7)
            np.testing.assert_allclose(result.solution(len(result.positions) - 1).rpy, fresh.rpy, atol=1e-8)
    assert answers == [True, True, True, True, False]


def test_a_crane_atlas_level_covers_the_section_from_its_start():
    """The atlas of the 3-cable crane (its scan: the crane IK at every node):
    one level at z = 2 m, one component (the triangle of the winches), the
    section from (3, 8) to the precision of its slack-cable border."""
    from shapely.geometry import Polygon

    robot, section = _section(3, alpha=0.2)
    result = atlas(robot, AtlasRequest(2.0, 2.0, 1.0, alpha=0.2))
    ((level,),) = result.levels  # one orientation, one altitude
    ours = Polygon(section.polygons.chains[0].vertices)
    # The two grids differ (the level starts from a scan node), and a
    # no_solution border (a cable going slack, its rest length growing to the
    # escape bound) is where Newton stops following along each grid edge: the
    # two agree to 2 % of the area and 2.5 alpha in Hausdorff distance (0.33 m
    # measured, on the A2-A3 side where cable 1 goes slack).
    assert level.sections == 1 and level.polygon.area == pytest.approx(ours.area, rel=0.02)
    assert ours.hausdorff_distance(level.polygon) < 0.5


def test_a_start_solution_is_refused_for_a_crane_with_the_reason():
    robot = load_robot(share_file("config", "marionet_crane_3.yaml"))
    with pytest.raises(SectionError, match="start_solution: a start solution is not taken for a robot of 3 cables"):
        cross_section(robot, SectionRequest(altitude=2.0, alpha=0.1, start=(3.0, 8.0),
                                            start_solution=np.ones((3, 3))))
