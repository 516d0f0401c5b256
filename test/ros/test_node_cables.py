"""The node on an 8-cable robot (interface version 0.2.0: per-cable arrays of the
robot's n values) and on a 4-cable crane (0.3.0: the orientations its free
angles reach): solve_ik, check_pose, check_path, solve_fk, a cross-section and
the stream's JointState, each against the core."""

from __future__ import annotations

import numpy as np
import pytest

from test.ros.test_ros_paths import _stream, pose, stamped
from test.support.ros_fixtures import Running

from cdpr_workspace import solve_ik  # noqa: E402
from cdpr_workspace.model.conditions import Limits  # noqa: E402
from cdpr_workspace.model.pose import rpy_to_matrix  # noqa: E402
from cdpr_workspace.model.robot import load_robot, share_file  # noqa: E402
from cdpr_workspace.report.pipeline import run_section  # noqa: E402
from cdpr_workspace.section.border import SectionRequest, cross_section  # noqa: E402
from cdpr_workspace_msgs.msg import IKSolution  # noqa: E402
from cdpr_workspace_msgs.srv import CheckPath, CheckPose, ComputeCrossSection, SolveFK, SolveIK  # noqa: E402

ROBOT = share_file("config", "cogiro_8.yaml")


def _serving(robot_file, name):
    """A node of its own serving ``robot_file`` (no start-up section)."""
    r = Running({"compute_on_start": False, "robot_file": str(robot_file)}, name=name)
    yield r
    r.stop()


@pytest.fixture(scope="module")
def cogiro():
    return load_robot(ROBOT)


@pytest.fixture(scope="module")
def running():
    yield from _serving(ROBOT, "cdpr_cables")


def test_solve_ik_and_check_pose_carry_eight_cables(running, cogiro):
    response = running.call(SolveIK, "solve_ik", SolveIK.Request(pose=pose(5.0, 4.0, 2.5)))
    assert response.success and response.robot == "CoGiRo-size-8"
    (sol,) = response.solutions
    core = solve_ik(cogiro, [5.0, 4.0, 2.5])[0]
    assert len(sol.rest_length) == 8
    np.testing.assert_allclose(sol.rest_length, core.rest_length, rtol=1e-12)
    # every family of the distribution: the core's list (one here)
    every = running.call(SolveIK, "solve_ik", SolveIK.Request(pose=pose(5.0, 4.0, 2.5), all_solutions=True))
    core_every = solve_ik(cogiro, [5.0, 4.0, 2.5], all_solutions=True)
    assert every.success and len(every.solutions) == len(core_every) == 1
    np.testing.assert_allclose(every.solutions[0].rest_length, core_every[0].rest_length, rtol=1e-12)
    seeded = running.call(CheckPose, "check_pose", CheckPose.Request(pose=pose(5.05, 4.0, 2.5), use_seed=True,
                                                                      seed=sol))
    assert seeded.reachable and len(seeded.solution.fx) == 8
    six = IKSolution(fx=list(sol.fx[:6]), fz=list(sol.fz[:6]), rest_length=list(sol.rest_length[:6]))
    refused = running.call(CheckPose, "check_pose", CheckPose.Request(pose=pose(5.0, 4.0, 2.5), use_seed=True,
                                                                      seed=six))
    assert refused.condition == "invalid_request" and refused.message.startswith("seed: got 6 fx")
    assert "expected 8 of each" in refused.message


def test_solve_fk_and_check_path_on_eight_cables(running, cogiro):
    core = solve_ik(cogiro, [6.0, 4.0, 2.5])[0]
    response = running.call(SolveFK, "solve_fk", SolveFK.Request(rest_length=core.rest_length.tolist(),
                                                                   use_guess=True, guess=pose(6.2, 4.1, 2.6)))
    assert response.success
    got = response.solutions[0].pose.position
    np.testing.assert_allclose([got.x, got.y, got.z], [6.0, 4.0, 2.5], atol=1e-9)
    assert len(response.solutions[0].fx) == 8
    six = running.call(SolveFK, "solve_fk", SolveFK.Request(rest_length=core.rest_length[:6].tolist()))
    assert not six.success and six.message.startswith("rest_length: got 6 values, expected 8")
    path = running.call(CheckPath, "check_path", CheckPath.Request(poses=[pose(5.0, 4.0, 2.5), pose(8.0, 4.0, 2.5)],
                                                                   conditions=["tension", "ground"]))
    assert path.success and path.reachable
    assert len(path.rest_length) == 8 * 2 and len(path.ground_clearance) == 8 * 2


def test_cross_section_service_matches_the_core(running, cogiro):
    request = ComputeCrossSection.Request(alpha=0.1, conditions=["tension", "min_tension"], min_tension=100.0)
    response = running.call(ComputeCrossSection, "compute_cross_section", request, timeout=120.0)
    assert response.success, response.message
    core = cross_section(cogiro, SectionRequest(altitude=2.5, alpha=0.1, start=(7.5, 5.5),
                                                conditions=("tension", "min_tension"),
                                                limits=Limits(min_tension=100.0)))
    assert response.area == pytest.approx(core.polygons.area, rel=1e-12) and response.area > 50.0
    assert len(response.max_tension_at_winch) == 8


