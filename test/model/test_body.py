"""The platform's body in the interference condition (docs/method.md, section
12): the loader's rules, each cable's departure (interference.body_departure,
rotation recovered from two levers) against the body's faces written here on
their own, and the physics it stands for: where a cable departs inwards its
curve's points just before the attachment are inside the body, and where it
departs outwards by more than its radius none is."""

from __future__ import annotations

import numpy as np
import pytest

from cdpr_workspace import solve_ik
from cdpr_workspace.kinematics.ik import pose_geometry
from cdpr_workspace.model.config_file import ConfigError
from cdpr_workspace.model.interference import BODY, cable_curves, worst_pairs
from cdpr_workspace.model.pose import rpy_to_matrix
from cdpr_workspace.model.robot import load_robot, robot_from_dict, share_file
from cdpr_workspace.reach.pose_check import check_pose

from test.support.figures import polygon_vertices
from test.support.robots import robot_dict

#: CoGiRo-size-8's platform: its attachment points are the corners of this box.
HALF = np.array([0.5, 0.5, 0.25])


@pytest.fixture(scope="module")
def cogiro():
    return load_robot(share_file("config", "cogiro_8.yaml"))


def _departures(robot, position, rotation, y):
    """Each cable's departure [m], from the box's six faces (platform frame
    n = +-e_k, h = HALF_k), turned by ``rotation``: the body's size times the
    largest n . d over the faces through b_i, d along the tension."""
    b = robot.attachments
    d = position + b @ rotation.T - robot.winches
    u = d[:, :2] / np.hypot(d[:, 0], d[:, 1])[:, None]
    out = []
    for i in range(robot.n_cables):
        t = -np.r_[y[i, 0] * u[i], y[i, 1]]
        t /= np.linalg.norm(t)
        normals = [rotation @ (s * np.eye(3)[k]) for k in range(3) for s in (1, -1)
                   if abs(s * b[i, k] - HALF[k]) < 1e-9]
        out.append(np.sqrt((4 * HALF**2).sum()) * max(n @ t for n in normals))
    return np.array(out)


def test_the_default_body_is_the_hull_of_the_attachment_points(cogiro):
    """CoGiRo-size-8's attachment points are a box's corners: its body is that
    box (6 faces, 1.5 m across); MARIONET-CRANE's are coplanar: no body;
    "none" switches the default off."""
    assert cogiro.body.given == "attachments" and len(cogiro.body.planes) == 6
    assert cogiro.body.size == pytest.approx(1.5)
    assert load_robot().body is None
    data = robot_dict(attachments=[[float(v) for v in p] for p in cogiro.attachments[:6]])
    assert robot_from_dict(dict(data, platform={"mass": 100.0, "body": "none"})).body is None


@pytest.mark.parametrize("body, message", [
    ({"box": {"min": [-0.3, -0.95, 0.0], "max": [0.3, 0.55, 0.6]}}, r"attachments\[0\]: .*inside the box body"),
    ({"box": {"min": [-0.3, -0.95, -0.1], "max": [0.3, 0.4, 0.5]}}, r"attachments\[1\]: .*outside the box body"),
    ({"points": [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]}, r"platform.body.points \(m\): .*spanning a volume"),
    ({"box": {"min": [0, 0, 0], "max": [1, 1, 1]}, "points": []}, r"platform.body: .*exactly one of box"),
    ({"sphere": 1}, r"platform.body: an unknown key"),
    ([1, 2], r"platform.body: got \[1, 2\], expected a mapping"),
])
def test_bad_bodies_are_refused_naming_the_field(body, message):
    """MARIONET-CRANE-4's three attachment points (0.5 m above G) on a box's
    top face are accepted; a box they are inside or outside, flat points,
    two shapes, an unknown key or a list are refused."""
    crane = {"attachments": [[-0.1, -0.93, 0.5], [0.27, 0.5, 0.5], [-0.27, 0.5, 0.5]],
             "winches": robot_dict()["winches"][:3]}
    good = {"box": {"min": [-0.3, -0.95, 0.0], "max": [0.3, 0.55, 0.5]}}
    assert robot_from_dict(robot_dict(**crane, platform={"mass": 100.0, "body": good})).body.given == "box"
    with pytest.raises(ConfigError, match=message):
        robot_from_dict(robot_dict(**crane, platform={"mass": 100.0, "body": body}))
    with pytest.raises(ConfigError, match=r"obstacles\[0\].name: got 'platform body'"):
        robot_from_dict(robot_dict(obstacles=[{"name": "platform body", "box": {"min": [0, 0, 0],
                                                                                "max": [1, 1, 1]}}]))


