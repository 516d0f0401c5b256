"""The interference condition in a cross-section (docs/method.md, section 12):
CoGiRo-size-8 near its posts, where two cables of one side cross and touch on
a thin line of poses.  Checked against each pair's distance measured on its
own (interference.closest_points, no pair skipped) and against check_pose."""

from __future__ import annotations

import numpy as np
import pytest

from cdpr_workspace.model.interference import cable_curves, closest_points
from cdpr_workspace.model.robot import load_robot, share_file
from cdpr_workspace.reach.pose_check import check_pose
from cdpr_workspace.section.border import SectionRequest, cross_section

from test.support.figures import polygon_vertices

Z = 2.5
#: Along the frame's side x = 0, where cables 2 and 8 cross (from x = 0.35 m:
#: nearer the posts the no_solution border meets the line, and 16 of the 218
#: vertices there are not on the clearance; the polygons' junctions of three
#: conditions are not this test's subject).
REQUEST = SectionRequest(altitude=Z, alpha=0.05, start=(1.5, 4.5), conditions=("tension", "interference"),
                         region=(0.35, 2.5, 2.0, 7.0))


@pytest.fixture(scope="module")
def cogiro():
    return load_robot(share_file("config", "cogiro_8.yaml"))


@pytest.fixture(scope="module")
def section(cogiro):
    return cross_section(cogiro, REQUEST)


def _margin(robot, xy, y):
    """max over the checked pairs of clearance - distance, each pair measured
    on its own [m]."""
    curves = cable_curves(robot, (*xy, Z), np.eye(3), y)
    pairs, clearances = robot.interference_pairs
    return max(c - closest_points(curves[i], curves[j]).distance for (i, j), c in zip(pairs, clearances))


def test_the_interference_border_is_a_line_through_the_workspace(section):
    """Interference bounds the section along a line about 5 m long where
    cables 2 and 8 touch (5.0 m of perimeter measured; beyond it, nearer the
    posts, cables also cross the platform's body, test_body.py)."""
    assert "interference" in section.polygons.perimeter
    assert section.polygons.perimeter["interference"] > 4.5
    assert int(np.sum(section.condition == "interference")) > 50


def test_interference_vertices_sit_on_the_clearance(cogiro, section):
    """Every polygon vertex on an interference segment is an in pose whose
    nearest pair is at its clearance: the largest clearance - distance over
    the pairs, each measured on its own, is within 1e-6 m below 0."""
    checked = 0
    for xy, y, label, margin in polygon_vertices(section):
        if label != "interference" or not np.isfinite(margin):
            continue
        assert -1e-6 <= _margin(cogiro, xy, y) <= 1e-9
        checked += 1
    assert checked > 20


def test_interference_poses_are_out_for_check_pose_too(cogiro, section):
    """The border poses labelled interference are out by interference for
    check_pose as well (its own IK solution, the family's reported one), and
    the in border poses are not."""
    out = np.flatnonzero(section.condition == "interference")
    inside = np.flatnonzero(section.inside)
    for k in np.r_[out[:: max(1, len(out) // 15)], inside[:: max(1, len(inside) // 15)]]:
        c = check_pose(cogiro, (section.x[k], section.y[k], Z), None, ["tension", "interference"])
        assert c.reachable == bool(section.inside[k]), (section.x[k], section.y[k], c.message)
        if not section.inside[k]:
            assert c.condition == "interference" and c.cable_clearance["cables"] == [2, 8]


def test_a_path_stops_at_the_interference_line(cogiro):
    """check_path towards the posts: its first violation is interference,
    located to 1 mm (check_pose: the located pose is in, 2 mm further along
    the path is out by interference), and the waypoints' cable_clearance is
    the distance - clearance of check_pose's nearest pair."""
    from cdpr_workspace.reach.path import PathRequest, check_path

    positions = np.array([[1.5, 4.5, Z], [1.0, 4.5, Z], [0.4, 4.5, Z]])
    result = check_path(cogiro, PathRequest(positions=positions, conditions=("tension", "interference")))
    first = result.first_violation
    assert first is not None and first.condition == "interference"
    ahead = first.position + np.array([-0.002, 0.0, 0.0])
    assert check_pose(cogiro, first.position, None, ["tension", "interference"]).reachable
    assert check_pose(cogiro, ahead, None, ["tension", "interference"]).condition == "interference"
    for k in (0, 1):
        c = check_pose(cogiro, positions[k], None, ["tension", "interference"]).cable_clearance
        assert result.margins["cable_clearance"][k] == pytest.approx(c["margin"], abs=1e-9)
