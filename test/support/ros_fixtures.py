"""In-process ROS fixtures: the node under test spun by a multi-threaded executor
in a daemon thread, a client node in its own context (ROS_ON_PYPI.md pattern)."""

from __future__ import annotations

import threading
import time
import traceback

import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.context import Context  # noqa: E402
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from geometry_msgs.msg import Pose  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402

from cdpr_workspace.ros.node import WorkspaceNode  # noqa: E402
from cdpr_workspace.ros.qos import CLIENT_QOS, action_services  # noqa: E402
from cdpr_workspace_msgs.action import ComputeCrossSection  # noqa: E402


def spin_until_done(executor, future, timeout: float) -> None:
    """spin_until_future_complete, then run the done-callback tasks it leaves queued.

    rclpy (Jazzy) queues a task per done callback of the future; the executor
    returns as soon as the future is done and those tasks stay in its list,
    which every later spin walks: without this, a client's calls get slower
    linearly (measured: 12 ms per call after 500 calls, 176 ms after 3000).
    """
    executor.spin_until_future_complete(future, timeout_sec=timeout)
    for _ in range(4):
        executor.spin_once(timeout_sec=0)


class Running:
    """A WorkspaceNode spinning in a thread, and a client node to call it
    (``client_only()``: the client node alone, for a node in another process)."""

    def __init__(self, parameters: dict | None = None, record_directory=None, *, serve: bool = True,
                 name: str = "cdpr_workspace"):
        self.node = None
        self.name = name  # remapped node name: tests that change the node's state get their own
        if serve:
            self.context = Context()
            rclpy.init(context=self.context)
            overrides = [Parameter(k, value=v) for k, v in (parameters or {}).items()]
            self.node = WorkspaceNode(context=self.context, parameter_overrides=overrides,
                                      record_directory=record_directory,
                                      cli_args=["--ros-args", "-r", f"__node:={name}"])
            self.executor = MultiThreadedExecutor(num_threads=4, context=self.context)
            self.executor.add_node(self.node)
            self.thread = threading.Thread(target=self.executor.spin, daemon=True)
            self.thread.start()
        self.client_context = Context()
        rclpy.init(context=self.client_context)
        self.client_node = Node("test_client", context=self.client_context)
        self.client_executor = SingleThreadedExecutor(context=self.client_context)
        self.client_executor.add_node(self.client_node)
        self.clients = []

    @classmethod
    def client_only(cls) -> "Running":
        return cls(serve=False)

    def call(self, srv_type, name, request, timeout=60.0):
        return self.call_raw(srv_type, f"/{self.name}/{name}", request, timeout)

    def call_raw(self, srv_type, full_name, request, timeout=60.0):
        """Call the service ``full_name`` (waiting up to ``timeout`` for it to appear)."""
        client = self.client_node.create_client(srv_type, full_name, qos_profile=CLIENT_QOS)
        self.clients.append(client)
        assert client.wait_for_service(timeout_sec=timeout), f"service {full_name} not available"
        time.sleep(SETTLE)
        future = client.call_async(request)
        spin_until_done(self.client_executor, future, timeout)
        assert future.done(), f"{full_name} did not answer within {timeout} s"
        return future.result()

    def client(self, srv_type, name):
        client = self.client_node.create_client(srv_type, f"/{self.name}/{name}", qos_profile=CLIENT_QOS)
        assert client.wait_for_service(timeout_sec=10.0), f"service {name} not available"
        self.clients.append(client)
        return client

    def wait_for(self, predicate, timeout=10.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.client_executor.spin_once(timeout_sec=0.05)
            if predicate():
                return True
        return False

    def stop(self):
        # Order matters, or the process aborts (ROS_ON_PYPI.md).
        for client in self.clients:
            self.client_node.destroy_client(client)
        self.client_executor.shutdown()
        self.client_node.destroy_node()
        rclpy.shutdown(context=self.client_context)
        if self.node is None:
            return
        # As serve does on SIGTERM: running sections stop, queued ones are refused.
        self.node.shutting_down.set()
        end = time.monotonic() + 10.0
        while self.node.long_work.in_flight and time.monotonic() < end:
            time.sleep(0.02)
        self.node.close()
        self.executor.shutdown(timeout_sec=5.0)
        self.thread.join(timeout=5.0)
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


#: A new client waits this long after wait_for_service before its first call:
#: with Fast DDS the server's response writer can match the client's response
#: reader later than wait_for_service sees the request path, and a response sent
#: before that is lost (seen under full CPU load: 2 of 2800 calls).
SETTLE = 0.2
#: A call with no answer after this long is sent again (counted in ``resent``).
RESEND_AFTER = 10.0


class ClientThread(threading.Thread):
    """A client with its own context, calling ``requests()`` (an iterator of
    (srv_type, service name, request)) until it ends or ``stop`` is set;
    records (service, latency [s], response) and how many calls were resent."""

    def __init__(self, name: str, requests, stop: threading.Event | None = None, resend_after: float = RESEND_AFTER,
                 qos_profile=CLIENT_QOS, executor_type=SingleThreadedExecutor):
        super().__init__(daemon=True)
        self.qos_profile = qos_profile
        self.executor_type = executor_type  # e.g. rclpy.experimental.EventsExecutor
        self.node_name, self.requests, self.stop = name, requests, stop or threading.Event()
        self.resend_after = resend_after
        self.results: list[tuple[str, float, object]] = []
        self.resent = 0
        self.resent_first = 0  # of which a client's first call to a service (discovery not settled)
        self.error: BaseException | None = None
        self.trace = ""

    def run(self):
        context = Context()
        rclpy.init(context=context)
        node = Node(self.node_name, context=context)
        executor = self.executor_type(context=context)
        executor.add_node(node)
        clients = {}
        try:
            for srv_type, service, request in self.requests:
                if self.stop.is_set():
                    break
                first = service not in clients
                if first:
                    clients[service] = node.create_client(srv_type, f"/cdpr_workspace/{service}", qos_profile=self.qos_profile)
                    assert clients[service].wait_for_service(timeout_sec=10.0)
                    time.sleep(SETTLE)
                t0 = time.perf_counter()
                for attempt in range(3):
                    future = clients[service].call_async(request)
                    spin_until_done(executor, future, self.resend_after if attempt < 2 else 60.0)
                    if future.done():
                        break
                    clients[service].remove_pending_request(future)
                    self.resent += 1
                    self.resent_first += first and attempt == 0
                assert future.done(), f"{service} did not answer, sent 3 times"
                self.results.append((service, time.perf_counter() - t0, future.result()))
        except BaseException as error:  # reported by the test
            self.error = error
            self.trace = traceback.format_exc()
        finally:
            for client in clients.values():
                node.destroy_client(client)
            executor.shutdown()
            node.destroy_node()
            rclpy.shutdown(context=context)


def pose(x, y, z, q=(0.0, 0.0, 0.0, 1.0)):
    p = Pose()
    p.position.x, p.position.y, p.position.z = x, y, z
    p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = q
    return p


def goal(alpha: float, conditions=("tension", "ground")) -> ComputeCrossSection.Goal:
    g = ComputeCrossSection.Goal()
    g.alpha = alpha
    g.conditions = list(conditions)
    return g


class ActionCall:
    """One goal sent through an ActionClient of the running fixture's client node."""

    def __init__(self, running: Running, g):
        self.running = running
        self.client = ActionClient(running.client_node, ComputeCrossSection, f"/{running.name}/compute_cross_section",
                                   **action_services(CLIENT_QOS))
        assert self.client.wait_for_server(timeout_sec=10.0)
        self.feedback: list[tuple[float, object]] = []
        sent = self.client.send_goal_async(g, feedback_callback=lambda m: self.feedback.append(
            (time.monotonic(), m.feedback)))
        spin_until_done(running.client_executor, sent, 10.0)
        self.handle = sent.result()
        assert self.handle.accepted
        self.result_future = self.handle.get_result_async()

    def wait(self, timeout=120.0):
        spin_until_done(self.running.client_executor, self.result_future, timeout)
        assert self.result_future.done(), "no result"
        return self.result_future.result()

    def spin_until(self, predicate, timeout=30.0) -> bool:
        return self.running.wait_for(predicate, timeout)

    def destroy(self):
        self.client.destroy()
