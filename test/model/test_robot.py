"""Robot configuration: the reference file in SI units, and one test per rule."""

import math

import numpy as np
import pytest
import yaml

from cdpr_workspace.model.robot import ConfigError, load_robot, robot_from_dict

from test.support.robots import robot_dict


def test_reference_robot_in_si_units(robot):
    assert robot.name == "MARIONET-CRANE"
    np.testing.assert_allclose(robot.winches[1], [9.421, -3.482, 11.555])
    np.testing.assert_allclose(robot.attachments[0], [-0.10, -0.93, -0.03])
    assert robot.diameter == pytest.approx(0.004)
    assert robot.stiffness == pytest.approx(1e11 * math.pi * 0.002**2)
    assert robot.cable_weight == pytest.approx(0.079 * 9.81)
    assert robot.section_altitude == pytest.approx(2.0)
    assert robot.start_xy == pytest.approx((3.0, 8.0))
    assert robot.max_tension == 13734.0 and robot.platform_mass == 100.0


def test_robot_is_immutable(robot):
    with pytest.raises(Exception):
        robot.platform_mass = 3.0
    with pytest.raises(ValueError):
        robot.winches[0, 0] = 1.0


def test_dict_and_file_agree(robot):
    from_dict = robot_from_dict(robot_dict())
    np.testing.assert_allclose(from_dict.winches, robot.winches)
    assert from_dict.stiffness == pytest.approx(robot.stiffness)


def _cable(**changes):
    data = robot_dict()["cable"]
    data.update(changes)
    return data


BAD = {
    "two winches": (dict(winches=robot_dict()["winches"][:2]), "winches: got '2 points', expected 3 to 12"),
    "seven attachments": (dict(attachments=robot_dict()["attachments"] + [[0, 0, 0]]), "attachments"),
    "point with two coordinates": (dict(winches=[[0, 0]] + robot_dict()["winches"][1:]), r"winches\[0\]"),
    "coincident winches": (dict(winches=[robot_dict()["winches"][0]] * 2 + robot_dict()["winches"][2:]),
                           r"winches\[1\].*distinct from winches\[0\]"),
    "unknown unit": (dict(length_unit="inch"), "length_unit: got 'inch'"),
    "zero mass": (dict(platform={"mass": 0.0}), r"platform.mass \(kg\): got 0.0, expected a positive"),
    "negative mass": (dict(platform={"mass": -5}), r"platform.mass"),
    "missing mass": (dict(platform={}), r"platform.mass.*missing"),
    "zero diameter": (dict(cable=_cable(diameter=0)), r"cable.diameter \(m\)"),
    "negative modulus": (dict(cable=_cable(young_modulus=-1e9)), r"cable.young_modulus \(Pa\)"),
    "zero linear density": (dict(cable=_cable(linear_density=0.0)), r"cable.linear_density"),
    "zero tension limit": (dict(cable=_cable(max_tension=0.0)), r"cable.max_tension \(N\)"),
    "NaN coordinate": (dict(winches=[[float("nan"), 0, 9]] + robot_dict()["winches"][1:]), "finite"),
    "infinite modulus": (dict(cable=_cable(young_modulus=float("inf"))), "finite"),
    "text for a number": (dict(cable=_cable(diameter="thick")), r"cable.diameter.*'thick'"),
    "boolean for a number": (dict(platform={"mass": True}), r"platform.mass"),
    "cable section missing": (dict(cable=None), "cable: got None"),
    "bad rpy": (dict(cross_section={"altitude": 2, "rpy": [0, 0], "start": [3, 8]}), "cross_section.rpy"),
    "bad start": (dict(cross_section={"altitude": 2, "start": [3]}), "cross_section.start"),
    "empty name": (dict(name=""), "name"),
    "escape ratio of one chord": (dict(escape_bound={"rest_length_ratio": 1.0}), r"escape_bound.rest_length_ratio: "
                                  r"got 1.0, expected a number above 1"),
    "escape ratio as text": (dict(escape_bound={"rest_length_ratio": "long"}), r"escape_bound.rest_length_ratio"),
    "escape ratio NaN": (dict(escape_bound={"rest_length_ratio": float("nan")}), r"escape_bound.rest_length_ratio"),
    "escape fraction of the weight": (dict(escape_bound={"fx_fraction": 1.0}), r"escape_bound.fx_fraction: got 1.0"),
    "negative escape fraction": (dict(escape_bound={"fx_fraction": -1e-6}), r"escape_bound.fx_fraction"),
    "escape bound unknown key": (dict(escape_bound={"ratio": 5}), r"escape_bound"),
    "escape bound not a mapping": (dict(escape_bound=10), r"escape_bound: got 10, expected a mapping"),
}


@pytest.mark.parametrize("changes,message", BAD.values(), ids=BAD.keys())
def test_each_validation_rule(changes, message):
    with pytest.raises(ConfigError, match=message):
        robot_from_dict(robot_dict(**changes))


def test_not_a_mapping():
    with pytest.raises(ConfigError, match="a YAML mapping"):
        robot_from_dict([1, 2, 3])


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_robot(tmp_path / "nope.yaml")


def test_bad_yaml(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("name: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_robot(path)


def test_length_unit_is_applied(tmp_path):
    data = robot_dict(length_unit="mm")
    data["winches"] = (np.array(data["winches"]) * 1000).tolist()
    data["attachments"] = (np.array(data["attachments"]) * 1000).tolist()
    data["cable"]["diameter"] = 4.0
    robot = robot_from_dict(data)
    np.testing.assert_allclose(robot.winches[0], [-3.259, -0.475, 8.826])
    assert robot.diameter == pytest.approx(0.004)


def test_a_file_that_is_not_a_robot_file_is_not_echoed(tmp_path):
    """A robot_file pointed at another file (a live parameter change from any ROS
    client) must not show that file's content in the refusal."""
    from cdpr_workspace.model.robot import ConfigError, load_robot

    secret = tmp_path / "credentials.yaml"
    secret.write_text("api_token: s3cr3t-value\nuser: operator\n")
    with pytest.raises(ConfigError) as error:
        load_robot(secret)
    assert "s3cr3t" not in str(error.value) and "api_token" not in str(error.value)
    with pytest.raises(ConfigError) as error:
        load_robot("/etc/passwd")
    assert "root" not in str(error.value)


def test_the_escape_bound_is_the_robot_files(tmp_path):
    """Default 10 chords and 1e-6 of the weight; a file's own, YAML .inf for
    none; with_escape_bound for one run (inf: both criteria off)."""
    robot = robot_from_dict(robot_dict())
    assert (robot.escape_rest_ratio, robot.escape_fx_fraction) == (10.0, 1e-6)
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(robot_dict()) + "escape_bound:\n  rest_length_ratio: .inf\n  fx_fraction: 0\n")
    free = load_robot(path)
    assert math.isinf(free.escape_rest_ratio) and free.escape_fx_fraction == 0.0
    assert free.escape_bound_text == "no escape bound"
    looser = robot.with_escape_bound(1000.0)
    assert (looser.escape_rest_ratio, looser.escape_fx_fraction) == (1000.0, 1e-6)
    off = robot.with_escape_bound(math.inf)
    assert math.isinf(off.escape_rest_ratio) and off.escape_fx_fraction == 0.0
    with pytest.raises(ConfigError, match="--escape-bound: got 0.5, expected a number above 1"):
        robot.with_escape_bound(0.5, "--escape-bound")

