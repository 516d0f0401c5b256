"""The ROS node in-process: services, latched border, markers, bags, concurrency.

ROS traffic stays on loopback in this run's own domain (conftest.py).
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from test.support.processes import cli_json
from test.support.ros_fixtures import Running, pose, rclpy

from geometry_msgs.msg import Quaternion  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import PointCloud2  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from cdpr_workspace import solve_ik  # noqa: E402
from cdpr_workspace.reach.pose_check import check_pose  # noqa: E402
from cdpr_workspace.section.border import SectionRequest, cross_section  # noqa: E402
from cdpr_workspace.ros.convert import CONDITION_CODES, cloud_to_array  # noqa: E402
from cdpr_workspace_msgs.srv import CheckPose, ComputeCrossSection, SolveIK  # noqa: E402


@pytest.fixture(scope="module")
def running(tmp_path_factory):
    bags = tmp_path_factory.mktemp("bags")
    r = Running({"default_alpha": 0.05}, record_directory=str(bags))
    yield r
    r.stop()


def section_request(alpha=0.05, conditions=("tension", "ground")):
    req = ComputeCrossSection.Request()
    req.alpha = alpha
    req.conditions = list(conditions)
    return req


def test_solve_ik_matches_the_core(running, robot):
    response = running.call(SolveIK, "solve_ik", SolveIK.Request(pose=pose(3.0, 8.0, 2.0)))
    assert response.success and response.robot == "MARIONET-CRANE" and len(response.solutions) == 1
    core = solve_ik(robot, [3.0, 8.0, 2.0])[0]
    np.testing.assert_allclose(response.solutions[0].rest_length, core.rest_length, rtol=1e-12)
    np.testing.assert_allclose(response.solutions[0].tension_at_winch, core.tension_at_winch, rtol=1e-12)


def test_solve_ik_all_solutions_flags_long_branches(running):
    response = running.call(SolveIK, "solve_ik", SolveIK.Request(pose=pose(3.0, 8.0, 2.0), all_solutions=True))
    assert len(response.solutions) >= 2 and len(response.flags) == len(response.solutions)
    assert any("below_ground" in f for f in response.flags)


@pytest.mark.parametrize(
    "request_pose,needle",
    [
        (pose(3.0, 8.0, math.nan), "pose.position.z"),
        (pose(3.0, 8.0, 2.0, (0.0, 0.0, 0.0, 0.0)), "pose.orientation: quaternion norm"),
        (pose(3.0, 8.0, math.inf), "pose.position.z"),
    ],
)
def test_solve_ik_refuses_bad_poses(running, request_pose, needle):
    response = running.call(SolveIK, "solve_ik", SolveIK.Request(pose=request_pose))
    assert not response.success and needle in response.message


def test_check_pose(running, robot):
    inside = running.call(CheckPose, "check_pose", CheckPose.Request(pose=pose(3.0, 8.0, 2.0)))
    assert inside.reachable and inside.condition == "none" and min(inside.solution.fx) > 0
    ground = running.call(CheckPose, "check_pose", CheckPose.Request(pose=pose(1.0, 7.9, 2.0)))
    assert not ground.reachable and ground.condition == "ground" and min(ground.solution.lowest_point_z) < 0
    # Without the ground condition the same pose is reachable.
    free = running.call(CheckPose, "check_pose", CheckPose.Request(pose=pose(1.0, 7.9, 2.0), conditions=["tension"]))
    assert free.reachable
    far = running.call(CheckPose, "check_pose", CheckPose.Request(pose=pose(40.0, 40.0, 2.0)))
    assert not far.reachable and far.condition == "no_solution"
    bad = running.call(CheckPose, "check_pose", CheckPose.Request(pose=pose(3.0, 8.0, 2.0), conditions=["wind"]))
    assert bad.condition == "invalid_request" and "unknown condition 'wind'" in bad.message
    # The interference margin: NaN unless asked for; then the core's pair and margin.
    assert math.isnan(inside.cable_clearance) and len(inside.clearance_cables) == 0
    apart = running.call(CheckPose, "check_pose", CheckPose.Request(pose=pose(3.0, 8.0, 2.0),
                                                                    conditions=["interference"]))
    core = check_pose(robot, (3.0, 8.0, 2.0), None, ["interference"]).cable_clearance
    assert apart.reachable and list(apart.clearance_cables) == core["cables"] == [1, 2]
    assert apart.cable_clearance == core["margin"] and core["margin"] > 0
    assert math.isnan(apart.smallest_stiffness)
    held = running.call(CheckPose, "check_pose", CheckPose.Request(pose=pose(3.0, 8.0, 2.0), conditions=["stability"]))
    core = check_pose(robot, (3.0, 8.0, 2.0), None, ["stability"]).stability
    assert held.reachable and held.smallest_stiffness == core["smallest_eigenvalue"] > 0


def test_cross_section_matches_the_core_and_is_latched(running, robot):
    response = running.call(ComputeCrossSection, "compute_cross_section", section_request(0.05))
    assert response.success, response.message
    assert response.applied_conditions == ["singular", "no_solution", "tension", "ground"]
    core = cross_section(robot, SectionRequest(altitude=2.0, alpha=0.05, start=(3.0, 8.0),
                                               conditions=("tension", "ground")))
    border = response.border
    assert len(border.x) == len(border.y) == len(border.inside) == len(core.x)
    np.testing.assert_array_equal(border.x, core.x)
    np.testing.assert_array_equal(border.y, core.y)
    assert list(border.inside) == list(core.inside)
    assert list(border.condition) == list(core.condition)
    assert list(border.violated) == [",".join(v) for v in core.violated]
    # Six cables: the orientation is the request's; no certificates were asked.
    assert not (border.roll or border.pitch or border.yaw or border.certified or border.certificate_h)
    np.testing.assert_allclose(response.max_rest_length, core.max_rest_length)

    # A subscriber that arrives after the publication still gets the cloud.
    received = []
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    sub = running.client_node.create_subscription(PointCloud2, "/cdpr_workspace/border", received.append, qos)
    markers = []
    sub_m = running.client_node.create_subscription(MarkerArray, "/cdpr_workspace/border_markers", markers.append, qos)
    try:
        assert running.wait_for(lambda: received and markers, timeout=10.0), "no latched cloud received"
    finally:
        running.client_node.destroy_subscription(sub)
        running.client_node.destroy_subscription(sub_m)
    cloud = received[-1]
    assert cloud.header.frame_id == "world" and cloud.width == len(border.x)
    points = cloud_to_array(cloud)
    np.testing.assert_allclose(points["x"], core.x, atol=1e-6)  # float32
    np.testing.assert_allclose(points["z"], 2.0)
    assert list(points["status"]) == [int(i) for i in core.inside]
    assert list(points["condition"]) == [CONDITION_CODES[c] for c in core.condition]
    namespaces = {m.ns for m in markers[-1].markers[1:]}
    assert {"in", "ground"} <= namespaces


@pytest.mark.parametrize(
    "changes,needle",
    [
        (dict(alpha=-0.1), "alpha: got -0.1"),
        (dict(conditions=["wind"]), "unknown condition 'wind'"),
        (dict(use_robot_start=False, start_x=40.0, start_y=40.0), "start: (40.0, 40.0) lies outside"),
        (dict(use_robot_altitude=False, altitude=math.inf), "altitude"),
        # A value the robot-section flags would override is refused, never ignored.
        (dict(altitude=3.0), "altitude: got 3.0 m while use_robot_altitude is true"),
        (dict(start_x=1.0), "start_x: got 1.0 m while use_robot_start is true"),
        (dict(orientation=Quaternion(z=0.1, w=0.995)), "orientation: got (0.0, 0.0, 0.1, 0.995) while "
         "use_robot_orientation is true (the robot file's rpy [0.0, 0.0, 0.0] rad would be used)"),
        (dict(use_robot_orientation=False, orientation=Quaternion(w=0.0)), "orientation"),
        (dict(alpha=1e-5), "alpha: 1e-05 m over the region"),
        (dict(max_tension=-3.0), "max_tension"),
    ],
)
def test_cross_section_refusals_name_the_field(running, changes, needle):
    req = section_request()
    for k, v in changes.items():
        setattr(req, k, v)
    response = running.call(ComputeCrossSection, "compute_cross_section", req)
    assert not response.success and needle in response.message
    # The node is still answering.
    assert running.call(SolveIK, "solve_ik", SolveIK.Request(pose=pose(3.0, 8.0, 2.0))).success


def test_ik_is_answered_while_a_section_computes(running):
    slow = section_request(alpha=0.01, conditions=())  # case 1 at 1 cm: about a second
    section_client = running.client(ComputeCrossSection, "compute_cross_section")
    section_future = section_client.call_async(slow)
    time.sleep(0.05)
    ik_client = running.client(SolveIK, "solve_ik")
    latencies = []
    for _ in range(5):
        t0 = time.perf_counter()
        future = ik_client.call_async(SolveIK.Request(pose=pose(3.0, 8.0, 2.0)))
        running.client_executor.spin_until_future_complete(future, timeout_sec=30)
        latencies.append(time.perf_counter() - t0)
        assert future.done() and future.result().success
    section_was_running = not section_future.done()
    running.client_executor.spin_until_future_complete(section_future, timeout_sec=60)
    assert section_future.result().success
    assert section_was_running, "the section finished before the IK calls: nothing was tested"
    assert max(latencies) < 0.5 * section_future.result().seconds


def test_bag_holds_every_published_cloud(running, robot):
    before = running.node.bag.message_count
    for alpha in (0.1, 0.05):
        assert running.call(ComputeCrossSection, "compute_cross_section", section_request(alpha)).success
    assert running.node.bag.message_count == before + 4  # cloud + markers each


def test_cross_section_polygons_in_response_and_markers(running, robot):
    response = running.call(ComputeCrossSection, "compute_cross_section", section_request(0.05))
    core = cross_section(robot, SectionRequest(altitude=2.0, alpha=0.05, start=(3.0, 8.0),
                                               conditions=("tension", "ground")))
    assert response.area == pytest.approx(core.polygons.area, rel=1e-12)
    assert [p.condition for p in response.polylines] == [p.condition for p in core.polygons.polylines]
    np.testing.assert_allclose(response.polylines[0].x, core.polygons.polylines[0].vertices[:, 0])
    assert response.polygon_tolerance_used == 1e-3
    none = section_request(0.1)
    none.polygons = False
    assert running.call(ComputeCrossSection, "compute_cross_section", none).polylines == []


def test_eight_clients_answered_while_a_section_runs(running):
    from test.support.ros_fixtures import ClientThread

    def requests(k):
        for j in range(6):
            x = 2.5 + 0.05 * ((k + j) % 5)
            if j % 2:
                yield SolveIK, "solve_ik", SolveIK.Request(pose=pose(x, 8.0, 2.0))
            else:
                yield CheckPose, "check_pose", CheckPose.Request(pose=pose(x, 8.0, 2.0))

    section_client = running.client(ComputeCrossSection, "compute_cross_section")
    section_future = section_client.call_async(section_request(alpha=0.01, conditions=()))
    time.sleep(0.05)
    threads = [ClientThread(f"load_client_{k}", requests(k)) for k in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    during = not section_future.done()
    running.client_executor.spin_until_future_complete(section_future, timeout_sec=120)
    assert section_future.result().success
    for t in threads:
        assert t.error is None, t.error
        assert len(t.results) == 6
        for service, _, response in t.results:
            assert response.success if service == "solve_ik" else response.reachable
    assert during or max(lat for t in threads for _, lat, _ in t.results) < section_future.result().seconds


def test_a_client_keeps_its_answer_while_other_clients_are_answered(running):
    """Calls lost under many clients (reliability item 6): every response of a
    service reaches every client of it, so a client that is slow to take its
    own answer sees other clients' answers pile up in its response history.
    With rclpy's default (depth 10) its own is pushed out and the call is
    never answered; with CLIENT_QOS (KEEP_ALL) it is kept."""
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from cdpr_workspace.ros.qos import CLIENT_QOS
    from test.support.ros_fixtures import SETTLE, spin_until_done

    name = f"/{running.name}/check_pose"
    request = CheckPose.Request(pose=pose(3.0, 8.0, 2.0))
    keeps = running.client_node.create_client(CheckPose, name, qos_profile=CLIENT_QOS)
    default = running.client_node.create_client(CheckPose, name)  # rclpy's default: KEEP_LAST 10
    context = Context()
    rclpy.init(context=context)
    other_node = Node("other_client", context=context)
    other_executor = SingleThreadedExecutor(context=context)
    other_executor.add_node(other_node)
    other = other_node.create_client(CheckPose, name, qos_profile=CLIENT_QOS)
    try:
        for client in (keeps, default, other):
            assert client.wait_for_service(timeout_sec=10.0)
        time.sleep(SETTLE)
        kept_future, default_future = keeps.call_async(request), default.call_async(request)
        # Neither of the two is taken while another client makes 30 calls.
        for _ in range(30):
            future = other.call_async(request)
            spin_until_done(other_executor, future, 10.0)
            assert future.done() and future.result().reachable
        spin_until_done(running.client_executor, kept_future, 10.0)
        assert kept_future.done() and kept_future.result().reachable
        for _ in range(20):
            running.client_executor.spin_once(timeout_sec=0.05)
        assert not default_future.done(), "the default depth kept its answer: the loss mechanism is not the one documented"
    finally:
        for client in (keeps, default):
            running.client_node.destroy_client(client)
        other_node.destroy_client(other)
        other_executor.shutdown()
        other_node.destroy_node()
        rclpy.shutdown(context=context)

def test_cross_section_certify_matches_the_core(running, robot):
    from cdpr_workspace.certify.poses import certify
    from cdpr_workspace.model.pose import rpy_to_matrix

    req = section_request(alpha=0.1)
    req.certify = True
    response = running.call(ComputeCrossSection, "compute_cross_section", req)
    border = response.border
    assert response.success and response.poses_certifiable == sum(border.inside)
    assert len(border.certified) == len(border.certificate_h) == len(border.certificate_r1) == len(border.x)
    assert not border.stability_margin_low and not border.stability_margin_high  # stability not asked
    assert response.poses_certified > 0.8 * response.poses_certifiable
    core = cross_section(robot, SectionRequest(altitude=2.0, alpha=0.1, start=(3.0, 8.0),
                                               conditions=("tension", "ground")))
    checked = 0
    for k, inside in enumerate(border.inside):
        if not inside:
            assert not border.certified[k] and math.isnan(border.certificate_h[k])
            continue
        assert border.certified[k] == (border.certificate_h[k] <= 0.5)
        if checked < 5 and core.own_solution[k]:
            c = certify(robot, (core.x[k], core.y[k], 2.0), rpy_to_matrix(core.rpy), core.solutions[k])
            assert c.certified == border.certified[k] and c.h == pytest.approx(border.certificate_h[k], rel=1e-9)
            assert c.r0 == pytest.approx(border.certificate_r0[k], rel=1e-9)
            checked += 1
    assert checked == 5


def test_cross_section_certify_with_stability_bounds_the_margins_as_the_core(running, robot):
    """With the stability condition the border carries each certified pose's
    margin bounds, equal to the core's at five poses, NaN at the others; on
    MARIONET-CRANE, which hangs stably over case 3, most are certified stable."""
    from cdpr_workspace.certify.poses import certify
    from cdpr_workspace.certify.stiffness import stability_bounds
    from cdpr_workspace.model.pose import rpy_to_matrix

    conditions = ("tension", "ground", "stability")
    req = section_request(alpha=0.2, conditions=conditions)
    req.certify = True
    response = running.call(ComputeCrossSection, "compute_cross_section", req)
    border = response.border
    low, high = border.stability_margin_low, border.stability_margin_high
    assert response.success and len(low) == len(high) == len(border.x)
    core = cross_section(robot, SectionRequest(altitude=2.0, alpha=0.2, start=(3.0, 8.0), conditions=conditions))
    checked = 0
    for k in range(len(border.x)):
        if not border.certified[k]:
            assert math.isnan(low[k]) and math.isnan(high[k])
            continue
        assert low[k] <= high[k]
        if checked < 5 and core.own_solution[k]:
            position = (core.x[k], core.y[k], 2.0)
            rotation = rpy_to_matrix(core.rpy)
            c = certify(robot, position, rotation, core.solutions[k])
            expected = stability_bounds(robot, position, rotation, core.solutions[k], c)
            assert (low[k], high[k]) == pytest.approx(expected, rel=1e-9)
            checked += 1
    assert checked == 5
    assert sum(h < 0.0 for h in high if not math.isnan(h)) > 0.8 * response.poses_certified > 0


def test_cross_section_certified_cells_match_the_core(running, robot):
    """certify_cells through the service gives the core's areas and counts."""
    from cdpr_workspace.certify.cells import certify_section_cells

    req = section_request(alpha=0.2)
    req.certify, req.certify_cells, req.certify_depth = True, True, 1
    response = running.call(ComputeCrossSection, "compute_cross_section", req, timeout=120.0)
    assert response.success, response.message
    core = cross_section(robot, SectionRequest(altitude=2.0, alpha=0.2, start=(3.0, 8.0),
                                               conditions=("tension", "ground")))
    s = certify_section_cells(robot, core, depth=1).summary.as_dict()
    assert response.cells_tested == s["cells_tested"] > 0
    for key in ("certified_area", "undecided_area", "certified_out_area"):
        assert getattr(response, key) == pytest.approx(s[key], abs=1e-12), key
    assert (response.steps, response.steps_certified) == (s["steps"], s["steps_certified"])
    assert response.certified_area + response.undecided_area + response.certified_out_area >= response.area


