"""``cdpr-workspace record --output DIR TOPIC...``: what ``ros2 bag record`` does.

Subscribes to the topics as raw serialised messages (no deserialisation), with a
QoS compatible with what their publishers offer (transient-local publishers
are subscribed transient-local, so latched messages are recorded), and writes
the bag in the rosbag2 layout (see :mod:`.bag`).
"""

from __future__ import annotations

import importlib
import signal
import threading
import time

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from ..errors import InputError
from .bag import BagError, BagWriter, qos_dict


def message_class(type_name: str):
    """'sensor_msgs/msg/PointCloud2' -> the Python class."""
    package, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


class Recorder(Node):
    def __init__(self, bag: BagWriter, topics: list[str], **kwargs):
        super().__init__("cdpr_workspace_recorder", **kwargs)
        self.bag = bag
        self.wanted = [t if t.startswith("/") else "/" + t for t in topics]
        # (topic, type) -> subscription: every type recorded so far, and the ones
        # recording now; types that cannot be recorded, and errors already logged.
        self.subscribed: dict[tuple[str, str], object] = {}
        self.recording: dict[tuple[str, str], object] = {}
        self.refused: set[tuple[str, str]] = set()
        self.said: set[tuple[str, str]] = set()
        self.lock = threading.Lock()
        self.timer = self.create_timer(0.2, self.discover)
        self.discover()

    def discover(self) -> None:
        """Subscribe to each wanted topic once its publisher and type are known,
        and again for each new type it shows (a publisher restarted with another
        type): each type is recorded on a channel of its own."""
        types = dict(self.get_topic_names_and_types())
        for topic in self.wanted:
            for type_name in types.get(topic, []):
                if (topic, type_name) not in self.subscribed and (topic, type_name) not in self.refused:
                    self.subscribe(topic, type_name)

    def subscribe(self, topic: str, type_name: str) -> None:
        try:
            cls = message_class(type_name)
        except (ImportError, AttributeError, ValueError):
            self.refused.add((topic, type_name))  # said once
            self.get_logger().error(f"{topic}: type {type_name} is not installed here, not recorded")
            return
        all_publishers = self.get_publishers_info_by_topic(topic)
        publishers = [info for info in all_publishers if info.topic_type == type_name]
        if not publishers:
            return  # a subscriber's type only: nothing to record
        # One DDS participant holds a topic with one type: the subscription of a
        # type no longer published is dropped before the new type's is made.
        alive = {info.topic_type for info in all_publishers}
        for key in [k for k in self.recording if k[0] == topic and k[1] not in alive]:
            self.destroy_subscription(self.recording.pop(key))
        earlier = [k for (t, k) in self.subscribed if t == topic]
        offered = [info.qos_profile for info in publishers]
        latched = any(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
        reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered) and offered
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=100,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )
        try:
            subscription = self.create_subscription(
                cls, topic, lambda data, info, t=topic, k=type_name: self.store(t, data, info, k), qos, raw=True)
        except Exception:  # rclpy's RCLError: the old type is still published
            if (topic, type_name) not in self.said:
                self.said.add((topic, type_name))
                self.get_logger().error(
                    f"{topic} is published with two types at once ({', '.join(sorted(alive))}): recording "
                    f"{', '.join(earlier)} only, {type_name} once the other type's publishers are gone")
            return
        self.bag.add_topic(topic, type_name, [qos_dict(q) for q in offered])
        self.subscribed[(topic, type_name)] = self.recording[(topic, type_name)] = subscription
        self.get_logger().info(f"recording {topic} ({type_name})" + (
            f"; its type changed (also recorded as {', '.join(earlier)}): one channel per type" if earlier else ""))

    def store(self, topic: str, data: bytes, info, type_name: str) -> None:
        received = time.time_ns()
        sent = info.get("source_timestamp", received) if isinstance(info, dict) else received
        with self.lock:
            if not self.bag.closed:
                try:
                    self.bag.write(topic, data, received, sent or received, type_name)
                except BagError as error:
                    self.get_logger().error(f"{error}; every message before stays readable")


#: Exit code when none of the topics had a publisher: the bag is empty.
EXIT_NOTHING_RECORDED = 3


class RecordError(InputError):
    """A topic name that cannot be recorded; the message names it."""


def check_topics(topics: list[str]) -> None:
    from rclpy.validate_full_topic_name import validate_full_topic_name

    for topic in topics:
        name = topic if topic.startswith("/") else "/" + topic
        try:
            validate_full_topic_name(name)
        except Exception:
            raise RecordError(f"topic: {topic!r} is not a valid topic name") from None


def record(output: str, topics: list[str], duration: float | None = None) -> int:
    """Record until SIGINT/SIGTERM/SIGHUP (or ``duration`` seconds); the bag is closed.
    Returns 0, or EXIT_NOTHING_RECORDED when no topic was found (topics never
    found are named in the log either way)."""
    check_topics(topics)
    bag = BagWriter(output)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    node = Recorder(bag, topics)
    deadline = None if duration is None else time.monotonic() + duration
    try:
        while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        with node.lock:
            try:
                bag.close()
                node.get_logger().info(f"bag {bag.directory} closed, {bag.message_count} messages")
            except BagError as error:
                node.get_logger().error(str(error))
        found = {t for t, _ in node.subscribed}
        missing = [t for t in node.wanted if t not in found]
        if missing:
            node.get_logger().warning("no publisher found for " + ", ".join(missing) + ": not recorded")
        found_any = bool(node.subscribed)
        node.destroy_node()
        rclpy.try_shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)
    return 0 if found_any else EXIT_NOTHING_RECORDED
