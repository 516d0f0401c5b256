"""Polygonal border: vertices on their condition's limit, area convergence, an
exact circle, holes, open chains where the border is cut."""

import numpy as np
import pytest

from cdpr_workspace.model import cable
from cdpr_workspace.kinematics import ik
from cdpr_workspace.section.border import SectionRequest, cross_section
from cdpr_workspace.model.conditions import Condition, Limits

Z = 2.0


def section(robot, alpha, conditions=("tension", "ground"), start=(3.0, 8.0), **kw):
    return cross_section(robot, SectionRequest(altitude=Z, alpha=alpha, start=start, conditions=conditions, **kw))


def disc(name, centre, radius, inside_is_out):
    """Synthetic condition with an exact circular boundary and a continuous margin."""
    sign = -1.0 if inside_is_out else 1.0

    def margin(robot, limits, s):
        return sign * (np.hypot(*(s.positions[:, :2] - centre).T) - radius)

    return Condition(name, "synthetic disc (test)", lambda r, l, s: margin(r, l, s) > 0, margin=margin)


def vertices_and_labels(poly):
    vertices, labels = [], []
    for chain in poly.chains:
        vertices.append(chain.vertices)
        labels += list(chain.labels) if chain.closed else list(chain.labels) + [chain.labels[-1]]
    return np.concatenate(vertices), labels


def test_vertices_sit_on_their_limit(robot):
    limit = 600.0  # low enough that the tension limit bounds part of the border
    s = section(robot, 0.05, limits=Limits(max_tension=limit))
    poly = s.polygons
    assert {"tension", "ground"} <= set(poly.perimeter)
    vertices, _ = vertices_and_labels(poly)
    labels = []
    for chain in poly.chains:
        # The label of each vertex is the condition of the crossing it sits on:
        # the label of the segment that starts there.
        labels += list(chain.labels) if chain.closed else list(chain.labels) + [chain.labels[-1]]
    w = robot.cable_weight
    checked = {"tension": 0, "ground": 0}
    for xy, y, label, margin in zip(vertices, poly.vertex_solutions, labels, poly.vertex_margin):
        geometry = ik.pose_geometry(robot, [[*xy, Z]])
        r_c, eq = ik.residual(robot, geometry, y[None])
        assert ik.scaled_residual(robot, r_c, eq)[0] < 1e-8  # an IK solution at the vertex
        fx, fz, l0 = y[:, 0], y[:, 1], y[:, 2]
        tension = np.maximum(cable.tension_at_winch(fx, fz, l0, w), cable.tension_at_platform(fx, fz)).max()
        lowest = (robot.winches[:, 2] + cable.lowest_point(fx, fz, l0, w, robot.stiffness, geometry.z_b[0])).min()
        # The vertex is an in pose...
        assert tension <= limit * (1 + 1e-9) and lowest >= robot.ground_altitude - 1e-9
        # ... on the limit of its condition.
        if label == "tension" and np.isfinite(margin):
            assert tension == pytest.approx(limit, rel=1e-6)
            checked["tension"] += 1
        if label == "ground" and np.isfinite(margin):
            assert lowest == pytest.approx(robot.ground_altitude, abs=1e-3)
            checked["ground"] += 1
    assert checked["tension"] > 10 and checked["ground"] > 10


def test_area_converges_as_alpha_shrinks(robot):
    areas = [section(robot, a).polygons.area for a in (0.1, 0.05, 0.02)]
    assert abs(areas[2] - areas[1]) <= abs(areas[1] - areas[0]) + 1e-9
    assert abs(areas[2] - areas[1]) / areas[2] < 1e-3
    assert 10.0 < areas[2] < 11.2  # the case-3 quadrilateral


def test_circle_area_within_0_1_percent(robot):
    centre, radius = np.array([2.0, 7.5]), 0.5
    s = section(robot, 0.02, conditions=(disc("outside_disc", centre, radius, inside_is_out=False),),
                start=tuple(centre))
    poly = s.polygons
    assert len(poly.chains) == 1 and poly.chains[0].closed
    assert set(poly.perimeter) == {"outside_disc"}
    assert poly.area == pytest.approx(np.pi * radius**2, rel=1e-3)
    distance = np.hypot(*(poly.chains[0].vertices - centre).T)
    np.testing.assert_allclose(distance, radius, atol=1e-6)
    assert poly.perimeter["outside_disc"] == pytest.approx(2 * np.pi * radius, rel=2e-3)