def _differences(online, offline, where="$"):
    """Where two JSON values differ: keys, lengths, types, numbers beyond 1e-9
    relative (timings, keys ending in "seconds", only by type)."""
    if isinstance(offline, dict):
        if not isinstance(online, dict):
            return [f"{where}: {type(online).__name__}, offline a dict"]
        out = [f"{where}: keys only online {sorted(online.keys() - offline.keys())}, only offline "
               f"{sorted(offline.keys() - online.keys())}"] if online.keys() != offline.keys() else []
        for key in online.keys() & offline.keys():
            if key.endswith("seconds"):
                if type(online[key]) is not type(offline[key]):
                    out.append(f"{where}.{key}: {online[key]!r} vs {offline[key]!r}")
                continue
            out += _differences(online[key], offline[key], f"{where}.{key}")
        return out
    if isinstance(offline, list):
        if not isinstance(online, list) or len(online) != len(offline):
            return [f"{where}: {online!r:.80} vs {offline!r:.80}"]
        return [d for k, (a, b) in enumerate(zip(online, offline)) for d in _differences(a, b, f"{where}[{k}]")]
    if isinstance(offline, float) and isinstance(online, (int, float)) and not isinstance(online, bool):
        return [] if online == pytest.approx(offline, rel=1e-9, abs=1e-9) else [f"{where}: {online!r} vs {offline!r}"]
    return [] if online == offline and type(online) is type(offline) else [f"{where}: {online!r} vs {offline!r}"]


