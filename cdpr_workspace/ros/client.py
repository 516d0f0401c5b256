"""``cdpr-workspace call ik|section|check|path|fk``: call a running node's
services (the cross-section through its action, progress on stderr) and print
the same JSON as the offline commands.

Without ros2cli this is how a user talks to the node from a terminal.
"""

from __future__ import annotations

import json
import sys
import time

import rclpy
from cdpr_workspace_msgs.action import ComputeCrossSection as ComputeCrossSection_Action
from cdpr_workspace_msgs.srv import CheckPath, CheckPose, ComputeCrossSection, SolveFK, SolveIK
from geometry_msgs.msg import Pose, Quaternion
from rclpy.action import ActionClient
from rclpy.node import Node

from ..errors import OperationError
from ..model import conditions as cond
from ..model.config_file import short
from ..model.pose import rpy_to_matrix
from .qos import CLIENT_QOS, action_services

SERVICES = {"ik": ("solve_ik", SolveIK), "section": ("compute_cross_section", ComputeCrossSection),
            "check": ("check_pose", CheckPose), "path": ("check_path", CheckPath), "fk": ("solve_fk", SolveFK)}


class CallError(OperationError):
    """The node is not there, did not answer, or refused the request."""


class NodeNotFound(CallError):
    """No node serves the service (exit code 3 on the command line)."""


#: How long a call looks for the node's service before saying it is not there [s].
DISCOVERY = 10.0


def _service_name(node_name: str, service: str) -> str:
    from rclpy.validate_full_topic_name import validate_full_topic_name

    name = f"{node_name.rstrip('/')}/{service}"
    try:
        validate_full_topic_name(name, is_service=True)
    except Exception:
        raise CallError(f"--node: {node_name!r} is not a valid node name, expected e.g. /cdpr_workspace or "
                        "/crane1/cdpr_workspace") from None
    return name


def _not_found(kind: str, name: str, waited: float) -> NodeNotFound:
    return NodeNotFound(f"{kind} {name!r} was not found within {waited:g} s (is `cdpr-workspace serve` running, "
                        "with the same ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE?)")


def quaternion(rpy) -> Quaternion:
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(rpy_to_matrix(rpy)).as_quat()
    return Quaternion(x=float(x), y=float(y), z=float(z), w=float(w))


def pose_msg(position, rpy) -> Pose:
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in position)
    pose.orientation = quaternion(rpy)
    return pose


def _path_request(args):
    from ..reach.path import read_path_file

    positions, rpy = read_path_file(args.file)
    request = CheckPath.Request(poses=[pose_msg(p, (0.0, 0.0, 0.0) if rpy is None else rpy[k])
                                       for k, p in enumerate(positions)],
                                step=float(args.step), angle_step=float(args.angle_step),
                                conditions=cond.parse_names(args.conditions))
    for name in ("max_tension", "min_tension", "min_rest_length", "max_rest_length"):
        value = getattr(args, name)
        setattr(request, name, 0.0 if value is None else float(value))
    return request


def _fk_request(args):
    request = SolveFK.Request(rest_length=[float(v) for v in args.rest_length], all_solutions=args.all)
    if args.guess:
        request.use_guess, request.guess = True, pose_msg(args.guess[:3], args.guess[3:])
    return request


def build_request(kind: str, args):
    """Request message of ``call KIND`` from the parsed options (see cli.py),
    asking for the JSON document."""
    request = _request(kind, args)
    request.with_json = True
    return request


def _request(kind: str, args):
    if kind == "path":
        return _path_request(args)
    if kind == "fk":
        return _fk_request(args)
    if kind == "ik":
        return SolveIK.Request(pose=pose_msg(args.position, args.rpy), all_solutions=args.all)
    if kind == "check":
        return CheckPose.Request(pose=pose_msg(args.position, args.rpy),
                                 conditions=cond.parse_names(args.conditions))
    request = ComputeCrossSection.Request()
    # Every option not given is sent as "use the node's default" (0, or the
    # use_robot_* flags), so the node's parameters apply.
    request.use_robot_altitude = args.z is None
    request.altitude = 0.0 if args.z is None else float(args.z)
    request.use_robot_start = args.start is None
    request.start_x, request.start_y = (0.0, 0.0) if args.start is None else map(float, args.start)
    request.use_robot_orientation = args.rpy is None
    request.orientation = quaternion(args.rpy if args.rpy is not None else (0.0, 0.0, 0.0))
    request.alpha = 0.0 if args.alpha is None else float(args.alpha)
    request.conditions = cond.parse_names(args.conditions)
    for name in ("max_tension", "min_tension", "min_rest_length", "max_rest_length"):
        value = getattr(args, name)
        setattr(request, name, 0.0 if value is None else float(value))
    request.escape_bound = 0.0 if args.escape_bound is None else float(args.escape_bound)
    request.max_poses = 0 if args.max_poses is None else args.max_poses
    request.time_budget = 0.0 if args.time_budget is None else args.time_budget
    request.polygons = args.polygon_tolerance is None or args.polygon_tolerance > 0
    request.polygon_tolerance = 0.0 if args.polygon_tolerance is None else max(0.0, args.polygon_tolerance)
    request.certify = bool(getattr(args, "certify", False))
    depth = getattr(args, "certify_depth", None)
    request.certify_cells = depth is not None
    request.certify_depth = 0 if depth is None else int(depth)
    return request