def test_hole_is_subtracted_and_runs_clockwise(robot):
    centre, radius = np.array([2.0, 8.0]), 0.3
    hole = disc("hole", centre, radius, inside_is_out=True)
    plain = section(robot, 0.02, conditions=("ground",)).polygons
    holed = section(robot, 0.02, conditions=("ground", hole)).polygons
    ring = [c for c in holed.chains if set(c.labels) == {"hole"}]
    assert len(ring) == 1 and ring[0].closed and ring[0].signed_area < 0
    outer = max(holed.chains, key=lambda c: c.signed_area)
    assert outer.signed_area > 0
    assert plain.area - holed.area == pytest.approx(np.pi * radius**2, rel=2e-3)


def test_region_cut_closes_along_region_segments(robot):
    box = (2.0, 3.3, 6.5, 9.0)
    poly = section(robot, 0.05, region=box).polygons
    cut = [p for p in poly.polylines if p.condition == "region"]
    assert cut
    for line in cut:  # along the box, within a grid step
        v = line.vertices
        near = np.minimum.reduce([abs(v[:, 0] - box[0]), abs(v[:, 0] - box[1]),
                                  abs(v[:, 1] - box[2]), abs(v[:, 1] - box[3])])
        assert near.max() <= 0.05 + 1e-9
    assert 0 < poly.area < (box[1] - box[0]) * (box[3] - box[2])


def test_budget_cut_gives_open_chains(robot):
    s = section(robot, 0.02, max_poses=1500)
    assert s.truncated
    poly = s.polygons
    assert poly.as_dict()["open_chains"] >= 1 and not any(c.closed for c in poly.chains)
    assert poly.area == 0.0  # no closed chain, no area claimed


def test_polylines_per_condition_join_up(robot):
    poly = section(robot, 0.05).polygons
    (chain,) = poly.chains
    total = sum(np.linalg.norm(np.diff(p.vertices, axis=0), axis=1).sum() for p in poly.polylines)
    assert total == pytest.approx(sum(poly.perimeter.values()), rel=1e-12)
    for line in poly.polylines:
        assert line.condition in poly.perimeter and len(line.vertices) >= 2


def test_no_polygons_when_not_asked(robot):
    s = section(robot, 0.1, polygon_tolerance=None)
    assert s.polygons is None and "polygons" not in s.to_dict()


def test_the_polygon_phase_counts_against_the_budgets(robot):
    """The pose budget covers the vertices' trial poses too, and seconds the whole request."""
    s = section(robot, 0.02, max_poses=8000)  # the propagation needs 6711, the vertices ~6000 more
    assert s.truncated and "while locating the polygon vertices" in s.stats["truncated_reason"]
    assert s.stats["poses_solved"] == s.stats["propagation_poses_solved"] + s.stats["polygon_poses_solved"] <= 8000
    assert s.stats["seconds"] >= s.stats["propagation_seconds"] + s.stats["polygon_seconds"] * 0.99


def test_chains_are_returned_whole_with_their_runs(robot):
    s = section(robot, 0.05)
    data = s.polygons.as_dict()
    chains = data["chains"]
    assert len(chains) == len(s.polygons.chains) and all(c["closed"] for c in chains)  # case 3: closed borders
    total_runs = 0
    for chain, whole in zip(chains, s.polygons.chains):
        n = len(chain["segment_conditions"])
        assert n == (len(chain["vertices"]) if chain["closed"] else len(chain["vertices"]) - 1)
        np.testing.assert_array_equal(chain["vertices"], whole.vertices)
        runs = chain["runs"]
        assert sum(r["segments"] for r in runs) == n
        for r in runs:  # every segment of a run has its condition
            assert all(chain["segment_conditions"][(r["start"] + q) % n] == r["condition"]
                       for q in range(r["segments"]))
        if len(runs) > 1:  # maximal: consecutive runs differ, also across the seam
            conditions = [r["condition"] for r in runs]
            assert all(a != b for a, b in zip(conditions, conditions[1:] + conditions[:1]))
        total_runs += len(runs)
    assert total_runs == len(data["polygons"])  # the per-condition view is derived from the chains


