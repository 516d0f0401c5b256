"""A small node of the workspace node's own, spun by its own single-threaded
executor in its own thread.

rclpy's executors rebuild their wait set from every entity of their nodes on
each spin: the main node's dozen services, actions, timers and parameter
services cost about a millisecond per answer under load.  A side node holds
one or two entities, so what it serves (the reachability stream, check_pose)
answers at the cost of its own work and is never queued behind the main
executor.  Its topics and services keep the main node's names
(``<main node's full name>/<name>``).

Spun by rclpy's SingleThreadedExecutor.  rclpy.experimental.EventsExecutor was
measured in its place for check_pose (bench/bench_latency.py): no faster at the
median, slower at the 99th percentile, and its ``spin()`` of a service spun at
100 % CPU without answering in this rclpy (7.1.6), where ``spin_once``
answered.  The latencies are in docs/performance.md.
"""

from __future__ import annotations

import threading

from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node


class SideNode:
    """``<main name>_<suffix>`` in the main node's namespace and context; ``name(x)``
    is the main node's ``~/x``."""

    def __init__(self, main: Node, suffix: str):
        self.base = main.get_fully_qualified_name()
        self.node = Node(f"{main.get_name()}_{suffix}", namespace=main.get_namespace(), context=main.context,
                         use_global_arguments=False, start_parameter_services=False)
        self.executor = SingleThreadedExecutor(context=main.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name=suffix, daemon=True)
        self._thread.start()

    def name(self, relative: str) -> str:
        return f"{self.base}/{relative}"

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except ExternalShutdownException:
            pass

    def destroy(self) -> None:
        self.executor.shutdown(timeout_sec=2.0)
        self._thread.join(timeout=2.0)
        self.node.destroy_node()
