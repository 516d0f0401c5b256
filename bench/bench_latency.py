"""check_pose round trip, one client, one host: the node is `cdpr-workspace serve`
in its own process, the client calls check_pose at random poses within 0.5 m of
(3, 8, 2) m without a seed (the answer depends on the request alone; about half
are out), and along a path of 1 cm steps with the last solution as an explicit
seed (a controller on a path), each with the client spinning rclpy's SingleThreadedExecutor,
rclpy.experimental.EventsExecutor, or no executor at all (direct: send, then
wait on a wait set holding the one client, as a synchronous C++ client does);
first the round trip of an empty answer from a trivial server (the floor of
rclpy and Fast DDS) with a spinning and a direct client.  Each line gives the
answers' mix of conditions.
Run: .venv/bin/python bench/bench_latency.py [CALLS]   (default 1000 per mode)
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import test.conftest  # noqa: E402,F401  (reserves this run's ROS domain)

import numpy as np  # noqa: E402

from bench_ik import machine  # noqa: E402
from test.ros_fixtures import Running, spin_until_done  # noqa: E402
from test.test_node import pose  # noqa: E402

from cdpr_workspace.ros.qos import CLIENT_QOS  # noqa: E402
from cdpr_workspace_msgs.srv import CheckPose  # noqa: E402
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy  # noqa: E402


def _executor(kind: str, client: Running):
    """The client node's executor: rclpy's SingleThreadedExecutor (Running's own)
    or rclpy.experimental.EventsExecutor (the C++ event queue)."""
    if kind == "single":
        return client.client_executor
    from rclpy.experimental import EventsExecutor

    client.client_executor.remove_node(client.client_node)
    executor = EventsExecutor(context=client.client_context)
    executor.add_node(client.client_node)
    return executor


#: A server that answers check_pose with an empty response at once: the round
#: trip of rclpy and Fast DDS alone, the floor under any check_pose.
TRIVIAL_SERVER = """
import rclpy
from rclpy.executors import SingleThreadedExecutor
from cdpr_workspace_msgs.srv import CheckPose
rclpy.init()
node = rclpy.create_node("latency_floor")
node.create_service(CheckPose, "/latency_floor/check_pose", lambda request, response: response)
executor = SingleThreadedExecutor()
executor.add_node(node)
executor.spin()
"""


def _call_spinning(cli, executor):
    """A call the usual way: call_async, then spin the client's executor until
    the future is done."""
    def call(request):
        future = cli.call_async(request)
        spin_until_done(executor, future, 10.0)
        if not future.done():
            raise TimeoutError(f"no answer from {cli.srv_name} within 10 s")
        return future.result()
    return call


def _call_direct(cli, context):
    """A call with no executor: send the request, then wait on a wait set holding
    this one client and take the answer (what a C++ controller's synchronous call
    costs, as near as Python gets; the client node must not be in an executor)."""
    wait_set = _rclpy.WaitSet(0, 0, 0, 1, 0, 0, context.handle)

    def call(request):
        with cli.handle:
            sequence = cli.handle.send_request(request)
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            wait_set.clear_entities()
            wait_set.add_client(cli.handle)
            wait_set.wait(int(1e9))
            header, response = cli.handle.take_response(cli.srv_type.Response)
            if header is not None and header.request_id.sequence_number == sequence:
                return response
        raise TimeoutError(f"no answer from {cli.srv_name} within 10 s")
    return call


def _round_trips(call, calls: int, rng, path: bool) -> tuple[np.ndarray, Counter]:
    """Round trips [ms] of ``calls`` check_pose calls (20 more first, as warm-up),
    and the answers' conditions.  ``path`` false: random poses within 0.5 m of
    (3, 8, 2) m, no seed (about half are out).  ``path`` true: a controller on a
    path, 1 cm steps of a random walk from (3, 8, 2) m that steps back to its last
    reachable pose after an out one, each call seeded with the last solution."""
    latencies, conditions = [], Counter()
    here = last_in = np.array([3.0, 8.0])
    seed = None
    for k in range(calls + 20):
        if path:
            step = rng.normal(size=2)
            here = last_in + 0.01 * step / np.linalg.norm(step)
        else:
            here = np.array([3.0, 8.0]) + rng.uniform(-0.5, 0.5, 2)
        req = CheckPose.Request(pose=pose(float(here[0]), float(here[1]), 2.0))
        if path and seed is not None:
            req.use_seed, req.seed = True, seed
        t0 = time.perf_counter()
        answer = call(req)
        dt = time.perf_counter() - t0
        if k >= 20:
            latencies.append(dt)
            conditions[answer.condition] += 1
        if answer.reachable:
            last_in, seed = here, answer.solution
    return np.array(latencies) * 1e3, conditions


MODES = {False: "random poses, no seed", True: "path of 1 cm steps, seeded"}


def _print(what: str, measured: tuple[np.ndarray, Counter]) -> None:
    ms, conditions = measured
    mix = ", ".join(f"{n} {c or 'empty'}" for c, n in sorted(conditions.items(), key=lambda item: -item[1]))
    print(f"{what}: p50 {np.percentile(ms, 50):.2f} ms, p99 {np.percentile(ms, 99):.2f} ms, "
          f"max {ms.max():.2f} ms over {ms.size} calls (answers: {mix})")


def main(calls: int) -> None:
    print(f"machine: {machine()}; ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']}")
    node = subprocess.Popen([sys.executable, "-m", "cdpr_workspace.cli", "serve", "--ros-args", "-r",
                             "__node:=latency_node"], stderr=subprocess.DEVNULL)
    client = Running.client_only()
    try:
        cli = client.client_node.create_client(CheckPose, "/latency_node/check_pose", qos_profile=CLIENT_QOS)
        assert cli.wait_for_service(timeout_sec=60.0)
        time.sleep(0.5)
        rng = np.random.default_rng(0)
        floor = subprocess.Popen([sys.executable, "-c", TRIVIAL_SERVER], stderr=subprocess.DEVNULL)
        try:
            trivial = client.client_node.create_client(CheckPose, "/latency_floor/check_pose", qos_profile=CLIENT_QOS)
            assert trivial.wait_for_service(timeout_sec=60.0)
            time.sleep(0.5)
            _print("empty answer (rclpy + Fast DDS alone), client executor single",
                   _round_trips(_call_spinning(trivial, client.client_executor), calls, rng, False))
            client.client_executor.remove_node(client.client_node)
            _print("empty answer (rclpy + Fast DDS alone), client direct",
                   _round_trips(_call_direct(trivial, client.client_context), calls, rng, False))
            client.client_executor.add_node(client.client_node)
        finally:
            floor.terminate()
            floor.wait(timeout=30)
        for kind in ("single", "events"):
            executor = _executor(kind, client)
            for path in (False, True):
                _print(f"check_pose, client executor {kind}, {MODES[path]}",
                       _round_trips(_call_spinning(cli, executor), calls, rng, path))
        executor.remove_node(client.client_node)
        for path in (False, True):
            _print(f"check_pose, client direct, {MODES[path]}",
                   _round_trips(_call_direct(cli, client.client_context), calls, rng, path))
        client.client_node.destroy_client(cli)
    finally:
        client.stop()
        node.terminate()
        node.wait(timeout=30)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 1000)
