"""Hostile input III through the node (issue 30): a goal cannot make the node
a Dask client of a cluster the operator did not list, sizes are refused before
conversion, echoes and parameters are bounded, drops and orphaned goals are
counted on /diagnostics, and `call` refuses a name two servers answer to."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from test.support.ros_fixtures import Running

from geometry_msgs.msg import Pose, PoseStamped  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from cdpr_workspace.ros.qos import CLIENT_QOS, action_services  # noqa: E402
from cdpr_workspace_msgs.action import ComputeAtlas  # noqa: E402
from cdpr_workspace_msgs.srv import CheckPath, CheckPose  # noqa: E402

CLI = [sys.executable, "-m", "cdpr_workspace.cli"]


@pytest.fixture(scope="module")
def running():
    r = Running({"default_alpha": 0.05, "atlas_max_workers": 1}, name="cdpr_hostile")
    yield r
    r.stop()


def atlas_result(running, goal, timeout=60.0):
    client = ActionClient(running.client_node, ComputeAtlas, f"/{running.name}/compute_atlas",
                          **action_services(CLIENT_QOS))
    try:
        assert client.wait_for_server(timeout_sec=10.0)
        sent = client.send_goal_async(goal)
        assert running.wait_for(sent.done, 10.0) and sent.result().accepted
        result = sent.result().get_result_async()
        assert running.wait_for(result.done, timeout)
        return result.result().result
    finally:
        client.destroy()


def test_an_atlas_goal_cannot_name_a_scheduler(running):
    """The code-execution case: refused by default, the allowlist named, nothing contacted."""
    from test.support.network import Listener

    listener = Listener()
    try:
        goal = ComputeAtlas.Goal(z_min=2.0, z_max=2.0, dz=0.5, alpha=0.1, scheduler=f"tcp://127.0.0.1:{listener.port}")
        result = atlas_result(running, goal)
        assert not result.success
        assert "is not in parameter atlas_schedulers" in result.message and "'empty'" in result.message
        time.sleep(0.3)
        assert listener.connections == 0
    finally:
        listener.close()


def test_an_atlas_goal_cannot_start_more_workers_than_allowed(running):
    result = atlas_result(running, ComputeAtlas.Goal(z_min=2.0, z_max=2.0, dz=0.5, alpha=0.1, workers=6))
    assert not result.success and "workers: got 6, expected 0 (serial) to 1 processes" in result.message


def test_a_huge_atlas_range_is_refused_at_once(running):
    t0 = time.monotonic()
    result = atlas_result(running, ComputeAtlas.Goal(z_min=1.0, z_max=1e6, dz=1e-3, alpha=0.1), timeout=20.0)
    assert not result.success and "levels, expected at most 2000" in result.message
    assert time.monotonic() - t0 < 10.0


def test_a_path_over_the_waypoint_limit_is_refused_before_conversion(running):
    from cdpr_workspace.reach.path import MAX_WAYPOINTS

    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z, pose.orientation.w = 3.0, 8.0, 2.0, 1.0
    request = CheckPath.Request(poses=[pose] * (MAX_WAYPOINTS + 1))
    t0 = time.monotonic()
    response = running.call(CheckPath, "check_path", request, timeout=60.0)
    assert not response.success and f"poses: got {MAX_WAYPOINTS + 1} waypoints" in response.message
    assert time.monotonic() - t0 < 30.0  # serialisation of 100 001 poses both ways included


def test_a_huge_condition_name_is_not_echoed(running):
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z, pose.orientation.w = 3.0, 8.0, 2.0, 1.0
    response = running.call(CheckPose, "check_pose", CheckPose.Request(pose=pose, conditions=["x" * 2_000_000]))
    assert response.condition == "invalid_request" and "unknown condition" in response.message
    assert len(response.message) < 400


@pytest.mark.parametrize("name, value, needle", [
    ("default_alpha", 1e-9, "default_alpha: got 1e-09, expected a grid step from 1e-05 to 100 m"),
    ("default_alpha", 5e-324, "default_alpha: got 5e-324"),
    ("default_alpha", 1e300, "default_alpha: got 1e+300"),
    ("frame_id", "w" * 1_000_000, "frame_id: got 'wwww"),
    ("frame_id", "world\nmap", "frame_id: got 'world\\nmap'"),
])
def test_parameters_out_of_range_are_refused(running, name, value, needle):
    results = running.node.set_parameters([Parameter(name, value=value)])
    assert not results[0].successful and needle in results[0].reason and len(results[0].reason) < 400
    assert running.node.settings.frame_id == "world" and running.node.settings.default_alpha == 0.05


def test_a_query_in_another_frame_is_invalid(running):
    from cdpr_workspace.ros.stream import STREAM_QOS
    from cdpr_workspace_msgs.msg import Reachability

    answers = []
    sub = running.client_node.create_subscription(Reachability, f"/{running.name}/reachability", answers.append,
                                                  STREAM_QOS)
    pub = running.client_node.create_publisher(PoseStamped, f"/{running.name}/query", STREAM_QOS)
    try:
        assert running.wait_for(lambda: pub.get_subscription_count() > 0 and sub.get_publisher_count() > 0, 10.0)
        for frame in ("map", "world", ""):
            q = PoseStamped()
            q.header.frame_id = frame
            q.pose.position.x, q.pose.position.y, q.pose.position.z, q.pose.orientation.w = 3.0, 8.0, 2.0, 1.0
            pub.publish(q)
        assert running.wait_for(lambda: len(answers) >= 3, 20.0)
        assert answers[0].condition == "invalid_query" and "query.header.frame_id: got 'map'" in answers[0].message
        assert answers[1].reachable and answers[2].reachable
    finally:
        running.client_node.destroy_subscription(sub)
        running.client_node.destroy_publisher(pub)


def test_queries_dropped_by_the_stream_queue_are_counted(running):
    """A burst of 600 queries at once: the keep-last-100 queue overwrites some
    while the node answers; every query is either answered or counted dropped,
    and /diagnostics shows the count."""
    from cdpr_workspace.ros.diagnostics import status_of
    from cdpr_workspace.ros.stream import STREAM_QOS

    pub = running.client_node.create_publisher(PoseStamped, f"/{running.name}/query", STREAM_QOS)
    try:
        assert running.wait_for(lambda: pub.get_subscription_count() > 0, 10.0)
        # Queries until one is answered: the node's reader has then matched this
        # publisher and knows its sequence numbers (what is published before the
        # reader's side of the match is not delivered, and a gap before the
        # first query seen cannot be told from a late join: neither is counted).
        counts = running.node.counters()
        first = PoseStamped()
        first.pose.position.x, first.pose.position.y, first.pose.position.z = 3.0, 8.0, 2.0
        first.pose.orientation.w = 1.0
        for _ in range(40):
            pub.publish(first)
            if running.wait_for(lambda: running.node.counters()["served"] > counts["served"], 0.25):
                break
        assert running.wait_for(lambda: running.node.counters()["served"] > counts["served"], 5.0)
        running.wait_for(lambda: False, 0.5)  # the answers to the repeated first queries
        counts = running.node.counters()
        for k in range(600):
            q = PoseStamped()
            q.pose.position.x, q.pose.position.y, q.pose.position.z = 3.0 - 1e-4 * (k % 50), 8.0, 2.0
            q.pose.orientation.w = 1.0
            pub.publish(q)

        def accounted() -> int:
            now = running.node.counters()
            return (now["served"] - counts["served"]) + (now["stream_dropped"] - counts["stream_dropped"])

        assert running.wait_for(lambda: accounted() >= 600, 30.0), accounted()
        running.wait_for(lambda: False, 0.5)
        now = running.node.counters()
        dropped = now["stream_dropped"] - counts["stream_dropped"]
        assert accounted() == 600 and dropped > 0, (accounted(), dropped)
        values = {v.key: v.value for v in status_of(running.node).values}
        assert int(values["stream_queries_dropped"]) == now["stream_dropped"]
    finally:
        running.client_node.destroy_publisher(pub)


def test_call_refuses_a_name_two_servers_answer_to():
    """Two nodes of one name: a `call` that sees both refuses, in one line.

    A fresh process does not always discover every participant of the domain
    within the call's look (Fast DDS's initial announcements reach a few of
    them; the others answer at their next periodic announcement, 2-3 s later
    on this machine), so each try is a fresh `call` and one of three must see
    both; a call that sees one server answers normally (exit code 0)."""
    first = Running({"default_alpha": 0.05}, name="cdpr_twin")
    second = Running({"default_alpha": 0.05}, name="cdpr_twin")
    try:
        # Both servers on the graph before the call starts looking.
        assert first.wait_for(lambda: first.client_node.count_services("/cdpr_twin/solve_ik") == 2, 20.0)
        for _ in range(3):
            done = subprocess.run([*CLI, "call", "ik", "--node", "/cdpr_twin", "--position", "3", "8", "2"],
                                  capture_output=True, text=True, timeout=120)
            assert done.returncode in (0, 2), done.stdout + done.stderr
            if done.returncode == 2:
                break
        assert done.returncode == 2, done.stdout + done.stderr
        assert "2 servers answer to /cdpr_twin/solve_ik" in done.stderr and done.stderr.count("\n") == 1
    finally:
        second.stop()
        first.stop()


def test_call_refuses_control_characters_in_conditions():
    done = subprocess.run([*CLI, "call", "check", "--position", "3", "8", "2", "--conditions", "tension\x01ground"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "control character" in done.stderr


def test_goals_of_a_killed_client_are_canceled():
    """A client killed with a long cross-section in flight (its certification
    alone takes minutes): the node cancels it once no client of the action is
    left, and counts it on /diagnostics."""
    r = Running({"default_alpha": 0.05}, name="cdpr_orphans")
    try:
        # Certified cells at depth 8: minutes of work once the border is done.
        client = subprocess.Popen([*CLI, "call", "section", "--node", "/cdpr_orphans", "--alpha", "0.01",
                                   "--certify", "--certify-depth", "8", "--timeout", "300"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        assert r.wait_for(lambda: r.node.long_work.in_flight > 0, 60.0), "the goal never started"
        time.sleep(2.0)  # into the certification
        os.killpg(client.pid, signal.SIGKILL)
        client.wait(10)
        # The graph forgets a killed client when its DDS lease ends (20 s with
        # Fast DDS's defaults); the watch looks every second.
        assert r.wait_for(lambda: r.node.long_work.in_flight == 0, 45.0)
        assert r.node.counters()["orphaned"] == 1
    finally:
        r.stop()


def test_the_service_certification_keeps_the_time_budget(running):
    """The issue's case: certify_cells at depth 8 with time_budget 2 gave no
    answer in 120 s; now the answer comes within the budget's order, truncated."""
    from cdpr_workspace_msgs.srv import ComputeCrossSection

    request = ComputeCrossSection.Request(alpha=0.05, certify=True, certify_cells=True, certify_depth=8,
                                          time_budget=2.0, conditions=["tension", "ground"])
    t0 = time.monotonic()
    response = running.call(ComputeCrossSection, "compute_cross_section", request, timeout=120.0)
    elapsed = time.monotonic() - t0
    assert response.success and response.truncated, response.message
    assert "certification" in response.truncated_reason and "time budget" in response.truncated_reason
    assert elapsed < 15.0, elapsed
