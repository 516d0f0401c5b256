"""Obstacles of the robot file (boxes and vertical cylinders, the interference
condition, docs/method.md section 12): the loader's rules, and each cable's
signed distance to an obstacle against a dense search of 10^5 points on the
closed-form curve (cable.profile through CableCurve.points), refined by
scipy's bounded Brent around the best of them, each point's
distance to the solid written here on its own (numpy, not the kernel's
formula): the nearest point of a box by clamping, of a cylinder by its
radial and vertical parts."""

from __future__ import annotations

import numpy as np
import pytest

from cdpr_workspace import solve_ik
from cdpr_workspace.model.config_file import ConfigError
from cdpr_workspace.model.interference import (BOX, CYLINDER, cable_curves, obstacle_distance, obstacle_lower,
                                               worst_pairs)
from cdpr_workspace.kinematics.ik import pose_geometry
from cdpr_workspace.model.pose import rpy_to_matrix
from cdpr_workspace.model.robot import robot_from_dict
from cdpr_workspace.reach.pose_check import check_pose

from test.support.robots import robot_dict
from test.support.solids import dense_distance, solid_distance

#: A mast through the section's altitude and a beam just above it, both
#: across MARIONET-CRANE's z = 2 m section (metres).
MAST = {"name": "mast", "cylinder": {"center": [1.9, 8.0], "radius": 0.25, "z": [0.0, 2.6]}}
BEAM = {"name": "beam", "box": {"min": [1.8, 7.0, 2.3], "max": [2.0, 9.0, 2.5]}}
POSES = [((3.0, 8.0, 2.0), (0.0, 0.0, 0.0)), ((1.9, 7.5, 2.0), (0.0, 0.0, 0.0)),
         ((2.2, 8.4, 2.2), (0.1, -0.05, 0.3)), ((3.4, 7.3, 2.0), (0.0, 0.0, 0.0))]


@pytest.fixture(scope="module")
def robot():
    return robot_from_dict(robot_dict(obstacles=[MAST, BEAM], clearance=0.01))


def _cases(robot):
    for position, rpy in POSES:
        rotation = rpy_to_matrix(rpy)
        solution = solve_ik(robot, position, rotation)[0]
        yield position, rotation, solution, cable_curves(robot, position, rotation, solution.unknowns)


def test_the_obstacles_of_the_file_in_si_units():
    """Lengths in the file's unit; a cylinder's six numbers end with 0."""
    data = robot_dict(length_unit="cm", obstacles=[{"name": "m", "cylinder": {"center": [190, 800], "radius": 25,
                                                                             "z": [0, 260]}}])
    for key in ("winches", "attachments"):
        data[key] = [[100 * v for v in p] for p in data[key]]
    data["cable"] = dict(data["cable"], diameter=0.4)
    data["cross_section"] = {"altitude": 200, "start": [300, 800]}
    robot = robot_from_dict(data)
    (mast,) = robot.obstacles
    assert (mast.name, mast.shape) == ("m", "cylinder")
    np.testing.assert_allclose(mast.numbers, (1.9, 8.0, 0.25, 0.0, 2.6, 0.0))
    rows = robot.obstacle_rows
    assert rows.shape == (6, 9)
    np.testing.assert_array_equal(rows[:, 0], np.arange(6))
    np.testing.assert_allclose(rows[:, 8], 0.002)  # a 4 mm cable's radius, no clearance