def _one_server(node, service: str, shown: str | None = None, settle: float = 0.0) -> None:
    """Refuse to call a name two servers answer to (two nodes of one name): each
    request would go to both, and the answers would mix.  ``settle``: seconds
    to keep looking (discovery of a second server may lag the first)."""
    count = node.count_services(service)
    end = time.monotonic() + settle
    while count < 2 and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
        count = node.count_services(service)
    if count > 1:
        raise CallError(f"--node: {count} servers answer to {shown or service} (nodes of the same name); "
                        "rename one with --ros-args -r __node:=NAME, or call another with --node")


def _plain_strings(request) -> None:
    """ROS strings end at a NUL byte: 'tension\x00ground' would arrive as 'tension'."""
    for text in getattr(request, "conditions", ()):
        if any(ord(c) < 32 for c in text):
            raise CallError(f"--conditions: {short(text)} holds a control character, expected plain names")


#: How long a server must be missing from the graph, while a call waits for its
#: answer, before the call says the node went away [s].
GONE_AFTER = 1.5


def _wait(node, future, timeout: float, what: str, server: str | None = None) -> None:
    """Spin until ``future`` is done.  ``server``: the service whose server must
    answer; when it leaves the graph (the node stopped or crashed before the
    request reached it) the call ends after GONE_AFTER s instead of the timeout."""
    end = time.monotonic() + timeout
    missing_since = None
    while not future.done():
        now = time.monotonic()
        if now >= end:
            raise CallError(f"{what} did not answer within {timeout:g} s")
        rclpy.spin_until_future_complete(node, future, timeout_sec=min(0.25, end - now))
        if future.done() or server is None:
            continue
        if node.count_services(server) > 0:
            missing_since = None
        elif missing_since is None:
            missing_since = time.monotonic()
        elif time.monotonic() - missing_since >= GONE_AFTER:
            raise CallError(f"{what}: the node went away before answering (it was stopped or crashed)")


def _section_by_action(node, name: str, goal, timeout: float, progress):
    """Run the cross-section action; feedback to ``progress``; Ctrl-C cancels the
    goal and returns the partial result (truncated, reason "canceled")."""
    client = ActionClient(node, ComputeCrossSection_Action, name, **action_services(CLIENT_QOS))
    try:
        if not client.wait_for_server(timeout_sec=DISCOVERY):
            raise _not_found("action", name, DISCOVERY)
        time.sleep(0.2)  # the response paths may match after wait_for_server (see call)
        _one_server(node, name + "/_action/send_goal", name)
        sent = client.send_goal_async(goal, feedback_callback=lambda msg: progress(msg.feedback))
        _wait(node, sent, max(timeout, DISCOVERY), f"action {name!r}", name + "/_action/send_goal")
        handle = sent.result()
        if not handle.accepted:
            raise CallError(f"action {name!r} refused the goal")
        result = handle.get_result_async()
        try:
            _wait(node, result, timeout, f"action {name!r}", name + "/_action/get_result")
        except KeyboardInterrupt:
            print("cdpr-workspace: canceling the cross-section ...", file=sys.stderr)
            handle.cancel_goal_async()
            _wait(node, result, 10.0, f"action {name!r}", name + "/_action/get_result")
        return result.result().result
    finally:
        client.destroy()


def print_progress(feedback) -> None:
    print(f"cdpr-workspace: {feedback.phase}: {feedback.poses_solved} poses solved, "
          f"{feedback.border_poses} border poses, {feedback.seconds:.1f} s", file=sys.stderr)


def call(kind: str, request, *, node_name: str = "/cdpr_workspace", timeout: float = 60.0, progress=None):
    """Call one service of the node (the cross-section: its action, with
    ``progress`` called on each feedback); returns the response or raises CallError."""
    service, srv_type = SERVICES[kind]
    name = _service_name(node_name, service)
    _plain_strings(request)
    rclpy.init()
    node = Node("cdpr_workspace_client")
    if kind == "section" and progress is not None:
        try:
            goal = ComputeCrossSection_Action.Goal()
            for field in goal.get_fields_and_field_types():
                setattr(goal, field, getattr(request, field))
            return _section_by_action(node, name, goal, timeout, progress)
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    client = node.create_client(srv_type, name, qos_profile=CLIENT_QOS)
    try:
        if not client.wait_for_service(timeout_sec=DISCOVERY):
            raise _not_found("service", name, DISCOVERY)
        # Fast DDS may match the response path after the request path that
        # wait_for_service saw; a response sent before that match is lost.
        time.sleep(0.2)
        _one_server(node, name)
        future = client.call_async(request)
        _wait(node, future, timeout, f"service {name!r}", name)
        _one_server(node, name, settle=0.5)  # a second server found meanwhile: its answer may be the one taken
        return future.result()
    finally:
        node.destroy_client(client)
        node.destroy_node()
        rclpy.try_shutdown()


def run(kind: str, args) -> int:
    progress = None if getattr(args, "quiet", False) else print_progress
    response = call(kind, build_request(kind, args), node_name=args.node, timeout=args.timeout, progress=progress)
    refused = (kind != "check" and not response.success) or (kind == "check" and response.condition == "invalid_request")
    if refused:
        raise CallError(f"the node refused the request: {response.message}")
    if not response.json:
        raise CallError("the node answered without the JSON document (with_json): an older node?")
    # As the offline command prints it: the node formats it with the same function.
    print(response.json)
    empty = {"ik": "no IK solution found", "fk": "no pose found"}.get(kind)
    if empty and not json.loads(response.json)["solutions"]:
        print(f"cdpr-workspace: {empty} (\"solutions\": []): {response.message}", file=sys.stderr)
    return 0
