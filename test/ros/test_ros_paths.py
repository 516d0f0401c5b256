"""~/check_path, ~/solve_fk and the streaming ~/query -> ~/reachability,
~/cable_setpoints, compared with the core; bad queries never kill the stream."""

from __future__ import annotations

import math

import numpy as np
import pytest

from test.support.ros_fixtures import Running

from geometry_msgs.msg import Pose, PoseStamped  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from cdpr_workspace import solve_ik  # noqa: E402
from cdpr_workspace.kinematics.fk import solve_fk  # noqa: E402
from cdpr_workspace.reach.path import PathRequest, check_path  # noqa: E402
from cdpr_workspace.ros.stream import STREAM_QOS  # noqa: E402
from cdpr_workspace.ros.qos import CLIENT_QOS, action_services  # noqa: E402
from cdpr_workspace_msgs.msg import Reachability  # noqa: E402
from cdpr_workspace_msgs.srv import CheckPath, SolveFK  # noqa: E402

CONDITIONS = ("tension", "ground")


def pose(x, y, z, q=(0.0, 0.0, 0.0, 1.0)):
    p = Pose()
    p.position.x, p.position.y, p.position.z = float(x), float(y), float(z)
    p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = q
    return p


@pytest.fixture(scope="module")
def running():
    r = Running({"compute_on_start": False}, name="cdpr_paths")
    yield r
    r.stop()


def test_check_path_matches_the_core(running, robot):
    xs = np.linspace(3.0, 0.5, 6)
    request = CheckPath.Request(poses=[pose(x, 8.0, 2.0) for x in xs], conditions=list(CONDITIONS))
    response = running.call(CheckPath, "check_path", request)
    assert response.success, response.message
    core = check_path(robot, PathRequest(np.c_[xs, np.full(6, 8.0), np.full(6, 2.0)], conditions=CONDITIONS))
    assert response.reachable is False and response.has_violation
    assert response.first_violation.condition == core.first_violation.condition == "ground"
    assert response.first_violation.index == core.first_violation.index
    assert response.first_violation.arc_length == pytest.approx(core.first_violation.arc_length, abs=1e-12)
    assert response.first_violation.pose.position.x == pytest.approx(core.first_violation.position[0], abs=1e-12)
    assert list(response.waypoint_condition) == list(core.condition)
    assert list(response.waypoint_reachable) == core.reachable.tolist()
    np.testing.assert_allclose(np.reshape(response.rest_length, (6, 6)), core.y[..., 2], rtol=1e-12)
    np.testing.assert_allclose(np.reshape(response.tension_at_winch, (6, 6)), core.terms[:, 0], rtol=1e-12)
    np.testing.assert_allclose(response.tension_margin, core.margins["tension"], rtol=1e-12)
    np.testing.assert_allclose(np.reshape(response.ground_clearance, (6, 6)), core.margins["ground_clearance"])
    assert np.isnan(response.min_tension_margin).all()  # no min_tension limit asked
    assert max(response.residual[:2]) < 1e-9 and response.condition_number[0] > 1
    assert response.substeps == core.stats["substeps"]


def test_check_path_takes_a_nav_path_and_a_start_solution(running, robot):
    start = solve_ik(robot, [3.0, 8.0, 2.0])[0]
    nav = Path()
    for x in (3.0, 2.8, 2.6):
        stamped = PoseStamped()
        stamped.pose = pose(x, 8.0, 2.0)
        nav.poses.append(stamped)
    request = CheckPath.Request(path=nav, use_start_solution=True)
    request.start_solution.fx, request.start_solution.fz = start.fx.tolist(), start.fz.tolist()
    request.start_solution.rest_length = start.rest_length.tolist()
    response = running.call(CheckPath, "check_path", request)
    assert response.success and response.reachable and not response.has_violation
    assert list(response.waypoint_condition) == ["none"] * 3


