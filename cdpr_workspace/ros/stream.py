"""Streaming reachability for controllers: ``~/query`` in, ``~/reachability`` and
``~/cable_setpoints`` out, one answer per query, in order.

Each query (geometry_msgs/PoseStamped) is checked by the core's
:func:`path.check_path` over the step from the previous query's pose, starting
from the previous answer's IK solution: consecutive queries follow one branch,
with the same sub-steps and fold detection as ``~/check_path``.  The first
query, and the first after the branch was lost (a fold or no solution), start
afresh from the robot's seed table (``continued`` false in the answer).

``~/cable_setpoints`` (sensor_msgs/JointState, the form ros2_control consumes):
names cable_1 ... cable_6, position = rest length [m], effort = tension at the
winch [N], the query's header.  It is published only when the query's pose was
reached on the branch: a setpoint for a pose with no solution would be a
command no winch should follow.  An invalid query (non-finite numbers, a
quaternion whose norm is not 1 within QUATERNION_TOLERANCE) is answered
``reachable: false``, condition ``invalid_query``, with the reason; the stream
carries on from the last valid state.

QoS: reliable, keep last QUEUE_DEPTH, volatile, on both sides.
"""

from __future__ import annotations

import math

import numpy as np
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import JointState

from cdpr_workspace_msgs.msg import Reachability

from ..path import PathError, PathRequest, check_path
from ..pose import PoseError
from . import convert

QUEUE_DEPTH = 100
STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=QUEUE_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
#: Largest | |q| - 1 | of a query's orientation.
QUATERNION_TOLERANCE = 1e-3
CABLE_NAMES = [f"cable_{i + 1}" for i in range(6)]


class Stream:
    """The node's streaming interface; ``node`` is the WorkspaceNode."""

    def __init__(self, node, callback_group):
        self.node = node
        self._state = None  # (position, rotation, y (6, 3)) of the last reached pose
        self.reachability_pub = node.create_publisher(Reachability, "~/reachability", STREAM_QOS,
                                                      callback_group=callback_group)
        self.setpoints_pub = node.create_publisher(JointState, "~/cable_setpoints", STREAM_QOS,
                                                   callback_group=callback_group)
        node.create_subscription(PoseStamped, "~/query", self.on_query, STREAM_QOS, callback_group=callback_group)

    def reset(self) -> None:
        """Forget the followed branch (the robot changed, say)."""
        self._state = None

    def on_query(self, msg: PoseStamped) -> None:
        answer = Reachability(header=msg.header)
        try:
            self._answer(msg, answer)
        except Exception as error:  # never a dead subscription
            answer.reachable, answer.condition = False, "invalid_query"
            answer.message = self.node.internal_message(error)
        self.reachability_pub.publish(answer)

    def _answer(self, msg: PoseStamped, answer: Reachability) -> None:
        settings = self.node.settings
        try:
            q = msg.pose.orientation
            norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
            if not abs(norm - 1.0) <= QUATERNION_TOLERANCE:
                raise convert.RequestError(f"query.pose.orientation: quaternion norm is {norm:g}, expected 1 "
                                           f"(within {QUATERNION_TOLERANCE:g})")
            position, rotation = convert.pose_from_msg(msg.pose, "query.pose")
            state = self._state
            if state is not None:
                request = PathRequest(np.array([state[0], position]), [state[1], rotation],
                                      settings.default_conditions, start_solution=state[2])
            else:
                request = PathRequest(position[None], [rotation], settings.default_conditions)
            result = check_path(settings.robot, request, table=settings.seeds)
        except (convert.RequestError, PathError, PoseError) as error:
            self.node.count("refused")
            answer.reachable, answer.condition, answer.message = False, "invalid_query", str(error)
            return
        self.node.count("served")
        last = len(result.positions) - 1
        answer.continued = state is not None
        answer.reachable = bool(result.reachable[last])
        answer.condition = result.condition[last]
        answer.margins = convert.margins_msg(result, last)
        solution = result.solution(last)
        answer.solution = convert.ik_solution_msg(solution)
        if result.reached[last]:
            self._state = (position, rotation, result.y[last].copy())
            answer.message = "reachable" if answer.reachable else "out: " + ", ".join(result.violated[last])
            self.setpoints_pub.publish(JointState(header=msg.header, name=CABLE_NAMES,
                                                  position=solution.rest_length.tolist(),
                                                  effort=solution.tension_at_winch.tolist()))
        else:
            self._state = None
            end = result.branch_end
            answer.condition = end.condition if end is not None else "no_solution"
            answer.message = (f"branch lost: {answer.condition} at {end.arc_length:.4f} m of the step from the "
                              "previous query; the next query starts afresh") if end is not None and \
                state is not None else f"out: {answer.condition}"
