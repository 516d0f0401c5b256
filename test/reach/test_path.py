"""check_path: the first violation on the cross-section's border, folds instead of
branch jumps, margins that vanish on the border, sub-steps and rotations, bad input."""

import math

import numpy as np
import pytest

from cdpr_workspace.kinematics import ik
from cdpr_workspace.section.border import SectionRequest, cross_section
from cdpr_workspace.model.conditions import Limits
from cdpr_workspace.reach.path import PathError, PathRequest, check_path, check_substeps, read_path_file

Z = 2.0
START = np.array([3.0, 8.0, Z])
CONDITIONS = ("tension", "ground")


def heading(deg):
    return np.array([math.cos(math.radians(deg)), math.sin(math.radians(deg)), 0.0])


def segments(section):
    out = [(p, q, label) for chain in section.polygons.chains for p, q, label in chain.segments()]
    return np.array([p for p, _, _ in out]), np.array([q for _, q, _ in out]), [label for _, _, label in out]


def ray_crossing(border, origin, direction):
    """Nearest crossing of the ray with the polygonal border: (point, label)."""
    p, q, labels = border
    e = q - p
    den = direction[0] * e[:, 1] - direction[1] * e[:, 0]
    w = p - origin
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (w[:, 0] * e[:, 1] - w[:, 1] * e[:, 0]) / den
        u = (w[:, 0] * direction[1] - w[:, 1] * direction[0]) / den
    hit = np.flatnonzero((s > 0) & (u >= 0) & (u <= 1))
    k = hit[np.argmin(s[hit])]
    return origin + s[k] * direction, labels[k]


@pytest.fixture(scope="module")
def limited(robot):
    """Case 3 with a 600 N tension limit: tension and ground edges around the start."""
    return Limits(max_tension=600.0)


@pytest.fixture(scope="module")
def border_3(robot):
    s = cross_section(robot, SectionRequest(altitude=Z, alpha=0.01, start=(3.0, 8.0), conditions=CONDITIONS))
    return segments(s)


@pytest.fixture(scope="module")
def border_limited(robot, limited):
    s = cross_section(robot, SectionRequest(altitude=Z, alpha=0.01, start=(3.0, 8.0), conditions=CONDITIONS,
                                            limits=limited))
    return segments(s)


@pytest.mark.parametrize("deg", [120, 160, 200, 240, 280])
def test_first_violation_lies_on_the_cross_section_border(robot, border_3, deg):
    d = heading(deg)
    result = check_path(robot, PathRequest(np.array([START, START + 30 * d]), conditions=CONDITIONS))
    first = result.first_violation
    point, label = ray_crossing(border_3, START[:2], d[:2])
    assert np.linalg.norm(first.position[:2] - point) < 2e-3
    assert first.condition == label == "ground"
    assert first.arc_length == pytest.approx(np.linalg.norm(first.position - START), abs=1e-12)
    assert not result.ok and result.reachable[0] and not result.reachable[1]


@pytest.mark.parametrize("deg", [0, 60, 140, 320])
def test_tension_crossings_on_the_border(robot, border_limited, limited, deg):
    d = heading(deg)
    result = check_path(robot, PathRequest(np.array([START, START + 30 * d]), conditions=CONDITIONS,
                                           limits=limited))
    point, label = ray_crossing(border_limited, START[:2], d[:2])
    assert np.linalg.norm(result.first_violation.position[:2] - point) < 2e-3
    assert result.first_violation.condition == label == "tension"


def test_a_fold_is_reported_where_fresh_ik_would_jump_to_a_slack_branch(robot):
    """Along +y from the start the branch folds after about 15 cm; beyond it solve_ik
    still finds solutions, on another branch with a cable hundreds of metres long."""
    points = START + np.arange(0.0, 0.5, 0.05)[:, None] * heading(90)
    result = check_path(robot, PathRequest(points))
    assert result.first_violation.condition == "singular"
    assert result.branch_end.condition == "singular"
    assert 0.1 < result.first_violation.arc_length < 0.15
    ended = np.flatnonzero(~result.reached)
    assert ended.size and ended[0] == 3 and not result.reached[3:].any()
    assert set(result.condition[3:]) == {"unreached"}
    # Per-waypoint fresh IK jumps: a solution exists, far from the followed branch.
    fresh = ik.solve_ik(robot, points[3])
    assert fresh and fresh[0].rest_length.max() > 10 * result.y[2, :, 2].max()
    # The condition number grows toward the fold.
    c = result.margins["condition_number"][:3]
    assert c[0] < c[1] < c[2]


