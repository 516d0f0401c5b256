"""The ground margins of a redundant robot's tension distribution (docs/method.md,
section 11): with the ground condition, a pose is in when some solution of the
family keeps every tension within its limits *and* every cable above the
ground, not only when the tension optimum does.  Evidence: central differences
of cable.lowest_point for the margin's gradient, the 2n + 6 equations' residuals
and the lowest points computed in numpy for the witnesses, and an independent
local search (scipy's SLSQP over the 3n unknowns) for the poses called out."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cdpr_workspace.kinematics import ik
from cdpr_workspace.kinematics.ik_kernel import GROUND_WINDOW, ground_margin
from cdpr_workspace.kinematics.seeds import compiled_newton
from cdpr_workspace.model import conditions as cond
from cdpr_workspace.model.cable import closure, lowest_point
from cdpr_workspace.model.robot import load_robot, share_file
from cdpr_workspace.reach.pose_check import check_pose
from cdpr_workspace.section.border import SectionRequest, cross_section

from scripts.ground_vs_search import best_member

Z = 2.5


@pytest.fixture(scope="module")
def cogiro():
    return load_robot(share_file("config", "cogiro_8.yaml"))


def _margin(fx, fz, l0, w, ea, z_b, height):
    g = np.zeros((1, 3))
    return ground_margin(fx, fz, l0, w, ea, z_b, height, g, 0), g[0].copy()


@pytest.mark.parametrize("fz_fraction", [0.05, 0.5, 0.95])
def test_the_ground_margins_gradient_is_the_central_difference_of_the_lowest_point(cogiro, fz_fraction):
    """A sagging cable (0 < fz < w L0): the margin 1 - sag / e and its gradient
    in (fx, fz, L0) against central differences of cable.lowest_point (numpy),
    whose closure (z_b) moves with the unknowns: the margin is the lowest
    point's altitude above the ground over the lower end's."""
    w, ea = float(cogiro.cable_weights[0]), float(cogiro.stiffnesses[0])
    height = 6.0  # m, the winch above the ground
    l0 = 12.0
    y = np.array([40.0, fz_fraction * w * l0, l0])

    def exact(v):
        fx, fz, rest = v
        z_b = float(closure(fx, fz, rest, w, ea).z)
        low = float(lowest_point(fx, fz, rest, w, ea))
        return (height + low) / (height + min(0.0, z_b))

    z_b = float(closure(*y, w, ea).z)
    value, gradient = _margin(*y, w, ea, z_b, height)
    assert value == pytest.approx(exact(y), abs=1e-12)
    assert 0.0 < value < 1.0
    steps = np.array([1e-4 * y[0], 1e-4 * y[0], 1e-5 * l0])
    for k in range(3):
        d = np.zeros(3)
        d[k] = steps[k]
        # Only the lowest point moves with the unknowns in the margin's gradient: the lower
        # end's altitude is the pose's, fixed along the family.
        def low(v):
            return (height + float(lowest_point(*v, w, ea))) / (height + min(0.0, z_b))
        central = (low(y + d) - low(y - d)) / (2 * steps[k])
        assert gradient[k] == pytest.approx(central, rel=1e-6, abs=1e-12)


def test_a_taut_cable_has_margin_one_and_no_ground_condition_no_margin(cogiro):
    """Where the lowest point is an end (fz > w L0: the platform end is lowest
    for a cable rising to its winch) the margin is 1 with a zero gradient;
    with no ground condition (nan height) or an end on the ground there is no
    margin (inf)."""
    w, ea = float(cogiro.cable_weights[0]), float(cogiro.stiffnesses[0])
    fx, fz, l0 = 40.0, 2.0 * w * 12.0, 12.0
    z_b = float(closure(fx, fz, l0, w, ea).z)
    assert _margin(fx, fz, l0, w, ea, z_b, 6.0) == (1.0, pytest.approx(np.zeros(3)))
    assert math.isinf(_margin(fx, fz, l0, w, ea, z_b, math.nan)[0])
    assert math.isinf(_margin(fx, fz, l0, w, ea, z_b, -z_b)[0])


def _verified(robot, position, y) -> bool:
    """``y`` solves the 2n + 6 equations at ``position`` (ik.residual, numpy),
    keeps every tension within the distribution's limits and every cable's
    lowest point (cable.lowest_point) above the ground."""
    geometry = ik.pose_geometry(robot, np.asarray(position, dtype=float)[None])
    closure_residual, equilibrium = ik.residual(robot, geometry, y[None])
    t_max, floor = ik.distribution_limits(robot)
    fx, fz, l0 = y[:, 0], y[:, 1], y[:, 2]
    w, ea = robot.cable_weights, robot.stiffnesses
    ends = np.r_[np.hypot(fx, fz), np.hypot(fx, fz - w * l0)]
    low = lowest_point(fx, fz, l0, w, ea) + robot.winches[:, 2]
    return bool(np.abs(closure_residual).max() < 1e-8 and np.abs(equilibrium).max() < 1e-6 * robot.platform_weight
                and np.all(ends <= np.r_[t_max, t_max]) and fx.min() >= floor and low.min() >= robot.ground_altitude)


@pytest.mark.parametrize("x, y, cable", [(14.8, 0.3, 7), (14.8, 10.55, 1)])
def test_a_cable_the_tension_optimum_leaves_on_the_ground_is_lifted(cogiro, x, y, cable):
    """CoGiRo-size-8 near its frame's side: the tension optimum (check_pose
    with the tension condition alone) meets every tension limit but leaves one
    cable's lowest point below the ground; with the ground condition the pose
    is in, and its solution, verified in numpy, keeps every cable above the
    ground.  The tree before called these poses out (ground): only the tension
    margins entered the distribution."""
    position = (x, y, Z)
    optimum = check_pose(cogiro, position, conditions=("tension",))
    assert optimum.reachable
    u = optimum.solution.unknowns
    low = lowest_point(u[:, 0], u[:, 1], u[:, 2], cogiro.cable_weights, cogiro.stiffnesses) + cogiro.winches[:, 2]
    assert low.min() < cogiro.ground_altitude - 0.01 and int(np.argmin(low)) + 1 == cable
    lifted = check_pose(cogiro, position, conditions=("tension", "ground"))
    assert lifted.reachable, lifted.condition
    assert _verified(cogiro, position, lifted.solution.unknowns)


@pytest.mark.parametrize("x, y", [(7.5, 10.85), (7.5, 0.15)])
def test_the_ground_pass_gives_up_early_where_no_member_lifts_the_cable(cogiro, x, y):
    """CoGiRo-size-8 at the middle of its long sides, mirror images of each
    other: the tension optimum has a cable metres below the ground, and SLSQP
    from it (scripts/ground_vs_search.py) ends below the ground too.  The
    ground's pass, whose smallest margin creeps up there, gives up within two
    of its windows (ik_kernel.GROUND_WINDOW: 16 iterations; 33 before the rule)
    and calls the pose out by the ground, at both poses alike."""
    position = (x, y, Z)
    optimum = check_pose(cogiro, position, conditions=("tension",))
    assert optimum.reachable
    assert best_member(cogiro, position, optimum.solution.unknowns)[0] < -1.0  # (metres below the ground)
    codes = np.array([cond.MARGIN_CODES[n] for n in ("tension", "ground")], dtype=np.int64)
    reached, _, bits, _, iterations = compiled_newton(cogiro, position, np.eye(3), optimum.solution.unknowns.copy(),
                                                      codes, cond.limits_vector(cogiro, cond.Limits()))
    assert reached and bits == 2  # (the second code, ground, alone violated)
    assert iterations <= 2 * GROUND_WINDOW
    assert check_pose(cogiro, position, conditions=("tension", "ground")).condition == "ground"


@pytest.fixture(scope="module")
def sections():
    """The 10 cm sections (tension + ground) of both 8-cable robots, by file name."""
    out = {}
    for name in ("cogiro_8", "frame_8_fully_constrained"):
        robot = load_robot(share_file("config", f"{name}.yaml"))
        out[name] = robot, cross_section(robot, SectionRequest(altitude=robot.section_altitude, alpha=0.1,
                                                               start=robot.start_xy, conditions=("tension", "ground")))
    return out


@pytest.mark.parametrize("name, least, most", [("cogiro_8", 100, 0.02), ("frame_8_fully_constrained", 4, 0.25)])
def test_few_ground_border_poses_have_a_member_an_independent_search_finds(sections, name, least, most):
    """At each border pose of the 10 cm section called out for the ground,
    SLSQP over the 3n unknowns (scripts/ground_vs_search.py, no code shared
    with the distribution) climbs from the reported member towards the largest
    smallest margin.  It finds a member that meets every margin at none of
    CoGiRo-size-8's 136 such poses and none of frame-8's 4; the tree before,
    whose distribution had only the tension margins, at 60 of 196 and 12 of 16."""
    robot, section = sections[name]
    z = robot.section_altitude
    ground = [k for k in range(section.x.size) if not section.inside[k] and section.condition[k] == "ground"]
    assert len(ground) >= least
    found = [best_member(robot, (section.x[k], section.y[k], z), section.solutions[k])[0] > 0 for k in ground]
    assert sum(found) <= most * len(ground), f"{sum(found)} of {len(ground)}"


@pytest.mark.parametrize("name", ["cogiro_8", "frame_8_fully_constrained"])
def test_every_in_border_pose_of_a_section_has_a_verified_witness(sections, name):
    """The in border poses of the 10 cm sections, those the ground's pass
    lifted among them (section.stats["poses_lifted_in"]): each reported
    solution solves the 2n + 6 equations and keeps every tension within its
    limits and every cable above the ground, all computed in numpy."""
    robot, section = sections[name]
    z = robot.section_altitude
    inside = np.flatnonzero(section.inside)
    assert inside.size > 100
    if name == "cogiro_8":
        assert section.stats["poses_lifted_in"] >= 40
    bad = [(section.x[k], section.y[k]) for k in inside
           if not _verified(robot, (section.x[k], section.y[k], z), section.solutions[k])]
    assert bad == []


@pytest.mark.parametrize("name", ["cogiro_8", "frame_8_fully_constrained"])
def test_every_ground_vertex_of_a_sections_polygons_has_a_verified_witness(sections, name):
    """The polygon vertices of the 10 cm sections labelled `ground`: those of
    lifted in ends are bisected with the ground's pass alone from the in end's
    member (polygons.locate); each vertex's solution solves the 2n + 6
    equations there and keeps every tension within its limits and every cable
    above the ground (numpy).  CoGiRo-size-8's border is all `ground`."""
    robot, section = sections[name]
    z = robot.section_altitude
    polygons = section.polygons
    vertices = np.concatenate([c.vertices for c in polygons.chains])
    labels = np.concatenate([c.labels for c in polygons.chains])
    ground = np.flatnonzero(labels == "ground")
    assert ground.size >= (400 if name == "cogiro_8" else 20)
    bad = [tuple(vertices[k]) for k in ground
           if not _verified(robot, (vertices[k, 0], vertices[k, 1], z), polygons.vertex_solutions[k])]
    assert bad == []