def test_case_3_border_is_a_few_long_runs_at_every_alpha(robot):
    """The labels come from the first event along each edge (docs/method.md,
    section 6): case 3's border is one closed chain of a few runs whatever alpha,
    where the propagation's statuses gave 80, 183 and 307 runs at 5, 2 and 1 cm."""
    for alpha in (0.05, 0.02, 0.01):
        poly = section(robot, alpha).polygons
        assert len(poly.chains) == 1 and poly.chains[0].closed
        runs = poly.chains[0].runs()
        assert len(runs) <= 3, (alpha, runs)
        segments = {}
        for run in runs:
            segments[run["condition"]] = segments.get(run["condition"], 0) + run["segments"]
        # The slack cable meets the ground before the branch folds: ground almost
        # everywhere, the fold where the ground edges meet.
        assert segments["ground"] >= 0.95 * len(poly.chains[0].labels), (alpha, segments)


def test_labels_do_not_depend_on_the_polygon_tolerance(robot):
    coarse = section(robot, 0.02, polygon_tolerance=1e-3).polygons.chains[0]
    fine = section(robot, 0.02, polygon_tolerance=1e-6).polygons.chains[0]
    assert len(coarse.labels) == len(fine.labels)
    same = sum(a == b for a, b in zip(coarse.labels, fine.labels))
    assert same >= len(coarse.labels) - 2  # at most the corner's segment or two


def _smallest_singular_value(robot, xy, y):
    """Of the 18x18 IK Jacobian by central differences of ik.residual (not the
    kernels' reduced Jacobian), rows and columns scaled to unit size."""
    scales = ik.Scales.of(robot)
    geometry = ik.pose_geometry(robot, [[*xy, Z]])

    def f(v):
        r_c, eq = ik.residual(robot, geometry, v.reshape(1, 6, 3))
        return np.r_[r_c.ravel() / scales.length, eq[0, :3] / scales.force, eq[0, 3:] / scales.moment]

    column = np.tile([scales.force, scales.force, scales.length], 6)
    x = y.ravel()
    jac = np.empty((18, 18))
    for j in range(18):
        h = 1e-6 * max(abs(x[j]), column[j])
        e = np.zeros(18)
        e[j] = h
        jac[:, j] = (f(x + e) - f(x - e)) / (2 * h) * column[j]
    return np.linalg.svd(jac, compute_uv=False)[-1]


def test_singular_vertices_sit_at_a_fold(robot):
    """The vertices of case 3's singular run: the Jacobian's smallest singular
    value, computed directly, falls toward them from 1 cm inside (a fold)."""
    from cdpr_workspace.reach.path import PathRequest, check_path

    poly = section(robot, 0.02).polygons
    (chain,) = poly.chains
    assert len(poly.chains[0].runs()) == len(section(robot, 0.01).polygons.chains[0].runs())

    def sigma_inward(k):
        """At the vertex and 1 cm back along its grid edge toward the in end."""
        v = chain.vertices[k]
        # The vertex lies on a grid edge: one coordinate on the lattice through the start.
        on_lattice = np.abs((v - (3.0, 8.0)) / 0.02 - np.round((v - (3.0, 8.0)) / 0.02)) < 1e-6
        axis = np.eye(2)[int(on_lattice[0])]
        # Away from a fold the solution moves like the square root of the
        # distance: geometric waypoints from the vertex.
        distances = [0.0, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2]
        for direction in (axis, -axis):
            positions = np.array([[*(v + s * direction), Z] for s in distances])
            r = check_path(robot, PathRequest(positions=positions, step=0.001,
                                              start_solution=poly.vertex_solutions[k]))
            if r.reached.all():
                return [_smallest_singular_value(robot, positions[m, :2], r.y[m]) for m in (0, -1)]
        raise AssertionError(f"vertex {k}: its branch reaches neither end of its edge")

    singular = [k for k, label in enumerate(chain.labels) if label == "singular"]
    assert singular
    for k in singular:
        at_vertex, inside = sigma_inward(k)
        assert at_vertex < inside / 30, (k, at_vertex, inside)  # measured: 300-1500 times smaller
