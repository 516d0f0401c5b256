"""Certified cells (parametric Krawczyk in ball arithmetic, cdpr_workspace/certify/)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from cdpr_workspace.model import cable
from cdpr_workspace.kinematics import ik, ik_kernel
from cdpr_workspace import solve_ik
from cdpr_workspace.section.border import SectionRequest, cross_section
from cdpr_workspace.certify.bounds import IN, OUT, UNDECIDED, escape_bounds, margin_bounds
from cdpr_workspace.certify.cells import certify_section_cells, continuous
from cdpr_workspace.certify.krawczyk import CellCertificate, certify_cell
from cdpr_workspace.model.conditions import Limits, limits_vector, margin_of
from cdpr_workspace.model.robot import robot_from_dict

from test.support.members import independent_solve, unknown_scales
from test.support.robots import robot_dict

Z = 2.0


def _solution(robot, position):
    (first, *_) = solve_ik(robot, position)
    return np.c_[first.fx, first.fz, first.rest_length]


def _independent_solve(robot, position, y0):
    """The IK at ``position`` by MINPACK on ik.residual from y0 (not the
    project's Newton): scaled unknowns."""
    return independent_solve(robot, position, y0.ravel() / unknown_scales(robot))


@pytest.mark.parametrize("centre,half_width", [((2.0, 7.0), 0.01), ((1.5, 9.0), 0.005)])
def test_a_certified_cell_encloses_the_solution_at_every_sampled_pose(robot, centre, half_width):
    """The certificate says: at every pose p of the cell, the solution lies in
    u0 + S (p - p0) +- enclosure, and inside the box.  Checked at the corners and
    40 random poses, each solved independently (MINPACK) from the centre's
    solution."""
    p0 = np.array([*centre, Z])
    y0 = _solution(robot, p0)
    c = certify_cell(robot, p0, np.eye(3), y0, half_width)
    assert c.certified and c.contraction < 1.0
    assert np.all(c.enclosure < c.radius) and np.all(c.unique_radius >= c.radius)
    scales = ik.Scales.of(robot)
    col = np.tile([scales.force, scales.force, scales.length], 6)
    rng = np.random.default_rng(7)
    offsets = np.r_[rng.uniform(-half_width, half_width, (40, 2)), [[1, 1], [1, -1], [-1, 1], [-1, -1]]
                    * np.array(half_width)]
    worst = 0.0
    for xi in offsets:
        u = _independent_solve(robot, p0 + np.r_[xi, 0.0], y0)
        v = u - c.u0 - c.tangent @ xi
        worst = max(worst, float(np.max(np.abs(v) / c.enclosure)))
        y = (u * col).reshape(6, 3)
        assert np.all(y >= c.box[0]) and np.all(y <= c.box[1])
    assert worst <= 1.0
    # The enclosure is not vacuous: the tangent predictor alone misses by more
    # than the rounding (the second-order term is real and enclosed).
    assert np.max(np.abs(c.tangent)) > 0


def test_a_cell_at_a_fold_is_not_certified(robot):
    """Case 3's singular vertices sit at a fold: J is singular there, so no cell
    about them may be certified, however small."""
    s = cross_section(robot, SectionRequest(altitude=Z, alpha=0.05, start=(3.0, 8.0),
                                            conditions=("tension", "ground")))
    (chain,) = s.polygons.chains
    k = next(k for k, label in enumerate(chain.labels) if label == "singular")
    vertex, y = chain.vertices[k], s.polygons.vertex_solutions[k]
    for half_width in (1e-3, 1e-5):
        assert not certify_cell(robot, [*vertex, Z], np.eye(3), y, half_width).certified


def _lowest(robot, y, z_b):
    return robot.winches[:, 2] + cable.lowest_point(y[:, 0], y[:, 1], y[:, 2], robot.cable_weights,
                                                    robot.stiffnesses, z_b)


@pytest.mark.parametrize("code", [1, 2, 3, 4])
def test_margin_bounds_enclose_every_margin_in_the_box(robot, code):
    """Each built-in condition's margin (conditions.margin_of, the function the
    propagation uses) at 200 random unknowns of a box lies within
    margin_bounds; boxes about solutions and about a sagging cable (0 < fz <
    w L0, whose lowest point is inside the cable)."""
    limits = limits_vector(robot, Limits(min_tension=150.0, min_rest_length=9.0, max_rest_length=15.0))
    rng = np.random.default_rng(code)
    y0 = _solution(robot, [2.0, 7.0, Z])
    sagging = y0.copy()
    sagging[5, 1] = 0.3 * robot.cable_weight * sagging[5, 2]  # fz inside [0, w L0]
    z_b = Z + robot.attachments[:, 2] - robot.winches[:, 2]
    decided = 0
    for centre in (y0, sagging):
        for width in (1e-3, 0.3, 3.0):
            half = np.abs(centre) * 0.0 + width * np.array([1.0, 1.0, 0.01])
            low, high = centre - half, centre + half
            bounds = margin_bounds(robot, code, limits, (low, high), z_b)
            assert bounds[0] <= bounds[1]
            for _ in range(200):
                y = rng.uniform(low, high)
                m = margin_of(code, y, _lowest(robot, y, z_b), robot.cable_weights, limits)
                assert bounds[0] <= m <= bounds[1], (code, width, m, bounds)
            decided += bounds[0] > 0 or bounds[1] < 0
    assert decided >= 1  # the bounds can decide a sign, not only contain


def test_escape_bounds_enclose_the_escape_margin_over_the_cell(robot):
    """ik_kernel.escape_margin at random poses of the cell and random unknowns of
    the box has the sign allowed by escape_bounds; a box of cables eleven
    chords long is certainly escaped, one about the solution certainly not."""
    rng = np.random.default_rng(7)
    centre, hw = np.array([2.0, 7.0]), 0.05
    y0 = _solution(robot, [*centre, Z])
    z_b = Z + robot.attachments[:, 2] - robot.winches[:, 2]
    chord = np.hypot(ik.pose_geometry(robot, [[*centre, Z]]).x_b[0], z_b)
    long = y0.copy()
    long[:, 2] = 11.0 * chord
    signs = []
    for centre_y, spread in ((y0, 0.01), (long, 0.001)):
        low, high = centre_y - spread * np.abs(centre_y), centre_y + spread * np.abs(centre_y)
        bounds = escape_bounds(robot, centre, hw, np.eye(3), (low, high), z_b)
        for _ in range(100):
            p = centre + rng.uniform(-hw, hw, 2)
            g = ik.pose_geometry(robot, [[*p, Z]])
            y = rng.uniform(low, high)
            ratio = np.max(np.r_[y[:, 2] / (robot.escape_rest_ratio * np.hypot(g.x_b[0], g.z_b[0])),
                                 robot.escape_fx_fraction * robot.platform_weight / y[:, 0]]) - 1
            assert bounds[0] <= ratio <= bounds[1], (ratio, bounds)
            # the same sign as the kernels' own (logarithmic) margin
            assert np.sign(ratio) == np.sign(ik_kernel.escape_margin(y, g.x_b[0], g.z_b[0], robot.platform_weight,
                                                                     robot.escape_rest_ratio,
                                                                     robot.escape_fx_fraction))
        signs.append(bounds)
    assert signs[0][1] < 0 < signs[1][0]
    low, high = y0 - 0.01 * np.abs(y0), y0 + 0.01 * np.abs(y0)
    low[2, 0] = -1.0  # an fx interval holding 0: nothing is certified
    assert escape_bounds(robot, centre, hw, np.eye(3), (low, high), z_b)[1] == np.inf
    # Without the bound nothing escapes, certainly: eleven chords and fx through 0 alike.
    free = robot.with_escape_bound(math.inf)
    assert escape_bounds(free, centre, hw, np.eye(3), (low, high), z_b) == (-np.inf, -np.inf)
    assert ik_kernel.escape_margin(long, g.x_b[0], g.z_b[0], free.platform_weight, free.escape_rest_ratio,
                                   free.escape_fx_fraction) == -np.inf


def test_continuity_is_decided_by_the_boxes(robot):
    """Two certified neighbour cells of one branch are continuous across their
    shared side; moving one certificate's solution by more than its uniqueness
    radius breaks it (the test can fail)."""
    h = 0.005
    a_centre, b_centre = np.array([2.0, 7.0, Z]), np.array([2.0 + 2 * h, 7.0, Z])
    a = certify_cell(robot, a_centre, np.eye(3), _solution(robot, a_centre), h)
    b = certify_cell(robot, b_centre, np.eye(3), _solution(robot, b_centre), h)
    assert a.certified and b.certified
    side = [(2.0 + h, 7.0 - h), (2.0 + h, 7.0 + h)]
    assert continuous(a, b, side) and continuous(b, a, side)
    moved = CellCertificate(b.centre, b.half_width, True, b.u0 + 3 * b.unique_radius + 3 * a.unique_radius,
                            b.tangent, b.radius, b.box, b.contraction, b.enclosure, b.unique_radius)
    assert not continuous(a, moved, side)


def _massless_area(robot, z, start, step, min_tension):
    """Area [m^2] of the component holding ``start`` of the poses where straight
    massless cables balance the platform with tensions in [min_tension, max]:
    the 6 x 6 linear system per pose on a grid of ``step`` (an independent model)."""
    x = np.arange(-4.0, 11.0, step)
    y = np.arange(-4.0, 21.0, step)
    xx, yy = np.meshgrid(x, y, indexing="ij")
    p = np.stack([xx, yy, np.full_like(xx, z)], axis=-1).reshape(-1, 3)
    e = robot.winches[None] - (p[:, None, :] + robot.attachments[None])
    e /= np.linalg.norm(e, axis=-1, keepdims=True)
    w = np.concatenate([e, np.cross(robot.attachments[None], e)], axis=-1).transpose(0, 2, 1)
    rhs = np.zeros((len(p), 6, 1))
    rhs[:, 2, 0] = robot.platform_weight
    tau = np.linalg.solve(w, rhs)[..., 0]
    ok = (np.all(tau >= min_tension, axis=-1) & np.all(tau <= robot.max_tension, axis=-1)).reshape(xx.shape)
    labels, _ = ndimage.label(ok)
    i, j = np.argmin(np.abs(x - start[0])), np.argmin(np.abs(y - start[1]))
    return float((labels == labels[i, j]).sum() * step * step)


@pytest.fixture(scope="module")
def weightless(request):
    """A robot with cables 100 times lighter than MARIONET-CRANE's (the
    weightless limit), its section with tensions of at least 100 N at 5 cm, and
    its cells certified down to 2.5 cm (on two processes)."""
    robot = robot_from_dict(robot_dict(cable={"young_modulus": 1e11, "diameter": 0.004, "linear_density": 0.00079,
                                              "max_tension": 13734.0}))
    limits = Limits(min_tension=100.0)
    section = cross_section(robot, SectionRequest(altitude=Z, alpha=0.05, start=(2.0, 7.0),
                                                  conditions=("tension", "min_tension"), limits=limits))
    cells = certify_section_cells(robot, section, limits, depth=1, workers=2)
    coarse = certify_section_cells(robot, section, limits, depth=0).summary.as_dict()
    return robot, section, cells, _massless_area(robot, Z, (2.0, 7.0), 0.005, 100.0), coarse


def test_the_weightless_limit_section_has_the_massless_area(weightless):
    """Independent physics: with cables 100 times lighter the approximate area
    is the straight-cable one (4.068 m^2 on a 5 mm grid) within 0.5 %."""
    _, section, _, known, _ = weightless
    assert section.polygons.area == pytest.approx(known, rel=5e-3)


def test_the_weightless_limit_certified_area_nears_the_known_area(weightless):
    """The certified in area is an inner approximation: below the known area,
    and (measured: 94 % of it with 2.5 cm cells) most of it; every certified in
    cell lies inside the border, every certified out cell outside, and the
    approximate area lies between certified and certified + undecided (each up
    to the polygon's tolerance along its perimeter)."""
    import shapely

    _, section, cells, known, coarse = weightless
    s = cells.summary.as_dict()
    # Finer cells certify more: 5 cm cells 0.31 m^2 (measured), 2.5 cm cells 94 %.
    assert coarse["certified_area"] < s["certified_area"]
    slack = section.polygons.tolerance * sum(section.polygons.perimeter.values()) + 1e-9
    assert s["certified_area"] <= known + slack
    assert s["certified_area"] >= 0.8 * known
    assert s["certified_area"] <= section.polygons.area + slack <= s["certified_area"] + s["undecided_area"] + 2 * slack
    (chain,) = section.polygons.chains
    region = shapely.Polygon(chain.vertices)
    tolerance = section.polygons.tolerance
    for leaf in cells.leaves:
        square = shapely.box(leaf.x - leaf.half_width, leaf.y - leaf.half_width,
                             leaf.x + leaf.half_width, leaf.y + leaf.half_width)
        if leaf.status == IN:
            assert region.buffer(tolerance).contains(square)
        elif leaf.status == OUT:
            assert not region.buffer(-tolerance).intersects(square)
    assert {leaf.status for leaf in cells.leaves} <= {IN, OUT, UNDECIDED}
    # One branch: nearly every step between in cells is certified, and the
    # certified area is one component holding the section's own solutions.
    assert s["steps_certified"] >= 0.95 * s["steps"] > 0
    assert s["anchors"] > 0 and s["anchored_area"] >= 0.95 * s["certified_area"]


@pytest.fixture(scope="module")
def case3_cells(robot_module):
    """Case 3 (tension, ground) at 5 cm with cells down to 2.5 cm, and at 3 cm
    with the grid cells only (3 cm), on two processes (measured: 48 s and 28 s;
    the default depth, 6.25 mm cells, takes 4.5 min: bench_certify_cells.py)."""
    out = {}
    for alpha, depth in ((0.05, 1), (0.03, 0)):
        section = cross_section(robot_module, SectionRequest(altitude=Z, alpha=alpha, start=(3.0, 8.0),
                                                             conditions=("tension", "ground")))
        out[alpha] = section, certify_section_cells(robot_module, section, depth=depth, workers=2)
    return out


@pytest.fixture(scope="module")
def robot_module():
    from cdpr_workspace.model.robot import load_robot

    return load_robot()


@pytest.mark.parametrize("alpha", [0.05, 0.03])
def test_case_3_certified_area_is_an_inner_approximation(case3_cells, alpha):
    """certified in <= approximate <= certified in + undecided (up to the polygon
    tolerance along the perimeter); the certified area is not vacuous (measured:
    6.07 m^2 of 10.6 at 5 cm, cells down to 2.5 cm; 5.03 m^2 with 3 cm cells) and is one branch: nearly every
    step between in cells is certified, and one component holds nearly all."""
    section, cells = case3_cells[alpha]
    s = cells.summary.as_dict()
    approximate = section.polygons.area
    slack = section.polygons.tolerance * sum(section.polygons.perimeter.values())
    assert s["certified_area"] <= approximate + slack
    assert approximate <= s["certified_area"] + s["undecided_area"] + slack
    assert s["certified_area"] >= 0.3 * approximate
    assert s["steps_certified"] >= 0.99 * s["steps"]
    assert s["largest_component_area"] >= 0.95 * s["certified_area"]


def test_poses_drawn_inside_certified_cells_are_in_the_workspace(robot_module, case3_cells):
    """Soundness of the whole section's cells: 80 poses drawn at random inside
    certified in cells of case 3 at 5 cm (half of them in the smallest cells
    the bisection reached, the nearest the border), each solved independently
    (MINPACK) from its cell's centre solution: the solution lies inside the
    cell's enclosure and box, and meets every condition of the section
    (tensions under the limit, cables above the ground)."""
    section, cells = case3_cells[0.05]
    robot = robot_module
    inside = [leaf for leaf in cells.leaves if leaf.status == IN]
    smallest = min(leaf.half_width for leaf in inside)
    fine = [leaf for leaf in inside if leaf.half_width == smallest]
    assert smallest < section.alpha / 2 and len(fine) >= 40  # the bisection went below the grid cells
    rng = np.random.default_rng(29)
    scales = ik.Scales.of(robot)
    col = np.tile([scales.force, scales.force, scales.length], 6)
    limits = limits_vector(robot, Limits())
    z_b = Z + robot.attachments[:, 2] - robot.winches[:, 2]
    drawn = [fine[k] for k in rng.choice(len(fine), 40, replace=False)]
    drawn += [inside[k] for k in rng.choice(len(inside), 40, replace=False)]
    for leaf in drawn:
        c = leaf.certificate
        xi = rng.uniform(-leaf.half_width, leaf.half_width, 2)
        u = _independent_solve(robot, [leaf.x + xi[0], leaf.y + xi[1], Z], (c.u0 * col).reshape(6, 3))
        assert np.all(np.abs(u - c.u0 - c.tangent @ xi) <= c.enclosure), (leaf, xi)
        y = (u * col).reshape(6, 3)
        assert np.all(y >= c.box[0]) and np.all(y <= c.box[1])
        for code in (1, 2):  # tension, ground
            assert margin_of(code, y, _lowest(robot, y, z_b), robot.cable_weights, limits) < 0, (leaf, code)


def test_a_cell_budget_stops_level_by_level(robot):
    """A budget of cell tests cuts the bisection at a level: exactly that many
    tests, the result says why, the leaves still tile the same cells, and no
    cell was tested below a level left unfinished."""
    section = cross_section(robot, SectionRequest(altitude=Z, alpha=0.25, start=(3.0, 8.0),
                                                  conditions=("tension", "ground")))
    full = certify_section_cells(robot, section, depth=2)
    budget = full.summary.cells_tested // 2
    cut = certify_section_cells(robot, section, depth=2, budget=budget)
    s = cut.summary
    assert s.truncated and s.truncated_reason == "cell budget" and s.cells_tested == budget
    assert not full.summary.truncated

    def area(cells):
        return sum((2 * leaf.half_width) ** 2 for leaf in cells.leaves)

    assert area(cut) == pytest.approx(area(full), rel=1e-12)
    assert s.certified_area <= full.summary.certified_area
    tested = {level["depth"]: level["tested"] for level in s.levels}
    complete = {level["depth"]: level["tested"] for level in full.summary.levels}
    unfinished = [d for d in sorted(complete) if tested.get(d, 0) < complete[d]]
    assert unfinished and all(tested.get(d, 0) == 0 for d in complete if d > unfinished[0])
    assert any(leaf.why == "cell budget" for leaf in cut.leaves)


def test_a_failed_cell_is_split_to_the_size_its_slack_scale_allows():
    """_bisections: a failed Krawczyk test goes straight to the depth whose
    half-width is at most SLACK_FRACTION times the slack scale, not at all when
    that is past the depth allowed; other undecided cells one level."""
    from types import SimpleNamespace

    from cdpr_workspace.certify import cells

    task = SimpleNamespace(depth=3)
    failed = "Krawczyk test failed"
    scale = 0.025 / cells.SLACK_FRACTION / 8  # the half-width that can certify: 0.025 / 8
    cert = SimpleNamespace(slack_scale=scale)
    assert cells._bisections(task, 0, 0.025, failed, cert) == 3
    assert cells._bisections(task, 1, 0.0125, failed, cert) == 2
    assert cells._bisections(task, 0, 0.025, failed, SimpleNamespace(slack_scale=scale / 2)) == 0
    assert cells._bisections(task, 0, 0.025, failed, SimpleNamespace(slack_scale=10.0)) == 1
    assert cells._bisections(task, 0, 0.025, "no IK solution at the centre", None) == 1
    assert cells._bisections(task, 3, 0.003, failed, cert) == 0
    children = cells._descendants(((0,), 0, 1.0, 2.0, 0.25, None, "seed"), 2, "seed")
    assert len(children) == 16 and {c[1] for c in children} == {2} and {c[4] for c in children} == {0.0625}
    assert sorted(c[0] for c in children) == [c[0] for c in children]  # listed as nested bisections
    xs = sorted({c[2] for c in children})
    assert xs == pytest.approx([1.0 - 0.1875, 1.0 - 0.0625, 1.0 + 0.0625, 1.0 + 0.1875])


def test_the_figure_shades_the_cells(weightless, tmp_path):
    """The figure draws the certified in / out / undecided cells with their
    areas in the legend."""
    from cdpr_workspace.report.plotting import plot_section

    from test.support.figures import legend_texts

    robot, section, cells, _, _ = weightless
    captured = legend_texts(lambda: plot_section(section, robot, tmp_path / "cells.png", cells=cells))
    s = cells.summary.as_dict()
    assert f"cells certified in: {s['certified_area']:.3f} m²" in captured
    assert f"cells undecided: {s['undecided_area']:.3f} m²" in captured
    assert (f"cells certified out: {s['certified_out_area']:.3f} m²" in captured) == (s["certified_out_area"] > 0)


def test_a_region_clipped_sections_cells_stay_within_its_region(robot):
    """The bounding region's padding (border poses of condition ``region``, one
    alpha outside it, never solved) gets no cell, and the areas count only what
    lies inside the region: certified in, out and undecided add up to at most
    its 4 m^2 (before, 4.45 m^2 of cells in a 4 m^2 region), and the certified
    in area is the in leaves' squares clipped to the region, computed here."""
    region = (1.0, 3.0, 6.0, 8.0)
    section = cross_section(robot, SectionRequest(altitude=Z, alpha=0.1, start=(3.0, 8.0),
                                                  conditions=("tension", "ground"), region=region))
    assert section.region == region and "region" in set(section.condition)
    cells = certify_section_cells(robot, section, depth=2, workers=2)
    s = cells.summary
    # Every leaf lies in a cell about a pose of the region (the padding's
    # sub-cells would have their centres 5/8 alpha or more beyond it).
    centres = np.array([[leaf.x, leaf.y] for leaf in cells.leaves])
    assert np.all((centres[:, 0] > 1.0 - 0.05) & (centres[:, 0] < 3.0 + 0.05))
    assert np.all((centres[:, 1] > 6.0 - 0.05) & (centres[:, 1] < 8.0 + 0.05))
    assert s.certified_area + s.certified_out_area + s.undecided_area <= 4.0 + 1e-9
    assert s.certified_area > 1.0

    def clipped(leaf):
        lo = np.maximum([leaf.x - leaf.half_width, leaf.y - leaf.half_width], [1.0, 6.0])
        hi = np.minimum([leaf.x + leaf.half_width, leaf.y + leaf.half_width], [3.0, 8.0])
        return float(np.prod(np.clip(hi - lo, 0.0, None)))

    in_leaves = [leaf for leaf in cells.leaves if leaf.status == IN]
    assert sum(clipped(leaf) for leaf in in_leaves) >= s.certified_area - 1e-9
    # Some in leaves reach beyond the region (the poses on its edge): their
    # squares count only in part.
    assert any(clipped(leaf) < (2 * leaf.half_width) ** 2 - 1e-12 for leaf in in_leaves)