@pytest.mark.parametrize("request_kw, needle", [
    ({}, "poses: empty"),
    ({"poses": [pose(3.0, 8.0, math.nan)]}, "poses[0].position.z"),
    ({"poses": [pose(3.0, 8.0, 2.0)], "step": -1.0}, "step: got -1.0 m"),
    ({"poses": [pose(3.0, 8.0, 2.0)], "conditions": ["wind"]}, "unknown condition 'wind'"),
    ({"poses": [pose(3.0, 8.0, 2.0)], "use_start_solution": True}, "start_solution"),
])
def test_check_path_refuses_bad_requests(running, request_kw, needle):
    response = running.call(CheckPath, "check_path", CheckPath.Request(**request_kw))
    assert not response.success and needle in response.message


def test_solve_fk_matches_the_core(running, robot):
    ik = solve_ik(robot, [3.2, 8.1, 2.0])[0]
    request = SolveFK.Request(rest_length=ik.rest_length.tolist(), use_guess=True, guess=pose(3.17, 8.13, 2.02))
    response = running.call(SolveFK, "solve_fk", request)
    assert response.success and len(response.solutions) == 1
    got = response.solutions[0].pose.position
    np.testing.assert_allclose([got.x, got.y, got.z], [3.2, 8.1, 2.0], atol=1e-9)
    core = solve_fk(robot, ik.rest_length, [3.17, 8.13, 2.02])[0]
    np.testing.assert_allclose(response.solutions[0].fx, core.fx, rtol=1e-9)
    bad = running.call(SolveFK, "solve_fk", SolveFK.Request(rest_length=[1.0, 2.0, 3.0, 4.0, -5.0, 6.0]))
    assert not bad.success and bad.message.startswith("rest_length")


def _stream(running, queries, timeout=30.0):
    """Publish the queries at about 100 Hz; the answers received, in order."""
    node = running.client_node
    answers, setpoints = [], []
    sub_a = node.create_subscription(Reachability, f"/{running.name}/reachability", answers.append, STREAM_QOS)
    sub_s = node.create_subscription(JointState, f"/{running.name}/cable_setpoints", setpoints.append, STREAM_QOS)
    pub = node.create_publisher(PoseStamped, f"/{running.name}/query", STREAM_QOS)
    assert running.wait_for(lambda: pub.get_subscription_count() > 0 and sub_a.get_publisher_count() > 0)
    running.wait_for(lambda: False, timeout=0.3)  # let both directions match
    for k, q in enumerate(queries):
        q.header.stamp.sec, q.header.stamp.nanosec = 1000 + k, 7
        q.header.frame_id = "world"
        pub.publish(q)
        running.wait_for(lambda: False, timeout=0.01)
    running.wait_for(lambda: len(answers) >= len(queries), timeout=timeout)
    node.destroy_publisher(pub)
    node.destroy_subscription(sub_a)
    node.destroy_subscription(sub_s)
    return answers, setpoints


def stamped(x, y, z, q=(0.0, 0.0, 0.0, 1.0)):
    msg = PoseStamped()
    msg.pose = pose(x, y, z, q)
    return msg


