"""``/diagnostics`` at 1 Hz (diagnostic_msgs/DiagnosticArray), as ROS drivers do:
robot loaded, recording state and bag size, requests served and refused, the
last cross-section's time, sections running; and two watches, each logged once
when it starts to hold: the robot file changed or deleted on disk (the node
keeps the robot it loaded), another node of the same name on the domain.
"""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

PERIOD = 1.0  # s


def status_of(node) -> DiagnosticStatus:
    """The node's status now; WARN when recording was asked but stopped."""
    settings, counts = node.settings, node.counters()
    bag = node.bag
    recording = bag is not None and not bag.closed
    values = {
        "robot": settings.robot.name,
        "robot_file": settings.robot.source,
        "frame_id": settings.frame_id,
        "recording": str(recording).lower(),
        "bag": str(bag.directory) if bag is not None else "",
        "bag_bytes": str(bag.size_bytes() if bag is not None else 0),
        "bag_messages": str(bag.message_count if bag is not None else 0),
        "requests_served": str(counts["served"]),
        "requests_refused": str(counts["refused"]),
        "internal_errors": str(counts["internal"]),
        "sections_running": str(counts["running"]),
        # ~/query messages that never reached the node: gaps in each publisher's
        # sequence numbers (the keep-last queue overwrote them while it was busy).
        "stream_queries_dropped": str(counts.get("stream_dropped", 0)),
        # Goals whose client went away before the result: canceled by the node.
        "orphaned_goals_canceled": str(counts.get("orphaned", 0)),
        "last_section_seconds": f"{counts['last_section_seconds']:.3f}",
    }
    if bag is not None and bag.error:
        values["bag_error"] = bag.error
    warnings = list(node.watch_warnings)
    if warnings:
        values["warnings"] = "; ".join(warnings)
    if node.record_asked and not recording:
        level, message = DiagnosticStatus.WARN, (bag.error if bag is not None and bag.error else "recording stopped")
    elif warnings:
        level, message = DiagnosticStatus.WARN, warnings[0]
    elif counts["internal"]:
        level, message = DiagnosticStatus.WARN, f"{counts['internal']} internal error(s), see the log"
    else:
        level, message = DiagnosticStatus.OK, f"serving {settings.robot.name}"
    return DiagnosticStatus(level=level, name=f"cdpr_workspace: {node.get_fully_qualified_name()}",
                            message=message, hardware_id=settings.robot.name,
                            values=[KeyValue(key=k, value=v) for k, v in values.items()])


class Diagnostics:
    def __init__(self, node, callback_group):
        self.node = node
        self.publisher = node.create_publisher(DiagnosticArray, "/diagnostics", 10, callback_group=callback_group)
        self.timer = node.create_timer(PERIOD, self.publish, callback_group=callback_group)

    def publish(self) -> None:
        self.node.watch()
        msg = DiagnosticArray(status=[status_of(self.node)])
        msg.header.stamp = self.node.get_clock().now().to_msg()
        self.publisher.publish(msg)
