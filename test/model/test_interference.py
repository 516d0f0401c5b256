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
from cdpr_workspace.model.interference import cable_curves, closest_points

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