def test_margins_vanish_on_border_vertices(robot, limited):
    s = cross_section(robot, SectionRequest(altitude=Z, alpha=0.02, start=(3.0, 8.0), conditions=CONDITIONS,
                                            limits=limited))
    poly = s.polygons
    vertices = np.concatenate([c.vertices for c in poly.chains])
    labels = []
    for chain in poly.chains:
        labels += list(chain.labels) if chain.closed else list(chain.labels) + [chain.labels[-1]]
    checked = {"tension": 0, "ground": 0}
    for xy, y, label, margin in zip(vertices, poly.vertex_solutions, labels, poly.vertex_margin):
        if label not in checked or not np.isfinite(margin) or abs(margin) > 1e-7 or checked[label] >= 5:
            continue
        request = PathRequest(np.array([[*xy, Z]]), conditions=CONDITIONS, limits=limited, start_solution=y)
        m = check_path(robot, request).margins
        if label == "tension":
            # margin_of is the excess as a fraction of the limit; the path's is in newtons.
            assert m["tension"][0] == pytest.approx(-margin * limited.max_tension, abs=1e-6)
            assert abs(m["tension"][0]) < 1e-4
        else:
            assert m["ground_clearance"][0].min() == pytest.approx(-margin, abs=1e-9)
            assert abs(m["ground_clearance"][0].min()) < 1e-6
        checked[label] += 1
    assert checked == {"tension": 5, "ground": 5}


def test_margins_are_physical_and_checked_independently(robot):
    result = check_path(robot, PathRequest(np.array([START, START + [-0.5, 0.0, 0.0]]), conditions=CONDITIONS,
                                           limits=Limits(min_tension=10.0, min_rest_length=5.0,
                                                         max_rest_length=30.0)))
    assert result.ok
    w = robot.cable_weight
    for k in range(2):
        y = result.y[k]
        geometry = ik.pose_geometry(robot, result.positions[k][None])
        r_c, eq = ik.residual(robot, geometry, y[None])
        assert ik.scaled_residual(robot, r_c, eq)[0] < 1e-8  # an IK solution of the 18 equations
        fx, fz, l0 = y[:, 0], y[:, 1], y[:, 2]
        # Dense sampling of each cable's tension profile T(s) = sqrt(fx^2 + (fz + w (s - L0))^2).
        s = np.linspace(0.0, 1.0, 2001)[:, None] * l0
        t = np.hypot(fx, fz + w * (s - l0))
        m = result.margins
        assert m["tension"][k] == pytest.approx(robot.max_tension - t.max(), rel=1e-9)
        assert m["min_tension"][k] == pytest.approx(t.min() - 10.0, abs=1e-3)
        np.testing.assert_allclose(m["rest_length"][k], np.minimum(l0 - 5.0, 30.0 - l0))
        assert m["ground_clearance"][k].shape == (6,)
        assert m["condition_number"][k] > 1
    # The path does not leave the workspace: no distance to the border along it.
    assert np.isnan(result.margins["distance_to_border"]).all()


@pytest.mark.parametrize("border, out_deg, back_deg", [
    ("border_limited", 140, 300),  # tension edges
    ("border_3", 200, 280),  # ground edges, where the cables' lowest points are the platform ends
    ("border_3", 280, 160),
])
def test_distance_to_border_is_the_arc_length_to_the_next_exit(robot, request, border, out_deg, back_deg):
    """Out through the border, back to the start, out again in another direction:
    at each inside waypoint the distance is the arc length along the path to the
    next crossing of the cross-section's polygonal border (independent evidence),
    including after the path came back in; NaN at the waypoints outside.  (The
    branch folds 0.19-0.9 m beyond these crossings: 10 cm out, then back.)"""
    limits = Limits(max_tension=600.0) if border == "border_limited" else Limits()
    edges = request.getfixturevalue(border)
    d, e = heading(out_deg), heading(back_deg)
    r_d = np.linalg.norm(ray_crossing(edges, START[:2], d[:2])[0] - START[:2])
    r_e = np.linalg.norm(ray_crossing(edges, START[:2], e[:2])[0] - START[:2])
    outward = START + np.linspace(0.0, r_d + 0.1, 8)[:, None] * d
    points = np.vstack([outward, outward[-2::-1], START + np.linspace(0.0, r_e + 0.1, 8)[1:, None] * e])
    result = check_path(robot, PathRequest(points, conditions=CONDITIONS, limits=limits))
    assert result.reached.all()
    inside = result.reachable
    assert inside[:7].all() and not inside[7] and inside[14] and not inside[-1]  # out, back in, out again
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))]
    expected = np.where(np.arange(len(points)) < 8, r_d - arc, arc[14] + r_e - arc)
    distance = result.margins["distance_to_border"]
    np.testing.assert_allclose(distance[inside], expected[inside], atol=3e-3)
    assert np.isnan(distance[~inside]).all()
    assert distance[0] == pytest.approx(result.first_violation.arc_length, abs=1e-12)