def test_the_node_certifies_the_border_poses_of_an_eight_cable_section(running, cogiro):
    """certify on 8 cables (the tension distribution fixed by n - 6 rows,
    docs/method.md, section 11): the core's certificates, pose for pose."""
    request = ComputeCrossSection.Request(alpha=0.2, conditions=["tension"], certify=True)
    response = running.call(ComputeCrossSection, "compute_cross_section", request, timeout=120.0)
    assert response.success, response.message
    core = run_section(cogiro, SectionRequest(altitude=2.5, alpha=0.2, start=(7.5, 5.5), conditions=("tension",)),
                       certify=True).certificates
    assert response.poses_certifiable == core.summary.in_poses > 50
    assert response.poses_certified == core.summary.in_poses_certified > 0.9 * core.summary.in_poses
    assert list(response.border.certified) == [c is not None and c.certified for c in core.poses]
    cells = running.call(ComputeCrossSection, "compute_cross_section",
                         ComputeCrossSection.Request(alpha=1.0, conditions=["tension"], certify=True,
                                                     certify_cells=True, certify_depth=0), timeout=120.0)
    assert cells.success, cells.message
    assert cells.cells_tested > 100 and cells.certified_out_area == 0.0


def test_stream_setpoints_name_eight_cables(running, cogiro):
    answers, setpoints = _stream(running, [stamped(5.0 + 0.01 * k, 4.0, 2.5) for k in range(5)])
    assert len(answers) == 5 and all(a.reachable for a in answers)
    assert setpoints and setpoints[0].name == [f"cable_{i}" for i in range(1, 9)]
    assert len(setpoints[-1].position) == 8


# -- a crane: MARIONET-CRANE on 4 of its winches (interface 0.3.0: orientations) --

CRANE = share_file("config", "marionet_crane_4.yaml")
YAW = -0.5  # rad, the crane file's imposed yaw


def _yaw(angle):
    return (0.0, 0.0, float(np.sin(angle / 2)), float(np.cos(angle / 2)))


@pytest.fixture(scope="module")
def crane():
    return load_robot(CRANE)


@pytest.fixture(scope="module")
def crane_node():
    yield from _serving(CRANE, "cdpr_crane")


def test_a_crane_node_answers_the_ik_with_the_free_angles_solved(crane_node, crane):
    response = crane_node.call(SolveIK, "solve_ik", SolveIK.Request(pose=pose(3.0, 8.0, 2.0, _yaw(YAW))))
    assert response.success and response.robot == crane.name
    (sol,) = response.solutions
    (core,) = solve_ik(crane, [3.0, 8.0, 2.0], (0.0, 0.0, YAW))
    assert len(sol.rest_length) == 4
    np.testing.assert_allclose(sol.rest_length, core.rest_length, rtol=1e-12)
    np.testing.assert_allclose(sol.rpy, core.rpy, atol=1e-12)
    assert sol.rpy[2] == pytest.approx(YAW, abs=1e-12) and abs(sol.rpy[0]) + abs(sol.rpy[1]) > 1e-4
    check = crane_node.call(CheckPose, "check_pose", CheckPose.Request(pose=pose(3.0, 8.0, 2.0, _yaw(YAW))))
    assert check.reachable and list(check.solution.rpy) == list(sol.rpy)
    every = crane_node.call(SolveIK, "solve_ik", SolveIK.Request(pose=pose(3.0, 8.0, 2.0, _yaw(YAW)),
                                                                  all_solutions=True))
    # every equilibrium the core's multi-start search finds, in its order
    assert every.success, every.message
    core_every = solve_ik(crane, [3.0, 8.0, 2.0], (0.0, 0.0, YAW), all_solutions=True)
    assert len(every.solutions) == len(core_every) >= 2
    for sol, core in zip(every.solutions, core_every):
        np.testing.assert_allclose(sol.rest_length, core.rest_length, rtol=1e-12)
        np.testing.assert_allclose(sol.rpy, core.rpy, atol=1e-12)
        assert sol.rpy[2] == pytest.approx(YAW, abs=1e-9)


def test_a_crane_node_path_reports_the_orientation_of_each_waypoint(crane_node, crane):
    from cdpr_workspace.reach.path import PathRequest, check_path

    xs = [3.0, 2.0, 1.0]
    response = crane_node.call(CheckPath, "check_path", CheckPath.Request(
        poses=[pose(x, 8.0, 2.0, _yaw(YAW)) for x in xs], conditions=["tension", "ground"]))
    assert response.success and response.reachable, response.message
    core = check_path(crane, PathRequest(np.c_[xs, [8.0] * 3, [2.0] * 3], np.array([rpy_to_matrix((0, 0, YAW))] * 3),
                                         conditions=("tension", "ground")))
    for k in range(3):
        np.testing.assert_allclose([response.roll[k], response.pitch[k], response.yaw[k]], core.solution(k).rpy,
                                   atol=1e-12)
        np.testing.assert_allclose(response.rest_length[4 * k:4 * k + 4], core.y[k, :, 2], rtol=1e-12)
    assert response.yaw[2] == pytest.approx(YAW, abs=1e-12)
    # A path whose first waypoint has no solution: answered, each orientation absent.
    far = crane_node.call(CheckPath, "check_path", CheckPath.Request(
        poses=[pose(60.0, 8.0, 2.0, _yaw(YAW)), pose(61.0, 8.0, 2.0, _yaw(YAW))]))
    assert far.success and not far.reachable and list(far.waypoint_reachable) == [False, False], far.message
    assert len(far.roll) == 2 and np.isnan(far.roll).all() and np.isnan(far.yaw).all()


