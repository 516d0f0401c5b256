"""QoS of the node's services and of the clients that call them.

Why clients need their own profile: with the Fast DDS of the Jazzy wheels
(2.14) a service's response writer sends every response to every client of
that service, and each client's rmw layer drops the ones that are not its own.
A client whose response history is rclpy's default (KEEP_LAST, depth 10) loses
its answer when more than 10 other clients' answers reach it before it takes
its own: measured with 50 client nodes on 2 cores, 154 of 3 144 calls were
never answered at depth 10, 1 of 2 119 at depth 100, 0 with KEEP_ALL
(docs/reliability.md, "Calls lost under 50 clients").  Every client in this
package uses ``CLIENT_QOS``; clients written by users should too.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: Requests are kept until taken (KEEP_ALL, reliable): with the default depth of
#: 10, a burst from many clients overwrote requests the executor had not taken
#: yet, and they were never answered.
SERVICE_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)

#: For service and action clients: responses kept until taken, so other
#: clients' responses (which reach every client) cannot push one's own out.
CLIENT_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)


def action_services(profile: QoSProfile) -> dict:
    """Keyword arguments of ``ActionServer`` / ``ActionClient`` giving the
    action's three services (goal, result, cancel) ``profile``."""
    return {f"{service}_service_qos_profile": profile for service in ("goal", "result", "cancel")}