CALLED = {
    "ik": ["ik", "--position", "3", "8", "2"],
    "ik-none": ["ik", "--position", "3.2", "7.5", "2.5", "--rpy", "0.1", "-0.05", "0.3"],
    "check": ["check", "--position", "1.0", "7.9", "2", "--conditions", "ground"],
    "check-in": ["check", "--position", "3", "8", "2", "--conditions", "tension,ground"],
    "check-interference": ["check", "--position", "3", "8", "2", "--conditions", "tension,interference,stability"],
    "fk": ["fk", "--rest-length", "11.9103", "15.5888", "12.3916", "13.8991", "11.8943", "9.2452"],
    "section": ["section", "--alpha", "0.1", "--conditions", "ground"],
    "section-points": ["section", "--alpha", "0.1", "--conditions", "tension,ground", "--polygon-tolerance", "0",
                       "--max-tension", "3000"],
    "section-certify": ["section", "--alpha", "0.2", "--conditions", "ground", "--certify", "--certify-depth", "0"],
    "section-cells": ["section", "--alpha", "0.2", "--conditions", "tension,ground", "--certify",
                      "--certify-depth", "1"],
    "section-cells-interference": ["section", "--alpha", "0.2", "--conditions", "tension,ground,interference",
                                   "--certify", "--certify-depth", "1"],
}