@pytest.mark.parametrize("obstacles, message", [
    ({"name": "m"}, "obstacles: got .*expected a list"),
    ([{"box": {"min": [0, 0, 0], "max": [1, 1, 1]}}], r"obstacles\[0\].name: got None, expected a non-empty"),
    ([MAST, dict(BEAM, name="mast")], r"obstacles\[1\].name: got 'mast', expected a name no other"),
    ([{"name": "x"}], r"obstacles\[0\]: .*expected exactly one shape"),
    ([dict(MAST, box={"min": [0, 0, 0], "max": [1, 1, 1]})], r"obstacles\[0\]: .*expected exactly one shape"),
    ([{"name": "x", "box": {"min": [0, 0, 0], "max": [1, 0, 1]}}], r"obstacles\[0\].box.max \(m\): .*\(y: 0 is "),
    ([{"name": "x", "box": {"min": [0, 0], "max": [1, 1, 1]}}], r"obstacles\[0\].box.min \(m\): .*a corner"),
    ([{"name": "x", "cylinder": {"center": [1, 8], "radius": 0, "z": [0, 1]}}], r"radius \(m\): got 0.*positive"),
    ([{"name": "x", "cylinder": {"center": [1, 8], "radius": 1, "z": [2, 1]}}], r"z \(m\): .*z_min below z_max"),
    ([{"name": "x", "cylinder": {"center": [1, 8], "radius": 1, "hight": [0, 1]}}],
     r"obstacles\[0\].cylinder: an unknown key .*expected one of center, radius, z"),
    ([{"name": "x", "sphere": {}}], r"obstacles\[0\]: an unknown key .*expected one of name, box, cylinder"),
    ([{"name": "post", "cylinder": {"center": [-3.259, -0.475], "radius": 0.2, "z": [0, 9]}}],
     r"obstacles\[0\] \(post\): .*winch 1 at .* is -0.174 m from this cylinder"),
])
def test_bad_obstacles_are_refused_naming_the_field(obstacles, message):
    with pytest.raises(ConfigError, match=message):
        robot_from_dict(robot_dict(obstacles=obstacles))


def test_the_distance_to_each_obstacle_equals_a_dense_search(robot):
    """Every cable against both obstacles at four poses (one turned, cables
    through the mast and the beam among them): the kernel's signed distance
    equals the smallest over 10^5 points to 1e-6 m, its arc coordinate gives
    that distance back, and the pruning bound is below it."""
    rows, n = robot.obstacle_rows, robot.n_cables
    through = 0
    for _, _, _, curves in _cases(robot):
        for k, obstacle in enumerate(robot.obstacles):
            kind = BOX if obstacle.shape == "box" else CYLINDER
            for i, curve in enumerate(curves):
                row = np.ascontiguousarray(rows[k * n + i])
                cable = curve.as_tuple()
                d, s = obstacle_distance(cable, kind, row, 2)
                assert d == pytest.approx(dense_distance(curve, obstacle), abs=1e-6), (obstacle.name, i)
                assert solid_distance(curve.points([s]), obstacle)[0] == pytest.approx(d, abs=1e-9)
                lower = obstacle_lower(cable, kind, row, 2)
                assert lower <= max(d, 0.0) + 1e-12
                through += d < 0.0
    assert through >= 2


def test_the_margin_is_the_worst_of_pairs_and_obstacles(robot):
    """worst_pairs' margin is the largest clearance - distance over the pairs
    and the cables against each obstacle (each measured here by the dense
    search), and names the obstacle when one binds."""
    from cdpr_workspace.model.interference import closest_points

    named = 0
    for position, rotation, solution, curves in _cases(robot):
        geometry = pose_geometry(robot, np.asarray(position)[None], rotation)
        worst = worst_pairs(robot, solution.unknowns[None], geometry.x_b, geometry.z_b, geometry.u, geometry.lever)
        candidates = {}
        pairs, clearances = robot.interference_pairs
        for (i, j), c in zip(pairs, clearances):
            candidates[(i, j, -1)] = c - closest_points(curves[i], curves[j]).distance
        for k, obstacle in enumerate(robot.obstacles):
            for i, curve in enumerate(curves):
                candidates[(i, -1, k)] = robot.obstacle_rows[k * 6 + i, 8] - dense_distance(curve, obstacle)
        best = max(candidates.values())
        assert worst.margin[0] == pytest.approx(best, abs=1e-6)
        # The item it names reaches that margin (two cables may tie, by symmetry).
        key = (int(worst.pair[0, 0]), int(worst.pair[0, 1]), int(worst.obstacle[0]))
        assert candidates[key] == pytest.approx(best, abs=1e-6)
        named += key[2] >= 0
    assert named >= 2


def test_check_pose_names_the_obstacle(robot):
    """A pose whose cable goes through the mast is out by interference, the
    cable and the obstacle named and the distance negative (through it)."""
    check = check_pose(robot, (3.4, 7.3, 2.0), None, ["tension", "interference"])
    assert not check.reachable and check.condition == "interference"
    c = check.cable_clearance
    assert c["obstacle"] == "mast" and len(c["cables"]) == 1 and c["distance"] < 0.0
    assert c["margin"] == pytest.approx(c["distance"] - c["clearance"])
    assert "obstacle 'mast' (through it)" in check.message
