"""Distances between sagging cables (model/interference.py) against a dense
search: 10^5 points on each curve (cable.profile, 0.1 to 0.2 mm apart) and
scipy's KD-tree for the nearest pairs.  The closest points are on the closed-form
curves, their tangents are central differences of the curves, and two cables
that share a platform point touch there."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from cdpr_workspace import solve_ik
from cdpr_workspace.kinematics.ik import pose_geometry
from cdpr_workspace.model.config_file import ConfigError
from cdpr_workspace.model.interference import cable_curves, closest_points, sag_bound, worst_pairs
from cdpr_workspace.model.pose import rpy_to_matrix
from cdpr_workspace.model.robot import load_robot, robot_from_dict, share_file
from cdpr_workspace.reach.pose_check import check_pose

from test.support.robots import robot_dict

POSES = [(3.0, 8.0, 2.0), (1.0, 6.0, 4.0), (2.0, 10.0, 2.5)]


def _dense(a, b, bound, k=100_000):
    """(smallest distance, its arc coordinates) over k points per curve, among
    the pairs closer than ``bound`` [m] (inf when none: a KD-tree of points on
    a curve is slow to answer far queries, and only the closest pairs matter)."""
    s, t = np.linspace(0.0, a.rest_length, k), np.linspace(0.0, b.rest_length, k)
    tree = cKDTree(b.points(t))
    d, j = tree.query(a.points(s), distance_upper_bound=bound)
    i = int(np.argmin(d))
    return float(d[i]), s[i], (t[j[i]] if np.isfinite(d[i]) else np.nan)


@pytest.fixture(scope="module")
def curves(robot):
    out = []
    for position in POSES:
        (sol,) = solve_ik(robot, position)
        out.append(cable_curves(robot, position, np.eye(3), sol.unknowns))
    return out


def test_the_curves_end_at_the_winch_and_the_platform_point(robot, curves):
    for position, pose_curves in zip(POSES, curves):
        for i, c in enumerate(pose_curves):
            ends = c.points([0.0, c.rest_length])
            np.testing.assert_allclose(ends[0], robot.winches[i], atol=1e-12)
            np.testing.assert_allclose(ends[1], np.array(position) + robot.attachments[i], atol=1e-8)
            s = np.array([0.3, 0.7]) * c.rest_length
            h = 1e-5 * c.rest_length
            numeric = (c.points(s + h) - c.points(s - h)) / (2 * h)
            np.testing.assert_allclose(c.tangents(s), numeric, rtol=1e-7, atol=1e-9)


def test_the_distance_of_every_pair_equals_a_dense_search(robot, curves):
    """Every pair of cables at two poses: the distance equals the dense
    search's to 1e-6 m (the dense one is an upper bound, a sample spacing of
    at most 0.2 mm off the true closest points), never above it.  The dense
    search looks at every pair closer than the distance found + 1 mm: a pair
    closer than the answer would be found (and fail the test), and an answer
    below the true distance would leave it nothing (inf, and fail too)."""
    checked = 0
    for pose_curves in curves[:2]:
        for i in range(6):
            for j in range(i + 1, 6):
                found = closest_points(pose_curves[i], pose_curves[j])
                dense, s, t = _dense(pose_curves[i], pose_curves[j], found.distance + 1e-3)
                assert found.distance <= dense + 1e-9, (i, j, found, dense)
                assert found.distance == pytest.approx(dense, abs=1e-6), (i, j, found, dense)
                np.testing.assert_allclose(found.point_a, pose_curves[i].points(found.s)[0])
                checked += 1
    assert checked == 30


def test_cables_sharing_a_platform_point_touch_there(robot, curves):
    """MARIONET-CRANE's cables 3 and 4 (and 5 and 6) share an attachment point:
    their distance is 0 at both rest lengths."""
    for a, b in ((2, 3), (4, 5)):
        np.testing.assert_allclose(robot.attachments[a], robot.attachments[b])
        found = closest_points(curves[0][a], curves[0][b])
        assert found.distance < 1e-8
        assert found.s == pytest.approx(curves[0][a].rest_length, rel=1e-6)
        assert found.t == pytest.approx(curves[0][b].rest_length, rel=1e-6)


def test_heavy_sagging_cables_against_a_dense_search():
    """Cables 30 times heavier than MARIONET-CRANE's sag by metres: the
    distance of every checked pair still equals the dense search's to 1e-6 m
    (the descents start from the chords, which such cables leave far behind)."""
    heavy = robot_from_dict(robot_dict(cable={"young_modulus": 1e11, "diameter": 0.004, "linear_density": 2.37,
                                              "max_tension": 1e5}))
    position = (3.0, 8.0, 2.0)
    (sol,) = solve_ik(heavy, position)
    curves = cable_curves(heavy, position, np.eye(3), sol.unknowns)
    sags = [sag_bound(c.as_tuple()) for c in curves]
    assert max(sags) > 1.0  # metres: the case this test is for
    pairs, _ = heavy.interference_pairs
    for i, j in pairs:
        found = closest_points(curves[i], curves[j])
        dense, _, _ = _dense(curves[i], curves[j], found.distance + 1e-3)
        assert found.distance <= dense + 1e-9 and found.distance == pytest.approx(dense, abs=1e-6), (i, j)


def _margin_by_pairs(robot, position, rotation, y):
    """clearance - distance of every checked pair, each by closest_points
    (no pruning), as {pair: value}."""
    curves = cable_curves(robot, position, rotation, y)
    pairs, clearances = robot.interference_pairs
    return {(int(i), int(j)): float(c - closest_points(curves[i], curves[j]).distance)
            for (i, j), c in zip(pairs, clearances)}


@pytest.mark.parametrize("robot_file,box,z", [("marionet_crane.yaml", ((1.5, 6.5), (4.5, 10.5)), 2.0),
                                             ("cogiro_8.yaml", ((2.0, 2.0), (13.0, 9.0)), 2.5)])
def test_the_margin_is_the_largest_over_the_pairs(robot_file, box, z):
    """worst_pairs (one compiled call per pose, the pairs that cannot bind
    skipped by the chords' bound) equals the largest clearance - distance over
    every checked pair measured one by one, and names that pair: the poses of
    40 drawn in a section plane with a solution, every fourth with a turned platform.  On CoGiRo-size-8
    several pairs cross within centimetres of each other, so the skip is put
    to the test."""
    robot = load_robot(share_file("config", robot_file))
    rng = np.random.default_rng(3)
    checked = 0
    for k, (x, y_) in enumerate(rng.uniform(*box, (40, 2))):
        position = np.array([x, y_, z])
        rotation = rpy_to_matrix((0.05, -0.03, 0.1)) if k % 4 == 3 else np.eye(3)
        found = solve_ik(robot, position, rotation)
        if not found or "escaped" in found[0].flags:
            continue
        y = found[0].unknowns
        g = pose_geometry(robot, position[None], rotation)
        worst = worst_pairs(robot, y[None], g.x_b, g.z_b, g.u, g.lever)
        by_pair = _margin_by_pairs(robot, position, rotation, y)
        best = max(by_pair.values())
        assert worst.margin[0] == pytest.approx(best, abs=1e-9)
        assert by_pair[tuple(worst.pair[0])] == pytest.approx(best, abs=1e-9)
        checked += 1
    assert checked >= 12


def test_pairs_and_clearances_of_the_robot_file():
    """Cables sharing a platform point are no pair; each pair needs both radii
    plus the file's clearance (in its length unit); a negative one is refused."""
    robot = robot_from_dict(robot_dict(clearance=0.02))
    pairs, clearances = robot.interference_pairs
    assert (2, 3) not in map(tuple, pairs) and (4, 5) not in map(tuple, pairs) and len(pairs) == 13
    np.testing.assert_allclose(clearances, 0.004 + 0.02)
    with pytest.raises(ConfigError, match="clearance"):
        robot_from_dict(robot_dict(clearance=-1.0))


def _crossed(crossed: bool):
    """MARIONET-CRANE with a clearance of 10 cm (``crossed``: the platform
    points of cables 1 and 2 exchanged: the two cables, from winches on either
    side, then cross just above the platform)."""
    data = robot_dict(clearance=0.1)
    if crossed:
        a = data["attachments"]
        a[0], a[1] = a[1], a[0]
    return robot_from_dict(data)


def test_crossed_cables_are_out_with_the_pair_named():
    """check_pose with interference: the robot as built is reachable at (3, 8,
    2) (cables 1 and 2 are 0.2 m apart at the platform, the nearest pair);
    the crossed one is out there, the pair (1, 2) named with a distance that a
    dense search confirms; without the condition it is reachable."""
    position = (3.0, 8.0, 2.0)
    built = check_pose(_crossed(False), position, None, ["tension", "ground", "interference"])
    assert built.reachable and built.cable_clearance["cables"] == [1, 2]
    assert built.cable_clearance["distance"] == pytest.approx(0.2, abs=1e-6)
    robot = _crossed(True)
    assert check_pose(robot, position, None, ["tension", "ground"]).reachable
    check = check_pose(robot, position, None, ["tension", "ground", "interference"])
    assert not check.reachable and check.violated == ("interference",)
    c = check.cable_clearance
    assert c["cables"] == [1, 2] and c["margin"] < 0 and "cables 1 and 2" in check.message
    assert c["clearance"] == pytest.approx(0.104)
    curves = cable_curves(robot, position, np.eye(3), check.solution.unknowns)
    dense, _, _ = _dense(curves[0], curves[1], c["distance"] + 1e-3)
    assert c["distance"] == pytest.approx(dense, abs=1e-6)