@pytest.mark.parametrize("name", [*CALLED, "path"])
def test_call_prints_the_offline_json(running, tmp_path, name):
    """``call KIND`` prints what the offline command prints, key for key and value
    for value (timings aside): the node and the command line share the core."""
    argv = CALLED.get(name)
    if argv is None:
        waypoints = tmp_path / "path.csv"
        waypoints.write_text("x,y,z,roll,pitch,yaw\n3,8,2,0,0,0\n2,8,2,0,0,0.02\n0.5,8,2,0,0,0.02\n")
        argv = ["path", "--file", str(waypoints), "--conditions", "tension,ground,interference", "--min-tension", "5"]
    # section-points by the service (--quiet), the other sections by the action.
    code, online, err = cli_json("call", *argv, *(["--quiet"] if name == "section-points" else []))
    assert code == 0, err
    code, offline, err_offline = cli_json(*argv)
    assert code == 0, err_offline
    differences = _differences(online, offline)
    assert not differences, "\n".join(differences[:40])
    if name == "ik-none":  # an empty answer says so on both sides
        assert online["solutions"] == [] and "no IK solution" in err and "no IK solution" in err_offline


def test_the_escape_bound_of_a_request(running):
    """escape_bound in a request: inf computes without the bound (kilometres of
    cable in), 0 keeps the robot file's, 0.5 is refused naming the field."""
    results = {}
    for bound in (0.0, math.inf, 0.5):
        req = section_request(alpha=0.1, conditions=("tension",))
        req.escape_bound = bound
        results[bound] = running.call(ComputeCrossSection, "compute_cross_section", req, timeout=120.0)
    assert results[0.0].success and max(results[0.0].max_rest_length) < 200.0
    assert results[math.inf].success and max(results[math.inf].max_rest_length) > 1000.0
    assert not results[0.5].success and "escape_bound: got 0.5, expected a number above 1" in results[0.5].message