def test_stream_answers_every_query_in_order_and_follows_the_branch(running, robot):
    """1000 queries at about 100 Hz along a line that leaves the workspace on the
    ground edge (x about 1 m) and comes back: every one answered, in order, stamps
    kept; setpoints equal the core's path check; bad queries answered, stream alive."""
    xs = np.r_[np.linspace(3.0, 0.9, 500), np.linspace(0.9, 3.0, 500)]
    queries = [stamped(x, 8.0, 2.0) for x in xs]
    bad = {100: stamped(math.nan, 8.0, 2.0), 300: stamped(2.0, 8.0, 2.0, (0.0, 0.0, 0.0, 2.0))}
    for k, q in bad.items():
        queries[k] = q
    answers, setpoints = _stream(running, queries)
    assert len(answers) == 1000
    assert [a.header.stamp.sec for a in answers] == list(range(1000, 2000))
    assert all(a.header.frame_id == "world" and a.header.stamp.nanosec == 7 for a in answers)
    for k in bad:
        assert not answers[k].reachable and answers[k].condition == "invalid_query"
    assert "quaternion norm is 2" in answers[300].message and "query.pose.position.x" in answers[100].message
    assert answers[0].continued is False and all(a.continued for a in answers[1:100])
    # The ground edge: out beyond x of about 0.99 m, in again on the way back.
    conditions = [a.condition for a in answers]
    out = [k for k, c in enumerate(conditions) if c == "ground"]
    assert out and all(xs[k] < 1.0 for k in out) and conditions[-1] == "none"
    # Setpoints: the rest lengths and winch tensions of the followed branch.
    good = [k for k in range(1000) if k not in bad]
    assert len(setpoints) == len(good)
    assert [s.header.stamp.sec for s in setpoints] == [1000 + k for k in good]
    assert setpoints[0].name == [f"cable_{i}" for i in range(1, 7)]
    core = check_path(robot, PathRequest(np.c_[xs[:100], np.full(100, 8.0), np.full(100, 2.0)],
                                         conditions=CONDITIONS))
    np.testing.assert_allclose(setpoints[99].position, core.y[99, :, 2], rtol=1e-9)
    np.testing.assert_allclose(answers[99].solution.rest_length, core.y[99, :, 2], rtol=1e-9)


def test_stream_reports_a_fold_and_starts_afresh(running):
    """Along +y from (3, 8, 2) the branch folds after about 15 cm: the query past
    it is answered singular (not a jump to the slack branch), the next one starts
    afresh."""
    ys = [8.0, 8.05, 8.1, 8.2, 8.25]
    answers, _ = _stream(running, [stamped(3.0, y, 2.0) for y in ys] + [stamped(3.0, 8.0, 2.0)])
    assert [a.condition for a in answers[:3]] == ["none"] * 3
    assert answers[3].condition == "singular" and "branch lost" in answers[3].message
    assert answers[4].continued is False