def test_check_substeps_gives_the_margins_between_the_waypoints(robot):
    """The figure's line: the same check at every sub-step pose, the waypoints
    among them with their margins, the crossing in the same place; thinned to
    at_most poses."""
    rpy = [(0.0, 0.0, 0.0), (0.0, 0.0, 0.04), (0.0, 0.0, 0.04)]
    points = np.array([START, START + 1.0 * heading(200), START + 2.5 * heading(200)])
    request = PathRequest(points, orientations=rpy, conditions=CONDITIONS, step=0.01)
    result = check_path(robot, request)
    dense = check_substeps(robot, request)
    s0, s1 = np.ceil(np.linalg.norm(np.diff(points, axis=0), axis=1) / 0.01).astype(int)  # nominal sub-steps
    assert len(dense.positions) == s0 + s1 + 1
    at = [0, s0, s0 + s1]  # the waypoints' places among the sub-steps
    np.testing.assert_allclose(dense.positions[at], points, atol=1e-12)
    np.testing.assert_allclose(dense.rotations[at], result.rotations, atol=1e-12)
    for name in ("tension", "ground_clearance", "condition_number"):
        np.testing.assert_allclose(dense.margins[name][at], result.margins[name], rtol=1e-7, equal_nan=True)
    assert dense.first_violation.condition == result.first_violation.condition == "ground"
    assert dense.first_violation.arc_length == pytest.approx(result.first_violation.arc_length, abs=2e-3)
    # The reached waypoints' lowest points are the platform ends (1.93 m); the
    # sub-steps show a cable's lowest point leaving its platform end, 1 cm before
    # the violation (there the sag grows by metres per centimetre).
    ground = dense.margins["ground_clearance"].min(axis=1)
    assert result.margins["ground_clearance"][:2].min() > 1.9
    assert 0.0 <= ground[dense.reachable].min() < 1.6
    thin = check_substeps(robot, request, at_most=26)
    assert 20 <= len(thin.positions) <= 26
    assert all(np.abs(thin.positions - p).max(axis=1).min() < 1e-12 for p in points)


def test_substeps_and_rotation(robot):
    """A rotated path: sub-steps by the angle step, the waypoints' solutions are IK
    solutions of the rotated poses."""
    rpy = [(0.0, 0.0, 0.0), (0.0, 0.0, 0.05), (0.02, 0.0, 0.05)]
    points = np.array([START, START + [-0.1, 0, 0], START + [-0.2, 0, 0]])
    result = check_path(robot, PathRequest(points, orientations=rpy, step=0.01, angle_step=0.002))
    assert result.ok and result.reached.all()
    assert result.stats["substeps"] >= 25 + 10  # the angle step rules the first segment (0.05 rad)
    for k, r in enumerate(rpy):
        found = ik.solve_ik(robot, points[k], r, initial_guess=result.y[k])
        np.testing.assert_allclose(found[0].unknowns, result.y[k], rtol=1e-8, atol=1e-8)


def test_the_start_solution_is_followed(robot):
    """A given start solution on another branch is followed from there."""
    fresh = ik.solve_ik(robot, START)[0]
    result = check_path(robot, PathRequest(np.array([START, START + [-0.2, 0, 0]]), start_solution=fresh.unknowns))
    np.testing.assert_allclose(result.y[0], fresh.unknowns, rtol=1e-9)
    with pytest.raises(PathError, match="start_solution"):
        check_path(robot, PathRequest(np.array([START]), start_solution=fresh.unknowns * [1.3, 1.0, 1.0]))


