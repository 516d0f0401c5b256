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
names cable_1 ... cable_n, position = rest length [m], effort = tension at the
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

from cdpr_workspace_msgs.msg import Reachability
from geometry_msgs.msg import PoseStamped
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from ..errors import InputError
from ..model.config_file import short
from ..reach.path import Follower
from . import convert
from .side_node import SideNode

QUEUE_DEPTH = 100
STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=QUEUE_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
#: The last sequence number is not known (after several publishers were matched).
UNKNOWN = -1
#: Largest | |q| - 1 | of a query's orientation.
QUATERNION_TOLERANCE = 1e-3
def cable_names(n_cables: int) -> list[str]:
    """The JointState names of the robot's cables: cable_1 ... cable_n."""
    return [f"cable_{i + 1}" for i in range(n_cables)]


class Stream:
    """The workspace node's streaming interface (see the module docstring)."""

    def __init__(self, node):
        self.node = node
        self._follower: Follower | None = None
        self._follower_of = None  # the settings it was made for
        self._last_sequence: int | None = None  # of the last query (one publisher)
        self.side = SideNode(node, "stream")  # its own node and executor thread
        self.reachability_pub = self.side.node.create_publisher(Reachability, self.side.name("reachability"),
                                                                STREAM_QOS)
        self.setpoints_pub = self.side.node.create_publisher(JointState, self.side.name("cable_setpoints"),
                                                             STREAM_QOS)
        # The last publisher gone: the next query's numbers are a new writer's.
        events = SubscriptionEventCallbacks(matched=self._on_matched)
        self.subscription = self.side.node.create_subscription(PoseStamped, self.side.name("query"), self.on_query,
                                                               STREAM_QOS, event_callbacks=events)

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

    def on_query(self, msg: PoseStamped, info: dict) -> None:
        """One query; ``info``: rclpy's message info (its sequence number counts drops)."""
        self._count_gaps(info)
        answer = Reachability(header=msg.header)
        try:
            self._answer(msg, answer)
        except Exception as error:  # never a dead subscription
            answer.reachable, answer.condition = False, "invalid_query"
            answer.message = self.node.internal_message(error)
        self.reachability_pub.publish(answer)

    def _on_matched(self, status) -> None:
        if status.current_count == 0:
            self._last_sequence = None

    def _count_gaps(self, info) -> None:
        """Count the queries lost before this one: a gap in the publisher's
        sequence numbers (rmw's publication_sequence_number, 1, 2, ... per
        writer).  rclpy does not say which writer sent a message, so gaps are
        counted while one publisher is matched (a controller's usual case).  A
        number not above the last one is a new publisher's: its queries before
        this one (1 to seq - 1) never reached the node either."""
        seq = int((info or {}).get("publication_sequence_number") or 0)
        if seq <= 0 or self.subscription.get_publisher_count() != 1:
            self._last_sequence = UNKNOWN  # several writers: nothing to compare with
            return
        last, self._last_sequence = self._last_sequence, seq
        if last == UNKNOWN:
            return
        if last is None or seq <= last:
            last = 0
        if seq > last + 1:
            self.node.count("stream_dropped", seq - last - 1)

    def _answer(self, msg: PoseStamped, answer: Reachability) -> None:
        try:
            frame, expected = msg.header.frame_id, self.node.settings.frame_id
            if frame and frame != expected:
                raise convert.RequestError(f"query.header.frame_id: got {short(frame)}, expected {expected!r} "
                                           "(the node's frame_id parameter) or empty; no frame is transformed")
            q = msg.pose.orientation
            norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
            if not abs(norm - 1.0) <= QUATERNION_TOLERANCE:
                raise convert.RequestError(f"query.pose.orientation: quaternion norm is {norm:g}, expected 1 "
                                           f"(within {QUATERNION_TOLERANCE:g})")
            position, rotation = convert.pose_from_msg(msg.pose, "query.pose")
            result, continued = self.follower().query(position, rotation)
        except InputError as error:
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
        answer.solution = convert.ik_solution_msg(solution, rotation)
        if solution is not None:
            answer.message = "reachable" if answer.reachable else "out: " + ", ".join(result.violated[last])
            self.setpoints_pub.publish(JointState(header=msg.header, name=cable_names(len(solution.rest_length)),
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
