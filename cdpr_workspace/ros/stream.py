"""Streaming reachability for controllers: ``~/query`` in, ``~/reachability`` and
``~/cable_setpoints`` out, one answer per query, in order.

Each query (geometry_msgs/PoseStamped) is checked by the core's
:class:`path.Follower` over the step from the previous query's pose, starting
from the previous answer's IK solution: consecutive queries follow one branch,
with the same sub-steps and fold detection as ``~/check_path``.  The first
query, and the first after the branch was lost (a fold or no solution), start
afresh from the robot's seed table (``continued`` false in the answer).

The topics belong to the workspace node (``~/query`` is
``<node's full name>/query``), but they are served by a small node of their
own, ``<name>_stream`` (side_node.py): its wait set holds one subscription and
two publishers, not the main node's dozen services, actions and timers, so an
answer does not wait behind them (nor behind a long request on the main
executor).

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

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import JointState

from cdpr_workspace_msgs.msg import Reachability

from ..path import Follower, PathError
from ..pose import PoseError
from . import convert
from .side_node import SideNode

QUEUE_DEPTH = 100
STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=QUEUE_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
#: Largest | |q| - 1 | of a query's orientation.
QUATERNION_TOLERANCE = 1e-3
CABLE_NAMES = [f"cable_{i + 1}" for i in range(6)]


class Stream:
    """The workspace node's streaming interface (see the module docstring)."""

    def __init__(self, node):
        self.node = node
        self._follower: Follower | None = None
        self._follower_of = None  # the settings it was made for
        self.side = SideNode(node, "stream")  # its own node and executor thread
        self.reachability_pub = self.side.node.create_publisher(Reachability, self.side.name("reachability"),
                                                                STREAM_QOS)
        self.setpoints_pub = self.side.node.create_publisher(JointState, self.side.name("cable_setpoints"),
                                                             STREAM_QOS)
        self.subscription = self.side.node.create_subscription(PoseStamped, self.side.name("query"), self.on_query,
                                                               STREAM_QOS)

    def reset(self) -> None:
        """Forget the followed branch (the robot changed, say)."""
        self._follower = None

    def destroy(self) -> None:
        self.side.destroy()

    def follower(self) -> Follower:
        settings = self.node.settings
        key = (settings.robot, settings.default_conditions, settings.seeds)
        old = self._follower_of
        if self._follower is None or old is None or any(a is not b for a, b in zip(old, key)):
            self._follower = Follower(settings.robot, settings.default_conditions, table=settings.seeds)
            self._follower_of = key
        return self._follower

    def on_query(self, msg: PoseStamped) -> None:
        answer = Reachability(header=msg.header)
        try:
            self._answer(msg, answer)
        except Exception as error:  # never a dead subscription
            answer.reachable, answer.condition = False, "invalid_query"
            answer.message = self.node.internal_message(error)
        self.reachability_pub.publish(answer)

    def _answer(self, msg: PoseStamped, answer: Reachability) -> None:
        try:
            q = msg.pose.orientation
            norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
            if not abs(norm - 1.0) <= QUATERNION_TOLERANCE:
                raise convert.RequestError(f"query.pose.orientation: quaternion norm is {norm:g}, expected 1 "
                                           f"(within {QUATERNION_TOLERANCE:g})")
            position, rotation = convert.pose_from_msg(msg.pose, "query.pose")
            result, continued = self.follower().query(position, rotation)
        except (convert.RequestError, PathError, PoseError) as error:
            self.node.count("refused")
            answer.reachable, answer.condition = False, "invalid_query"
            answer.message = str(error).replace("positions[0]", "query.pose.position", 1)
            return
        self.node.count("served")
        last = len(result.positions) - 1
        answer.continued = continued
        answer.reachable = bool(result.reachable[last])
        answer.condition = result.condition[last]
        answer.margins = convert.margins_msg(result, last)
        solution = result.solution(last)
        answer.solution = convert.ik_solution_msg(solution)
        if solution is not None:
            answer.message = "reachable" if answer.reachable else "out: " + ", ".join(result.violated[last])
            self.setpoints_pub.publish(JointState(header=msg.header, name=CABLE_NAMES,
                                                  position=solution.rest_length.tolist(),
                                                  effort=solution.tension_at_winch.tolist()))
            return
        end = result.branch_end
        answer.condition = end.condition if end is not None else "no_solution"
        if continued and end is not None:
            answer.message = (f"branch lost: {answer.condition} at {end.arc_length:.4f} m of the step from the "
                              "previous query; the next query starts afresh")
        else:
            answer.message = f"out: {answer.condition}"
