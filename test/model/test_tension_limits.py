"""Per-cable tension limits (a robot file's ``cables[i].max_tension``): each
cable is held to its own limit everywhere (the tension condition of sections,
check_pose and paths, the flags, the tension distribution of a redundant robot,
the certified margin bounds), against tensions computed here from the
solutions' forces and, for eight weightless cables, a linear program with each
cable's own bounds (scipy's linprog)."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from cdpr_workspace.certify.bounds import margin_bounds
from cdpr_workspace.model.conditions import Limits, limits_vector, margin_of
from cdpr_workspace.model.robot import ConfigError, robot_from_dict, share_file
from cdpr_workspace.reach.path import PathRequest, check_path
from cdpr_workspace.reach.pose_check import check_pose
from cdpr_workspace.section.border import SectionRequest, cross_section

from test.support.robots import robot_dict
from test.support.wrench_lp import far_grid_points, rigid_feasible

Z = 2.0
BLOCK = 13734.0  # N, the test robot's cable block
WEAK = 3  # cable 4 of the test robot


def _largest_tensions(robot, y):
    """(..., n) the largest tension along each cable [N]: at one of its ends,
    sqrt(fx^2 + fz^2) at the platform, sqrt(fx^2 + (fz - w L0)^2) at the winch."""
    fx, fz, l0 = y[..., 0], y[..., 1], y[..., 2]
    return np.maximum(np.hypot(fx, fz), np.hypot(fx, fz - robot.cable_weights * l0))


@pytest.fixture(scope="module")
def uniform():
    return robot_from_dict(robot_dict())


@pytest.fixture(scope="module")
def weak(uniform):
    """The test robot with cable 4 held to half the largest tension it carries
    on the uniform robot's border at Z (well below the block's limit, above its
    tension at the start, (3, 8) m)."""
    section = cross_section(uniform, SectionRequest(altitude=Z, alpha=0.1, start=(3.0, 8.0),
                                                    conditions=("tension",)))
    limit = 0.5 * float(section.max_tension_at_winch[WEAK])
    assert limit < 0.5 * BLOCK
    cables = [{} for _ in range(6)]
    cables[WEAK] = {"max_tension": limit}
    return robot_from_dict(robot_dict(cables=cables))


def test_the_cables_list_gives_each_cable_its_own_tension_limit(weak):
    assert not weak.uniform_cables
    limits = weak.max_tensions
    assert limits[WEAK] < 0.5 * BLOCK and np.all(np.delete(limits, WEAK) == BLOCK)
    # The cables' physics stays the block's.
    assert np.all(weak.cable_weights == robot_from_dict(robot_dict()).cable_weights)
    # A request's max_tension is every cable's limit; without one each cable's own.
    assert np.all(limits_vector(weak, Limits(max_tension=5000.0))[-6:] == 5000.0)
    assert np.all(limits_vector(weak, Limits())[-6:] == limits)


@pytest.mark.parametrize("value,needle", [
    (0.0, "cables[1].max_tension (N): got 0.0, expected a positive number"),
    (5e9, "cables[1].max_tension (N): got 5000000000.0, expected a value between 0.001 and 1e+09"),
    ("strong", "cables[1].max_tension (N): got 'strong'"),
])
def test_a_bad_per_cable_tension_limit_is_refused_naming_the_cable(value, needle):
    cables = [{} for _ in range(6)]
    cables[1] = {"max_tension": value}
    with pytest.raises(ConfigError) as error:
        robot_from_dict(robot_dict(cables=cables))
    assert needle in str(error.value)


def test_a_limit_that_repeats_the_block_is_the_uniform_robot(uniform):
    same = robot_from_dict(robot_dict(cables=[{"max_tension": BLOCK}] + [{}] * 5))
    assert same.uniform_cables
    request = SectionRequest(altitude=Z, alpha=0.1, start=(3.0, 8.0), conditions=("tension",))
    a, b = cross_section(same, request), cross_section(uniform, request)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.solutions, b.solutions)


def test_a_section_holds_each_cable_to_its_own_limit(weak, uniform):
    """At every border pose with its own solution and no solver condition, the
    pose is in exactly when each cable's largest tension (from the solution's
    forces, here) is at most that cable's limit; poses out only because of the
    weak cable exist (every cable below the block's limit), and the section is
    smaller than the uniform robot's."""
    request = SectionRequest(altitude=Z, alpha=0.05, start=(3.0, 8.0), conditions=("tension",))
    section = cross_section(weak, request)
    limits = weak.max_tensions
    decided = section.own_solution & np.isin(section.condition, ("none", "tension"))
    ratio = (_largest_tensions(weak, section.solutions) / limits).max(axis=1)
    clear = decided & (np.abs(ratio - 1.0) > 1e-9)
    assert clear.sum() > 100
    np.testing.assert_array_equal(section.inside[clear], ratio[clear] <= 1.0)
    by_weak = decided & ~section.inside & (_largest_tensions(weak, section.solutions).max(axis=1) < BLOCK)
    assert by_weak.sum() > 20
    assert section.polygons.area < 0.9 * cross_section(uniform, request).polygons.area


def test_border_vertices_of_a_weak_cable_sit_on_its_own_limit(weak):
    """The polygonal border's tension vertices are where the weak cable reaches
    its own limit: a path of one waypoint from the vertex's solution reports a
    tension margin of 0 N (the smallest of limit_i - T_i), and so do the
    solution's own forces, here."""
    section = cross_section(weak, SectionRequest(altitude=Z, alpha=0.05, start=(3.0, 8.0),
                                                 conditions=("tension",)))
    poly = section.polygons
    vertices = np.concatenate([c.vertices for c in poly.chains])
    labels = []
    for chain in poly.chains:
        labels += list(chain.labels) if chain.closed else list(chain.labels) + [chain.labels[-1]]
    checked = 0
    for xy, y, label, margin in zip(vertices, poly.vertex_solutions, labels, poly.vertex_margin):
        if label != "tension" or not np.isfinite(margin) or abs(margin) > 1e-7:
            continue
        own = weak.max_tensions - _largest_tensions(weak, y)
        if np.argmin(own) != WEAK:
            continue
        assert abs(own.min()) < 1e-3  # N
        m = check_path(weak, PathRequest(np.array([[*xy, Z]]), conditions=("tension",), start_solution=y)).margins
        assert m["tension"][0] == pytest.approx(own.min(), abs=1e-6)
        checked += 1
    assert checked >= 5


def test_check_pose_flags_a_cable_above_its_own_limit(weak, uniform):
    """A pose the uniform robot reaches with cable 4 above the weak robot's
    limit for it (every cable below the block's): out by tension on the weak
    robot, with the tension_above_limit flag, and the margin of the tension
    condition is the weak cable's T / limit - 1."""
    position = None
    for x in np.arange(-1.0, 7.0, 0.25):
        for y in np.arange(2.0, 16.0, 0.25):
            check = check_pose(uniform, (x, y, Z), conditions=("tension",))
            if not check.reachable:
                continue
            t = _largest_tensions(uniform, check.solution.unknowns)
            if t[WEAK] > 1.05 * weak.max_tensions[WEAK]:
                position, tensions = (x, y, Z), t
                break
        if position is not None:
            break
    assert position is not None
    check = check_pose(weak, position, conditions=("tension",))
    assert not check.reachable and check.condition == "tension"
    assert "tension_above_limit" in check.solution.flags
    y = check.solution.unknowns
    lowest = np.zeros(6)
    margin = margin_of(1, y, lowest, weak.cable_weights, limits_vector(weak, Limits()))
    expected = (_largest_tensions(weak, y) / weak.max_tensions).max() - 1.0
    assert margin == pytest.approx(expected, rel=1e-12)
    assert tensions[WEAK] / weak.max_tensions[WEAK] - 1.0 == pytest.approx(margin, rel=1e-6)


def test_the_certified_tension_bounds_take_each_cables_limit(weak):
    """margin_bounds of the tension condition over boxes about a solution hold
    the weak robot's margin (each cable over its own limit) at random unknowns
    of the box, and decide its sign where the uniform limit would not."""
    check = check_pose(weak, (3.0, 8.0, Z), conditions=("tension",))
    y0 = check.solution.unknowns
    z_b = Z + weak.attachments[:, 2] - weak.winches[:, 2]
    limits = limits_vector(weak, Limits())
    rng = np.random.default_rng(3)
    narrow = None
    for width in (1e-6, 0.3, 3.0):
        half = width * np.array([1.0, 1.0, 0.01])
        bounds = margin_bounds(weak, 1, limits, (y0 - half, y0 + half), z_b)
        narrow = bounds if narrow is None else narrow
        for _ in range(200):
            y = rng.uniform(y0 - half, y0 + half)
            m = (_largest_tensions(weak, y) / weak.max_tensions).max() - 1.0
            assert bounds[0] <= m <= bounds[1], (width, m, bounds)
    # The narrow box's bounds are the weak robot's margin, not the block's.
    t = _largest_tensions(weak, y0)
    own, block = (t / weak.max_tensions).max() - 1.0, t.max() / BLOCK - 1.0
    assert abs(own - block) > 0.05
    assert narrow[0] <= own <= narrow[1] and narrow[0] > block + 0.05


# Eight weightless cables: the section against the rigid linear program.

T_MIN, T_MAX, T_WEAK = 100.0, 2000.0, 350.0  # N
Z8 = 2.5


def test_the_weightless_8_cable_section_with_a_weak_cable_is_the_linear_programs_workspace():
    """CoGiRo-size-8 with cables 10^4 times lighter, cable 1 held to T_WEAK and
    the others to T_MAX: away from its border (2 alpha), the section agrees with
    the linear program of each cable's own bounds on at least 99.5 % of a 0.25 m
    grid, including at least 20 points the uniform bounds would have let in;
    its in border poses keep every cable within its own limit."""
    data = yaml.safe_load(share_file("config", "cogiro_8.yaml").read_text())
    data["cable"].update(linear_density=0.079e-4, max_tension=T_MAX)
    data["cables"] = [{"max_tension": T_WEAK}] + [{}] * 7
    robot = robot_from_dict(data, source="cogiro_8.yaml")
    section = cross_section(robot, SectionRequest(altitude=Z8, alpha=0.1, start=(7.5, 5.5),
                                                  conditions=("tension", "min_tension"),
                                                  limits=Limits(min_tension=T_MIN)))
    inside = section.inside & section.own_solution
    assert inside.sum() > 50
    assert np.all(_largest_tensions(robot, section.solutions[inside]) <= robot.max_tensions * (1 + 1e-9))
    agree = total = by_weak = 0
    grid = np.arange(0.25, 15.0, 0.25), np.arange(0.25, 11.0, 0.25)
    for x, y, inside in far_grid_points(section, *grid, 2 * section.alpha):
        feasible = rigid_feasible(robot, (x, y, Z8), [(T_MIN, t) for t in robot.max_tensions])
        total += 1
        agree += inside == feasible
        by_weak += not feasible and rigid_feasible(robot, (x, y, Z8), [(T_MIN, T_MAX)] * 8)
    assert total > 500 and by_weak >= 20
    assert agree / total >= 0.995, f"{agree} of {total} grid points agree"