def test_call_fk_refuses_negative_rest_lengths(running):
    code, online, err = cli_json("call", "fk", "--rest-length", "1", "2", "3", "4", "5", "-6")
    assert code == 2 and "rest_length" in err


def test_call_refused_request_exits_2(running):
    code, out, err = cli_json("call", "section", "--alpha", "-1")
    assert code == 2 and out is None
    assert "the node refused the request: alpha: got -1.0" in err and "Traceback" not in err


def test_check_pose_does_not_depend_on_other_requests(running):
    """The same request gets the same answer whatever was asked before, by anyone:
    (0.99, 11.299, 2) was reachable when asked fresh and 'ground' (a 1104 m slack
    branch) right after a check at (0.89, 11.473, 2), when answers were seeded by
    the previous one."""
    target, before = pose(0.99, 11.299, 2.0), pose(0.89, 11.473, 2.0)

    def check(p):
        return running.call(CheckPose, "check_pose", CheckPose.Request(pose=p, conditions=["ground"]))

    fresh = check(target)
    answers = []
    for _ in range(2):
        check(before)
        answers.append(check(target))
    for a in answers:
        assert (a.reachable, a.condition) == (fresh.reachable, fresh.condition)
        np.testing.assert_array_equal(a.solution.rest_length, fresh.solution.rest_length)
    # The seed grid leads to the solution solve_ik finds (a different Newton path: the same to 1e-8).
    core = solve_ik(running.node.settings.robot, [0.99, 11.299, 2.0])[0]
    np.testing.assert_allclose(fresh.solution.rest_length, core.rest_length, rtol=1e-8)


