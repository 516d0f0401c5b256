"""The matrix of bad inputs: robot files and requests, each with where it enters
(command line, service) and the words its one-line error must contain.

Used by test_bad_inputs.py and by scripts/reliability_report.py, which writes
the table of docs/reliability.md from it.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Callable

import yaml

from test.support.robots import robot_dict


@dataclass(frozen=True)
class BadInput:
    name: str
    needle: str  # must appear in the error message
    cli: list[str] | None = None  # argv; "{robot}" is replaced by a robot file path
    robot: dict | str | bytes | None = None  # robot file content (dict as YAML, str as text, bytes as is)
    service: str | None = None  # "ik", "check", "section"
    request: dict = field(default_factory=dict)  # fields of the service request
    truncates: bool = False  # not an error: a result flagged truncated


def _robot(**changes) -> dict:
    return robot_dict(**changes)


def _cable(**changes) -> dict:
    data = robot_dict()["cable"]
    data.update(changes)
    return data


_W = robot_dict()["winches"]
IK = ["ik", "--position", "3", "8", "2", "--robot", "{robot}"]

ROBOT_FILES = [
    BadInput("missing robot file", "does not exist", cli=["ik", "--position", "3", "8", "2", "--robot",
                                                          "/no/such/robot.yaml"]),
    BadInput("robot file is not YAML", "not valid YAML at line", cli=IK, robot="name: [unclosed\n"),
    BadInput("robot file is empty", "is empty, expected a YAML mapping", cli=IK, robot=""),
    BadInput("robot file is a list", "expected a YAML mapping", cli=IK, robot="- 1\n- 2\n"),
    BadInput("two cables", "expected 3 to 12 points, one per cable", cli=IK, robot=_robot(winches=_W[:2])),
    BadInput("five winches, six attachment points", "attachments: got '6 points', expected exactly 5", cli=IK,
             robot=_robot(winches=_W[:5])),
    BadInput("thirteen cables", "expected 3 to 12 points", cli=IK,
             robot=_robot(winches=[[float(k), 0.0, 8.0] for k in range(13)])),
    BadInput("seven attachment points", "attachments", cli=IK,
             robot=_robot(attachments=robot_dict()["attachments"] + [[0, 0, 0]])),
    BadInput("zero platform mass", "platform.mass (kg): got 0.0, expected a positive", cli=IK,
             robot=_robot(platform={"mass": 0})),
    BadInput("negative platform mass", "platform.mass (kg): got -100.0", cli=IK, robot=_robot(platform={"mass": -100})),
    BadInput("zero cable diameter", "cable.diameter (m): got 0.0", cli=IK, robot=_robot(cable=_cable(diameter=0))),
    BadInput("negative Young modulus", "cable.young_modulus (Pa): got -1000000000.0", cli=IK,
             robot=_robot(cable=_cable(young_modulus=-1e9))),
    BadInput("zero linear density", "cable.linear_density (kg/m): got 0.0", cli=IK,
             robot=_robot(cable=_cable(linear_density=0))),
    BadInput("unknown length unit", "length_unit: got 'furlong', expected one of m, cm, mm", cli=IK,
             robot=_robot(length_unit="furlong")),
    BadInput("NaN coordinate", "winches[0]: got nan, expected a finite number", cli=IK,
             robot=_robot(winches=[[math.nan, 0, 9]] + _W[1:])),
    BadInput("infinite Young modulus", "cable.young_modulus (Pa): got inf, expected a finite number", cli=IK,
             robot=_robot(cable=_cable(young_modulus=math.inf))),
    BadInput("coincident winch points", "winches[1]", cli=IK, robot=_robot(winches=[_W[0], _W[0]] + _W[2:])),
    BadInput("text for a number", "cable.diameter (m): got 'thick'", cli=IK, robot=_robot(cable=_cable(diameter="thick"))),
    BadInput("missing cable section", "cable: got None", cli=IK, robot=_robot(cable=None)),
    BadInput("missing platform mass", "platform.mass (kg): got None, expected a number (field is missing)",
             cli=IK, robot=_robot(platform={})),
]

REQUESTS = [
    BadInput("NaN position", "--position: got nan", cli=["ik", "--position", "3", "nan", "2"]),
    BadInput("NaN position (service)", "pose.position.y: got nan", service="ik", request=dict(position=(3, math.nan, 2))),
    BadInput("infinite position (service)", "pose.position.z: got inf", service="check",
             request=dict(position=(3, 8, math.inf))),
    BadInput("infinite orientation angle", "--rpy: got inf", cli=["ik", "--position", "3", "8", "2", "--rpy", "inf", "0", "0"]),
    BadInput("zero-norm quaternion", "pose.orientation: quaternion norm is 0", service="ik",
             request=dict(quaternion=(0.0, 0.0, 0.0, 0.0))),
    BadInput("zero-norm quaternion (section)", "orientation: quaternion norm is 0", service="section",
             request=dict(orientation=(0.0, 0.0, 0.0, 0.0))),
    BadInput("NaN quaternion", "pose.orientation: got [nan", service="check",
             request=dict(quaternion=(math.nan, 0.0, 0.0, 1.0))),
    BadInput("NaN in a seed (check_pose)", "seed: got non-finite values, expected fx, fz [N] and rest_length [m]",
             service="check", request=dict(seed={"fz": [0.0] * 5 + [math.nan]})),
    BadInput("zero rest length in a seed (check_pose)", "seed: fx and rest_length must be positive (N, m)",
             service="check", request=dict(seed={"rest_length": [10.0] * 5 + [0.0]})),
    BadInput("degenerate pose: a platform point below its winch", "straight below its winch",
             cli=["ik", "--position", "-3.159", "0.455", "2"], service="ik", request=dict(position=(-3.159, 0.455, 2))),
    BadInput("alpha = 0", "alpha: got 0.0, expected a positive grid step", cli=["section", "--alpha", "0"]),
    BadInput("alpha < 0", "alpha: got -0.05", cli=["section", "--alpha", "-0.05"], service="section",
             request=dict(alpha=-0.05)),
    BadInput("alpha NaN", "alpha", cli=["section", "--alpha", "nan"], service="section", request=dict(alpha=math.nan)),
    BadInput("alpha so small the grid would not fit", "more than 1e+12", cli=["section", "--alpha", "1e-6"],
             service="section", request=dict(alpha=1e-6)),
    BadInput("alpha so small the pose budget is exceeded", "pose budget of 2000 poses reached",
             cli=["section", "--alpha", "0.005", "--max-poses", "2000"], service="section",
             request=dict(alpha=0.005, max_poses=2000), truncates=True),
    BadInput("unknown condition name", "unknown condition 'wind', expected some of",
             cli=["section", "--conditions", "tension,wind"], service="section", request=dict(conditions=["wind"])),
    BadInput("unknown condition name (check_pose)", "unknown condition 'gravity'", service="check",
             request=dict(conditions=["gravity"])),
    BadInput("start pose outside the bounding region", "start: (40.0, 40.0) lies outside the region",
             cli=["section", "--start", "40", "40"], service="section", request=dict(start=(40.0, 40.0))),
    BadInput("start pose with no IK solution", "start: no IK solution reached at (0.0, 19.0, 2.0) m",
             cli=["section", "--start", "0", "19"], service="section", request=dict(start=(0.0, 19.0))),
    BadInput("start pose out of the workspace", "m is out of the workspace (ground)",
             cli=["section", "--start", "1", "7.9", "--conditions", "ground"], service="section",
             request=dict(start=(1.0, 7.9), conditions=["ground"])),
    BadInput("absurd altitude (100 km)", "start: no IK solution reached", cli=["section", "--z", "1e5"],
             service="section", request=dict(altitude=1e5)),
    BadInput("absurd altitude (1e300 m)", "got 1e+300 m, expected within 1e+06 m",
             cli=["section", "--z", "1e300"], service="section", request=dict(altitude=1e300)),
    BadInput("absurd position (1e300 m)", "position: got [3.0, 8.0, 1e+300], expected coordinates within 1e+06 m",
             cli=["ik", "--position", "3", "8", "1e300"], service="ik", request=dict(position=(3, 8, 1e300))),
    BadInput("altitude below the ground", "got -50.0 m, expected at or above the ground",
             cli=["section", "--z", "-50"], service="section", request=dict(altitude=-50.0)),
    BadInput("altitude NaN", "--z: got nan", cli=["section", "--z", "nan"]),
    BadInput("altitude infinite (service)", "altitude: got inf", service="section", request=dict(altitude=math.inf)),
    BadInput("negative tension limit", "tension: got -10.0", cli=["section", "--max-tension", "-10"],
             service="section", request=dict(max_tension=-10.0)),
    BadInput("negative time budget", "time_budget: got -1.0", service="section", request=dict(time_budget=-1.0)),
    BadInput("zero pose budget", "--max-poses: got 0", cli=["section", "--max-poses", "0"]),
    BadInput("inverted bounding region", "region: got", cli=["section", "--region", "5", "1", "0", "10"]),
    BadInput("non-numeric position", "--position", cli=["ik", "--position", "three", "8", "2"]),
    BadInput("missing position", "--position", cli=["ik"]),
    BadInput("negative polygon tolerance", "--polygon-tolerance: got -1.0", cli=["section", "--polygon-tolerance", "-1"]),
    BadInput("negative thread count", "--threads: got -1", cli=["section", "--threads", "-1"]),
    BadInput("thread count above numba's pool", "threads: got 10000, expected 1 to",
             cli=["section", "--threads", "10000"]),
    BadInput("unwritable output directory", "--json: directory", cli=["section", "--json", "/no/such/dir/out.json"]),
]


def _text(**changes) -> str:
    return yaml.safe_dump(_robot(**changes), sort_keys=False)


def _alias_bomb() -> str:
    """1 KB of YAML whose `name` holds 10^9 references: cheap to load, ruinous to print."""
    levels = ["&l0 [x, x, x, x, x, x, x, x, x, x]"] + [
        f"&l{k} [" + ", ".join([f"*l{k - 1}"] * 10) + "]" for k in range(1, 9)]
    return _text().replace("name: test-robot", "name: [" + ", ".join(levels) + "]")


_COLLINEAR = [[float(2 * k), 0.0, 9.0] for k in range(6)]
# Typos, degenerate robots, hostile files (reliability II).
STRICT_FILES = [
    BadInput("misspelt key lenght_unit", "lenght_unit: unknown key in", cli=IK,
             robot=_text().replace("length_unit", "lenght_unit")),
    BadInput("misspelt key groundaltitude", "did you mean 'ground_altitude'?", cli=IK,
             robot=_text().replace("ground_altitude", "groundaltitude")),
    BadInput("misspelt key crosssection", "did you mean 'cross_section'?", cli=IK,
             robot=_text().replace("cross_section", "crosssection")),
    BadInput("unknown key gravty", "gravty: unknown key in", cli=IK, robot=_text() + "gravty: 9.81\n"),
    BadInput("misspelt key in cable", "cable.diamter: unknown key", cli=IK,
             robot=_text().replace("diameter", "diamter")),
    BadInput("duplicate key", "duplicate key 'ground_altitude' (first at line", cli=IK,
             robot=_text() + "ground_altitude: 150.0\n"),
    BadInput("collinear winches", "wrench matrix has rank", cli=IK, robot=_robot(winches=_COLLINEAR)),
    BadInput("attachment points all at G", "wrench matrix has rank 3 < 6", cli=IK,
             robot=_robot(attachments=[[0.0, 0.0, 0.0]] * 6)),
    BadInput("winches on the ground", "a winch above the ground", cli=IK,
             robot=_robot(winches=[[w[0], w[1], 0.0] for w in _W])),
    BadInput("coordinates of 1e300", "coordinates within 1e+06 m", cli=IK,
             robot=_robot(winches=[[1e300, 0.0, 9.0]] + _W[1:])),
    BadInput("Young modulus of 1e-30 Pa", "between 1e+06 and 1e+13 for a cable robot", cli=IK,
             robot=_robot(cable=_cable(young_modulus=1e-30))),
    BadInput("platform of 1e30 kg", "platform.mass (kg): got 1e+30", cli=IK, robot=_robot(platform={"mass": 1e30})),
    BadInput("diameter of 1e200", "cable.diameter (m): got 1e+200", cli=IK, robot=_robot(cable=_cable(diameter=1e200))),
    BadInput("length unit as a list", "length_unit: got ['cm']", cli=IK, robot=_robot(length_unit=["cm"])),
    BadInput("latin-1 robot file", "is not UTF-8 text", cli=IK, robot=_text().replace("test-robot", "café").encode("latin-1")),
    BadInput("UTF-16 robot file", "is not UTF-8 text", cli=IK, robot=_text().encode("utf-16")),
    BadInput("binary robot file", "is not UTF-8 text", cli=IK, robot=bytes(range(256)) * 4),
    BadInput("alias bomb in a rejected field", "name: got [[", cli=IK, robot=_alias_bomb()),
    BadInput("robot file of 2 MB", "more than the 1000000 a configuration file may have", cli=IK,
             robot=_text() + "#" * 2_000_000 + "\n"),
    BadInput("robot file is a directory", "is a directory, expected a YAML file",
             cli=["ik", "--position", "3", "8", "2", "--robot", "/tmp"]),
]
STRICT_REQUESTS = [
    BadInput("--csv names a directory", "--csv: '/tmp' is a directory", cli=["section", "--alpha", "0.1", "--csv", "/tmp"]),
    BadInput("--plot with no figure suffix", "--plot: 'x.txt' has no figure suffix",
             cli=["section", "--alpha", "0.1", "--plot", "x.txt"]),
    BadInput("call --timeout nan", "--timeout: got nan", cli=["call", "ik", "--position", "3", "8", "2", "--timeout", "nan"]),
    BadInput("call --timeout 0", "--timeout: got 0.0", cli=["call", "ik", "--position", "3", "8", "2", "--timeout", "0"]),
    BadInput("call --node with a bad name", "--node: 'bad name!' is not a valid node name",
             cli=["call", "ik", "--position", "3", "8", "2", "--node", "bad name!"]),
    BadInput("certify depth 9", "got 9, expected 0 to 8 (bisections of a cell)",
             cli=["section", "--alpha", "0.1", "--certify", "--certify-depth", "9"],
             service="section", request=dict(certify=True, certify_cells=True, certify_depth=9)),
    BadInput("--certify-depth without --certify", "--certify-depth: only with --certify",
             cli=["section", "--alpha", "0.1", "--certify-depth", "1"]),
    BadInput("--certify-budget 0", "--certify-budget: got 0, expected a whole number of cell tests, at least 1",
             cli=["section", "--alpha", "0.1", "--certify", "--certify-budget", "0"]),
    BadInput("--certify-budget without --certify", "--certify-budget: only with --certify",
             cli=["section", "--alpha", "0.1", "--certify-budget", "100"]),
    BadInput("certify_cells without certify", "certify_cells: true while certify is false",
             service="section", request=dict(certify_cells=True)),
    BadInput("--workers 0", "--workers: got 0, expected 1 to 256",
             cli=["section", "--alpha", "0.1", "--certify", "--workers", "0"]),
    BadInput("min rest length above max", "no pose can meet both",
             cli=["section", "--conditions", "rest_length", "--min-rest-length", "30", "--max-rest-length", "10"],
             service="section", request=dict(conditions=["rest_length"], min_rest_length=30.0, max_rest_length=10.0)),
]

_WAYPOINTS = "waypoints: [[3, 8, 2], [2, 8, 2]]\n"
_ATLAS = ["atlas", "--workers", "0", "--quiet", "--output", "/tmp/cdpr_bad_input_atlas.h5"]
COMMANDS = [
    BadInput("path file missing", "path file: '/nonexistent/p.csv' does not exist",
             cli=["path", "--file", "/nonexistent/p.csv"]),
    BadInput("path waypoint of two numbers", "waypoints[0]: got [3, 8], expected [x, y, z]",
             cli=["path", "--file", "{robot}"], robot="waypoints: [[3, 8]]\n"),
    BadInput("path --step 0", "step: got 0.0 m", cli=["path", "--file", "{robot}", "--step", "0"], robot=_WAYPOINTS),
    BadInput("path --angle-step nan", "angle_step: got nan", cli=["path", "--file", "{robot}", "--angle-step", "nan"],
             robot=_WAYPOINTS),
    BadInput("path unknown condition", "unknown condition 'wind'",
             cli=["path", "--file", "{robot}", "--conditions", "wind"], robot=_WAYPOINTS),
    BadInput("fk negative rest length", "rest_length: got", cli=["fk", "--rest-length", "1", "2", "3", "4", "5", "-6"]),
    BadInput("atlas z range reversed", "z: z_max 1.0 m is below z_min 2.0 m", cli=_ATLAS + ["--z", "2", "1", "0.1"]),
    BadInput("atlas dz 0", "dz: got 0.0 m, expected > 0", cli=_ATLAS + ["--z", "1", "2", "0"]),
    BadInput("atlas too many levels", "levels, expected at most 2000", cli=_ATLAS + ["--z", "0", "100", "0.001"]),
    BadInput("atlas --workers -1", "--workers: got -1", cli=_ATLAS + ["--z", "1", "2", "0.5", "--workers", "-1"]),
    BadInput("atlas --mesh .obj", "--mesh: 'x.obj', expected a .ply or .stl",
             cli=_ATLAS + ["--z", "1", "2", "0.5", "--mesh", "x.obj"]),
    BadInput("atlas --yaw-range count 0", "--yaw-range: got", cli=_ATLAS + ["--z", "1", "2", "0.5", "--yaw-range",
                                                                           "-0.1", "0.1", "0"]),
    BadInput("atlas-query on a file that is not an atlas", "not readable as HDF5",
             cli=["atlas-query", "--file", "{robot}", "--position", "3", "8", "2"], robot="x: 1\n"),
]

ALL = ROBOT_FILES + STRICT_FILES + REQUESTS + STRICT_REQUESTS + COMMANDS


def write_robot(entry: BadInput, directory) -> str | None:
    if entry.robot is None:
        return None
    path = directory / (re.sub(r"[^a-z0-9]+", "_", entry.name.lower()) + ".yaml")
    if isinstance(entry.robot, bytes):
        path.write_bytes(entry.robot)
    else:
        path.write_text(entry.robot if isinstance(entry.robot, str) else yaml.safe_dump(entry.robot))
    return str(path)


def cli_argv(entry: BadInput, directory) -> list[str]:
    robot = write_robot(entry, directory)
    return [robot if a == "{robot}" else a for a in entry.cli]


def service_request(entry: BadInput) -> tuple[type, object]:
    """(service type, request) of a service entry."""
    from geometry_msgs.msg import Pose

    from cdpr_workspace_msgs.srv import CheckPose, ComputeCrossSection, SolveIK

    r = entry.request
    if entry.service in ("ik", "check"):
        pose = Pose()
        # float(): rclpy does not convert ints assigned to float64 fields.
        pose.position.x, pose.position.y, pose.position.z = map(float, r.get("position", (3.0, 8.0, 2.0)))
        q = r.get("quaternion", (0.0, 0.0, 0.0, 1.0))
        pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = map(float, q)
        if entry.service == "ik":
            return SolveIK, SolveIK.Request(pose=pose)
        req = CheckPose.Request(pose=pose, conditions=list(r.get("conditions", [])))
        if "seed" in r:  # {"fx": [...], "fz": [...], "rest_length": [...]}, the rest a valid seed's
            req.use_seed = True
            values = {"fx": [1e4] * 6, "fz": [1e4] * 6, "rest_length": [10.0] * 6, **r["seed"]}
            req.seed.fx, req.seed.fz, req.seed.rest_length = (list(map(float, values[k])) for k in values)
        return CheckPose, req
    req = ComputeCrossSection.Request()
    req.alpha = float(r.get("alpha", 0.05))
    req.conditions = list(r.get("conditions", []))
    if "start" in r:
        req.use_robot_start = False
        req.start_x, req.start_y = map(float, r["start"])
    if "altitude" in r:
        req.use_robot_altitude = False
        req.altitude = float(r["altitude"])
    if "orientation" in r:
        req.use_robot_orientation = False
        req.orientation.x, req.orientation.y, req.orientation.z, req.orientation.w = map(float, r["orientation"])
    for name in ("max_tension", "time_budget", "min_rest_length", "max_rest_length"):
        if name in r:
            setattr(req, name, float(r[name]))
    req.max_poses = int(r.get("max_poses", 0))
    req.certify = bool(r.get("certify", False))
    req.certify_cells = bool(r.get("certify_cells", False))
    req.certify_depth = int(r.get("certify_depth", 0))
    return ComputeCrossSection, req


SERVICE_NAMES = {"ik": "solve_ik", "check": "check_pose", "section": "compute_cross_section"}
Refusal = Callable[[object], tuple[bool, str]]


def refusal(entry: BadInput, response) -> tuple[bool, str]:
    """(refused or truncated as expected, message) of a service response."""
    if entry.service == "check":
        return response.condition == "invalid_request", response.message
    if entry.truncates:
        return response.success and response.truncated, response.truncated_reason
    return not response.success, response.message