POSES = [((7.5, 5.5, 2.5), (0.0, 0.0, 0.0)), ((0.4, 5.0, 2.5), (0.0, 0.0, 0.0)), ((1.0, 1.0, 2.5), (0.0, 0.0, 0.0)),
         ((7.0, 5.0, 3.0), (0.1, -0.05, 0.3)), ((14.2, 9.0, 2.0), (0.0, 0.05, -0.2))]


def test_the_departure_is_the_faces_written_here(cogiro):
    """worst_pairs' margin, where the body binds, is the radius minus the
    departure computed here from the box's faces (to 1e-12 m), at five poses,
    two of them turned (the kernel takes the rotation back from two levers);
    and the body binds at the poses near the sides."""
    bound = 0
    for position, rpy in POSES:
        rotation = rpy_to_matrix(rpy)
        y = solve_ik(cogiro, np.array(position), rotation)[0].unknowns
        g = pose_geometry(cogiro, np.asarray(position)[None], rotation)
        worst = worst_pairs(cogiro, y[None], g.x_b, g.z_b, g.u, g.lever)
        here = cogiro.diameters / 2 + cogiro.clearance - _departures(cogiro, np.array(position), rotation, y)
        if worst.obstacle[0] == BODY:
            bound += 1
            assert worst.margin[0] == pytest.approx(here.max(), abs=1e-12)
            assert worst.pair[0, 0] == int(np.argmax(here))
        else:
            assert worst.margin[0] >= here.max() - 1e-12
    assert bound >= 2


def test_an_inward_departure_is_a_cable_through_the_body(cogiro):
    """At each pose and cable: a departure below 0 has the curve's points 1 mm
    and 1 cm before the attachment inside the box (platform frame); a
    departure above 1 cm has none of 200 points over the last metre inside."""
    inwards = 0
    for position, rpy in POSES:
        rotation = rpy_to_matrix(rpy)
        y = solve_ik(cogiro, np.array(position), rotation)[0].unknowns
        departures = _departures(cogiro, np.array(position), rotation, y)
        for i, curve in enumerate(cable_curves(cogiro, position, rotation, y)):
            def inside(s):
                p = (curve.points(s) - position) @ rotation
                return np.all(np.abs(p) < HALF - 1e-12, axis=1)
            if departures[i] < 0:
                inwards += 1
                assert inside(curve.rest_length - np.array([1e-3, 1e-2])).all()
            elif departures[i] > 0.01:
                assert not inside(curve.rest_length - np.linspace(1e-4, 1.0, 200)).any()
    assert inwards >= 2


def test_check_pose_names_the_body(cogiro):
    """At (0.4, 5, 2.5) m cable 2 goes through CoGiRo-size-8's platform."""
    c = check_pose(cogiro, (0.4, 5.0, 2.5), None, ["tension", "interference"])
    assert not c.reachable and c.cable_clearance["obstacle"] == "platform body"
    assert c.cable_clearance["cables"] == [2] and c.cable_clearance["distance"] < 0
    assert "cable 2 leaves the platform's body inwards" in c.message


def test_the_section_border_lies_where_a_cable_grazes_the_body(cogiro):
    """CoGiRo-size-8 at z = 2.5 m, 10 cm: its border is interference all
    round, about 0.5 m inside the frame, where a cable starts to cross the
    platform; at each of its vertices where the body binds, the radius minus
    the departure computed here is within 1e-6 m of 0."""
    from cdpr_workspace.section.border import SectionRequest, cross_section

    section = cross_section(cogiro, SectionRequest(altitude=2.5, alpha=0.1, start=cogiro.start_xy,
                                                   conditions=("tension", "interference")))
    assert set(section.polygons.perimeter) == {"interference"}
    checked = 0
    for xy, y, label, _ in polygon_vertices(section):
        position = np.array([*xy, 2.5])
        g = pose_geometry(cogiro, position[None], np.eye(3))
        if worst_pairs(cogiro, y[None], g.x_b, g.z_b, g.u, g.lever).obstacle[0] != BODY:
            continue
        here = cogiro.diameters / 2 + cogiro.clearance - _departures(cogiro, position, np.eye(3), y)
        assert abs(here.max()) <= 1e-6, xy
        checked += 1
    assert checked > 50