def test_a_crane_node_section_carries_each_poses_orientation(crane_node, crane):
    """The node's default orientation is the robot file's (its yaw -0.5 rad):
    the same section as offline, each pose's orientation where it has a
    solution of its own and NaN elsewhere; certify gives the core's certificates,
    and the cells are refused with the reason."""
    response = crane_node.call(ComputeCrossSection, "compute_cross_section",
                               ComputeCrossSection.Request(alpha=0.1, conditions=["tension", "ground"]),
                               timeout=120.0)
    assert response.success, response.message
    assert response.rpy[2] == pytest.approx(YAW)
    core = cross_section(crane, SectionRequest(altitude=2.0, alpha=0.1, start=(3.0, 8.0),
                                               rotation=rpy_to_matrix((0.0, 0.0, YAW)), conditions=("tension", "ground")))
    border = response.border
    np.testing.assert_array_equal(border.x, core.x)
    assert list(border.condition) == list(core.condition)
    got = np.c_[border.roll, border.pitch, border.yaw]
    own = core.own_solution
    assert own.sum() > 50 and np.isnan(got[~own]).all()
    np.testing.assert_array_equal(got[own], core.orientation[own])
    assert response.area == pytest.approx(core.polygons.area, rel=1e-12)
    certified = crane_node.call(ComputeCrossSection, "compute_cross_section",
                                ComputeCrossSection.Request(alpha=0.2, conditions=["tension", "ground"], certify=True),
                                timeout=120.0)
    assert certified.success, certified.message
    request = SectionRequest(altitude=2.0, alpha=0.2, start=(3.0, 8.0), conditions=("tension", "ground"),
                             rotation=rpy_to_matrix((0.0, 0.0, YAW)))
    core = run_section(crane, request, certify=True).certificates
    assert certified.poses_certifiable == core.summary.in_poses > 50
    assert certified.poses_certified == core.summary.in_poses_certified == core.summary.in_poses
    assert list(certified.border.certified) == [c is not None and c.certified for c in core.poses]
    cells = crane_node.call(ComputeCrossSection, "compute_cross_section",
                            ComputeCrossSection.Request(alpha=0.2, certify=True, certify_cells=True))
    assert not cells.success and cells.message.startswith("certify_depth: the certified cells are not available yet")


def test_a_crane_node_streams_setpoints_and_solves_its_fk(crane_node, crane):
    answers, setpoints = _stream(crane_node, [stamped(3.0 - 0.05 * k, 8.0, 2.0, _yaw(YAW)) for k in range(4)])
    assert len(answers) == 4 and all(a.reachable for a in answers)
    assert setpoints[0].name == [f"cable_{i}" for i in range(1, 5)]
    (core,) = solve_ik(crane, [3.0 - 0.05 * 3, 8.0, 2.0], (0.0, 0.0, YAW))
    np.testing.assert_allclose(answers[-1].solution.rpy, core.rpy, atol=1e-7)
    np.testing.assert_allclose(answers[-1].solution.rest_length, core.rest_length, rtol=1e-7)
    fk = crane_node.call(SolveFK, "solve_fk", SolveFK.Request(rest_length=core.rest_length.tolist()))
    assert fk.success, fk.message
    got = fk.solutions[0]
    np.testing.assert_allclose([got.pose.position.x, got.pose.position.y, got.pose.position.z],
                               [2.85, 8.0, 2.0], atol=1e-8)
    np.testing.assert_allclose(got.rpy, core.rpy, atol=1e-8)


@pytest.mark.parametrize("argv", [["ik", "--position", "3", "8", "2", "--rpy", "0", "0", str(YAW)],
                                  ["section", "--alpha", "0.1", "--conditions", "tension,ground"]])
def test_call_on_a_crane_prints_the_offline_json(crane_node, argv):
    """``call`` to the crane's node prints what the offline command on its robot
    file prints (the section with the file's orientation on both sides), with
    each pose's and solution's rpy."""
    from test.ros.test_node import _differences
    from test.support.processes import cli_json

    code, online, err = cli_json("call", *argv, "--node", f"/{crane_node.name}")
    assert code == 0, err
    code, offline, err = cli_json(*argv, "--robot", str(CRANE))
    assert code == 0, err
    differences = _differences(online, offline)
    assert not differences, "\n".join(differences[:40])
    rpys = [s["rpy"] for s in offline.get("solutions", [])] + [p["rpy"] for p in offline.get("points", [])
                                                                if "rpy" in p]
    assert len(rpys) >= 1 and all(r[2] == pytest.approx(YAW, abs=1e-9) for r in rpys)