def test_the_start_outside_the_workspace(robot):
    far = np.array([[30.0, 8.0, Z], [31.0, 8.0, Z]])
    result = check_path(robot, PathRequest(far, conditions=CONDITIONS))
    assert not result.ok and result.first_violation.index == -1
    assert not result.reachable.any()


@pytest.mark.parametrize("request_kw, field", [
    ({"positions": np.zeros((0, 3))}, "positions"),
    ({"positions": [[1.0, 2.0]]}, "positions"),
    ({"positions": [[np.nan, 8.0, 2.0]]}, "positions[0]"),
    ({"positions": [START, START], "step": 0.0}, "step"),
    ({"positions": [START, START], "step": math.inf}, "step"),
    ({"positions": [START, START], "angle_step": -1}, "angle_step"),
    ({"positions": [START, START + [1e5, 0, 0]], "step": 1e-4}, "step"),
    ({"positions": [START, START], "orientations": [(0, 0, 0)]}, "orientations"),
    ({"positions": [START, START], "orientations": [(0, 0, 0), (0, 0, 0, 0.0)]}, "orientations[1]"),
    ({"positions": [START], "conditions": ("tensoin",)}, "conditions"),
    ({"positions": [START], "start_solution": np.ones((6, 2))}, "start_solution"),
])
def test_bad_requests_name_the_field(robot, request_kw, field):
    with pytest.raises(PathError) as error:
        check_path(robot, PathRequest(**request_kw))
    assert str(error.value).startswith(field)


@pytest.mark.parametrize("limits, field", [(dict(min_tension=5.0, max_tension=1.0), "min_tension"),
                                           (dict(max_rest_length=-1.0), "max_rest_length"),
                                           (dict(max_tension=math.nan), "max_tension")])
def test_limits_no_pose_can_meet_are_refused_where_they_are_made(limits, field):
    """Limits check themselves once, for every front end: a path request never
    holds limits no pose can meet."""
    from cdpr_workspace.errors import InputError

    with pytest.raises(InputError) as error:
        Limits(**limits)
    assert str(error.value).startswith(field + ":")


def test_path_files(tmp_path):
    csv_file = tmp_path / "p.csv"
    csv_file.write_text("x,y,z,roll,pitch,yaw\n3,8,2,0,0,0\n2.5, 8, 2, 0, 0, 0.1\n")
    positions, rpy = read_path_file(csv_file)
    np.testing.assert_allclose(positions, [[3, 8, 2], [2.5, 8, 2]])
    np.testing.assert_allclose(rpy[1], [0, 0, 0.1])
    yaml_file = tmp_path / "p.yaml"
    yaml_file.write_text("waypoints:\n  - {position: [3, 8, 2]}\n  - {position: [2, 8, 2]}\n")
    positions, rpy = read_path_file(yaml_file)
    assert rpy is None and positions.shape == (2, 3)
    bad = tmp_path / "bad.csv"
    bad.write_text("3,8,2\n3,8\n")
    with pytest.raises(PathError, match="line 2: got 2 columns"):
        read_path_file(bad)
    bad.write_text("3,8,2\n3,eight,2\n")
    with pytest.raises(PathError, match="line 2: expected numbers"):
        read_path_file(bad)
    with pytest.raises(PathError, match="does not exist"):
        read_path_file(tmp_path / "none.csv")


def test_rotation_vectors_between_orientations():
    """The compiled relative rotation vector agrees with scipy's, also near a half turn."""
    from scipy.spatial.transform import Rotation

    from cdpr_workspace.reach.path import _rotvec_between

    rng = np.random.default_rng(5)
    a = Rotation.random(200, random_state=1)
    w = rng.normal(size=(200, 3))
    w *= (rng.uniform(0, math.pi, 200) / np.linalg.norm(w, axis=1))[:, None]
    w[:20] *= 1e-8  # tiny turns
    w[20:40] *= (math.pi - 1e-5) / np.linalg.norm(w[20:40], axis=1)[:, None]  # near a half turn
    b = a * Rotation.from_rotvec(w)
    got = _rotvec_between(a.as_matrix(), b.as_matrix())
    np.testing.assert_allclose(got, w, atol=1e-7)