def test_atlas_action_feedback_result_cloud_and_mesh(running, robot):
    """~/compute_atlas: feedback after each level, the result equal to the core's
    atlas, the latched border cloud with every level's altitude, the mesh marker."""
    from rclpy.action import ActionClient
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import PointCloud2
    from visualization_msgs.msg import Marker, MarkerArray

    from cdpr_workspace.atlas.levels import AtlasRequest, atlas
    from cdpr_workspace.ros.convert import cloud_to_array
    from cdpr_workspace_msgs.action import ComputeAtlas

    client = ActionClient(running.client_node, ComputeAtlas, f"/{running.name}/compute_atlas",
                          **action_services(CLIENT_QOS))
    assert client.wait_for_server(timeout_sec=10.0)
    feedback = []
    goal = ComputeAtlas.Goal(z_min=1.5, z_max=2.5, dz=0.5, alpha=0.05, conditions=list(CONDITIONS))
    sent = client.send_goal_async(goal, feedback_callback=lambda f: feedback.append(f.feedback))
    assert running.wait_for(sent.done, 10.0) and sent.result().accepted
    result_future = sent.result().get_result_async()
    assert running.wait_for(result_future.done, 120.0)
    result = result_future.result().result
    assert result.success, result.message
    core = atlas(robot, AtlasRequest(1.5, 2.5, 0.5, alpha=0.05, conditions=CONDITIONS))
    np.testing.assert_allclose(result.area, [lv.area for lv in core.levels[0]], rtol=1e-12)
    assert list(result.altitudes) == [1.5, 2.0, 2.5] and result.volume[0] == pytest.approx(core.volume())
    assert feedback and feedback[-1].levels_done == feedback[-1].levels_total
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    clouds, marks = [], []
    sub_c = running.client_node.create_subscription(PointCloud2, f"/{running.name}/atlas_border", clouds.append,
                                                    latched)
    sub_m = running.client_node.create_subscription(MarkerArray, f"/{running.name}/atlas_markers", marks.append,
                                                    latched)
    assert running.wait_for(lambda: clouds and marks, 10.0)
    points = cloud_to_array(clouds[-1])
    assert sorted(set(np.round(points["z"], 3))) == [1.5, 2.0, 2.5]
    assert len(points) == sum(lv.border_poses for lv in core.levels[0])
    mesh = [m for m in marks[-1].markers if m.type == Marker.TRIANGLE_LIST]
    assert len(mesh) == 1 and len(mesh[0].points) > 100 and len(mesh[0].points) % 3 == 0
    running.client_node.destroy_subscription(sub_c)
    running.client_node.destroy_subscription(sub_m)
    # A bad goal is aborted with the field named.
    bad = client.send_goal_async(ComputeAtlas.Goal(z_min=2.0, z_max=1.0, dz=0.5))
    assert running.wait_for(bad.done, 10.0)
    bad_result = bad.result().get_result_async()
    assert running.wait_for(bad_result.done, 30.0)
    assert not bad_result.result().result.success and "z: z_max" in bad_result.result().result.message
    # Cancel: a long atlas stops at its next level.
    long_goal = ComputeAtlas.Goal(z_min=0.25, z_max=8.0, dz=0.05, alpha=0.01, conditions=list(CONDITIONS))
    progress = []
    sent = client.send_goal_async(long_goal, feedback_callback=lambda f: progress.append(f.feedback))
    assert running.wait_for(sent.done, 10.0)
    handle = sent.result()
    assert running.wait_for(lambda: len(progress) >= 1, 60.0)
    cancel = handle.cancel_goal_async()
    final = handle.get_result_async()
    assert running.wait_for(final.done, 30.0)
    from action_msgs.msg import GoalStatus

    assert final.result().status == GoalStatus.STATUS_CANCELED
    assert "canceled after" in final.result().result.message
    assert cancel.done() or running.wait_for(cancel.done, 5.0)
    client.destroy()


def test_stream_and_check_path_report_the_stiffness():
    """A node whose default conditions include stability: the stream answers
    each query with Margins.smallest_stiffness, check_path per waypoint with
    CheckPath.smallest_stiffness, both equal to check_pose's smallest
    eigenvalue of the core [N/m] (MARIONET-CRANE hangs stably there)."""
    from cdpr_workspace.model.robot import load_robot
    from cdpr_workspace.reach.pose_check import check_pose

    robot = load_robot()
    conditions = ["tension", "ground", "stability"]
    r = Running({"compute_on_start": False, "default_conditions": conditions}, name="cdpr_stiff")
    try:
        xs = [3.0, 2.99, 2.98]
        answers, _ = _stream(r, [stamped(x, 8.0, 2.0) for x in xs])
        path = r.call(CheckPath, "check_path", CheckPath.Request(poses=[pose(x, 8.0, 2.0) for x in xs],
                                                                 conditions=conditions))
        assert path.success and path.reachable and len(path.smallest_stiffness) == 3
        for k, x in enumerate(xs):
            core = check_pose(robot, (x, 8.0, 2.0), None, conditions).stability["smallest_eigenvalue"]
            assert answers[k].reachable and core > 0
            assert answers[k].margins.smallest_stiffness == pytest.approx(core, rel=1e-8)
            assert path.smallest_stiffness[k] == pytest.approx(core, rel=1e-8)
        # Without stability among the conditions the margin is NaN.
        plain = r.call(CheckPath, "check_path", CheckPath.Request(poses=[pose(3.0, 8.0, 2.0)], conditions=["tension"]))
        assert all(math.isnan(v) for v in plain.smallest_stiffness)
    finally:
        r.stop()
