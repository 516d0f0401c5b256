"""An obstacle across the case-3 section (MARIONET-CRANE, z = 2 m, tension and
ground): a mast 2.6 m high through the section's middle cuts the workspace
where a cable would pass through it, and the border of the cut lies on the
mast's clearance, each vertex checked by a distance measured on its own
(test.support.solids: a dense search on the closed-form curves, refined by
scipy), not by the kernel that placed it."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from cdpr_workspace.model.interference import cable_curves
from cdpr_workspace.model.robot import robot_from_dict, share_file
from cdpr_workspace.reach.pose_check import check_pose
from cdpr_workspace.section.border import SectionRequest, cross_section

from test.support.figures import polygon_vertices
from test.support.solids import dense_distance

Z = 2.0
ALPHA = 0.05
MAST = {"name": "mast", "cylinder": {"center": [190.0, 800.0], "radius": 25.0, "z": [0.0, 260.0]}}  # cm
CONDITIONS = ("tension", "ground", "interference")


@pytest.fixture(scope="module")
def robots():
    with open(share_file("config", "marionet_crane.yaml")) as f:
        data = yaml.safe_load(f)
    plain = robot_from_dict(dict(data), "marionet_crane.yaml")
    return plain, robot_from_dict(dict(data, obstacles=[MAST]), "marionet_crane_with_mast.yaml")


@pytest.fixture(scope="module")
def sections(robots):
    plain, mast = robots
    request = SectionRequest(altitude=Z, alpha=ALPHA, start=plain.start_xy, conditions=CONDITIONS)
    return cross_section(plain, request), cross_section(mast, request)


def test_the_mast_cuts_the_section(sections):
    """Without the mast no border is interference; with it, a border of
    several metres is, and the area shrinks."""
    plain, mast = sections
    assert "interference" not in plain.polygons.perimeter
    assert mast.polygons.perimeter["interference"] > 3.0
    assert mast.polygons.area < plain.polygons.area - 0.5


def test_the_cut_lies_on_the_mast_clearance(robots, sections):
    """Every vertex on an interference segment is a pose where the cable
    nearest to the mast is at its radius plus the clearance from it: the
    largest clearance - distance over the six cables, each measured on its
    own, is within 1e-6 m of 0 (the polygon tolerance is 1e-3 m)."""
    _, robot = robots
    (mast,) = robot.obstacles
    needed = robot.diameters / 2.0 + robot.clearance
    checked = 0
    for xy, y, label, margin in polygon_vertices(sections[1]):
        if label != "interference" or not np.isfinite(margin):
            continue
        curves = cable_curves(robot, (*xy, Z), np.eye(3), y)
        worst = max(needed[i] - dense_distance(curve, mast, k=20_000) for i, curve in enumerate(curves))
        assert abs(worst) <= 1e-6, (xy, worst)
        checked += 1
    assert checked > 20


def test_out_poses_of_the_cut_are_out_for_check_pose(robots, sections):
    """The border poses labelled interference are out for check_pose too,
    the mast named; the in border poses are in."""
    _, robot = robots
    section = sections[1]
    out = np.flatnonzero(section.condition == "interference")
    inside = np.flatnonzero(section.inside)
    for k in np.r_[out[:: max(1, len(out) // 12)], inside[:: max(1, len(inside) // 12)]]:
        c = check_pose(robot, (section.x[k], section.y[k], Z), None, CONDITIONS)
        assert c.reachable == bool(section.inside[k]), (section.x[k], section.y[k], c.message)
        if not section.inside[k]:
            assert c.condition == "interference" and c.cable_clearance["obstacle"] == "mast"


def test_the_figure_draws_the_mast_and_the_cut(robots, sections, tmp_path):
    """The figure names the mast with its height and the interference border
    (what a user sees in the legend)."""
    from cdpr_workspace.report.plotting import plot_section

    from test.support.figures import legend_texts

    captured = legend_texts(lambda: plot_section(sections[1], robots[1], tmp_path / "mast.png"))
    assert "obstacle mast (z 0 to 2.6 m)" in captured and "border: interference" in captured
    assert not any(t.startswith("obstacle") for t in legend_texts(
        lambda: plot_section(sections[0], robots[0], tmp_path / "plain.png")))