def test_check_pose_follows_an_explicit_seed(running, robot):
    """A controller passes its current solution: Newton starts there."""
    start = solve_ik(robot, [3.0, 8.0, 2.0])[0]
    req = CheckPose.Request(pose=pose(3.05, 8.0, 2.0), use_seed=True)
    req.seed.fx, req.seed.fz, req.seed.rest_length = start.fx.tolist(), start.fz.tolist(), start.rest_length.tolist()
    seeded = running.call(CheckPose, "check_pose", req)
    fresh = running.call(CheckPose, "check_pose", CheckPose.Request(pose=pose(3.05, 8.0, 2.0)))
    assert seeded.reachable and 0 < seeded.solution.iterations <= 6  # Newton from the seed, 5 cm away
    np.testing.assert_allclose(seeded.solution.rest_length, fresh.solution.rest_length, rtol=1e-9)
    req.seed.fx = [-1.0] * 6
    bad = running.call(CheckPose, "check_pose", req)
    assert bad.condition == "invalid_request" and "seed: fx and rest_length must be positive" in bad.message


def test_check_pose_names_the_obstacle_a_cable_goes_through(tmp_path):
    """A node serving MARIONET-CRANE with a mast across its section: at (3.4,
    7.3, 2) m cable 6 goes through the mast, and CheckPose says so (the cable,
    the obstacle's name, the core's margin); at (3, 8, 2) the nearest is still
    the pair (1, 2), and clearance_obstacle is empty."""
    from cdpr_workspace.model.robot import load_robot, share_file

    robot_file = tmp_path / "marionet_with_mast.yaml"
    mast = "\nobstacles:\n  - name: mast\n    cylinder: {center: [190, 800], radius: 25, z: [0, 260]}\n"
    robot_file.write_text(share_file("config", "marionet_crane.yaml").read_text() + mast)
    core_robot = load_robot(robot_file)
    r = Running({"compute_on_start": False, "robot_file": str(robot_file)}, name="cdpr_mast")
    try:
        hit = r.call(CheckPose, "check_pose", CheckPose.Request(pose=pose(3.4, 7.3, 2.0),
                                                                conditions=["tension", "interference"]))
        core = check_pose(core_robot, (3.4, 7.3, 2.0), None, ["tension", "interference"]).cable_clearance
        assert not hit.reachable and hit.condition == "interference" and "obstacle 'mast'" in hit.message
        assert hit.clearance_obstacle == core["obstacle"] == "mast"
        assert list(hit.clearance_cables) == core["cables"] and len(core["cables"]) == 1
        assert hit.cable_clearance == pytest.approx(core["margin"], abs=1e-9) and core["margin"] < 0  # (its seed table)
        apart = r.call(CheckPose, "check_pose", CheckPose.Request(pose=pose(3.0, 8.0, 2.0),
                                                                  conditions=["interference"]))
        assert apart.reachable and list(apart.clearance_cables) == [1, 2] and apart.clearance_obstacle == ""
    finally:
        r.stop()
