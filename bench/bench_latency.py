"""check_pose round trip, one client, one host: the node is `cdpr-workspace serve`
in its own process, the client calls check_pose at random poses within 0.5 m of
(3, 8, 2) m, without a seed (the answer depends on the request alone) and with
the previous answer's solution as an explicit seed (a controller on a path),
each with the client spinning rclpy's SingleThreadedExecutor and
rclpy.experimental.EventsExecutor; first the round trip of an empty answer
from a trivial server (the floor of rclpy and Fast DDS).
Run: .venv/bin/python bench/bench_latency.py [CALLS]   (default 1000 per mode)
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import test.conftest  # noqa: E402,F401  (reserves this run's ROS domain)

import numpy as np  # noqa: E402

from bench_ik import machine  # noqa: E402
from test.ros_fixtures import Running, spin_until_done  # noqa: E402
from test.test_node import pose  # noqa: E402

from cdpr_workspace.ros.qos import CLIENT_QOS  # noqa: E402
from cdpr_workspace_msgs.srv import CheckPose  # noqa: E402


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


def _round_trips(cli, executor, calls: int, rng, seeded: bool) -> np.ndarray:
    """Round trips [ms] of ``calls`` check_pose calls near (3, 8, 2) m (20 more
    first, as warm-up); ``seeded``: each with the previous answer's solution."""
    latencies, seed = [], None
    for k in range(calls + 20):
        x, y = 3.0 + rng.uniform(-0.5, 0.5), 8.0 + rng.uniform(-0.5, 0.5)
        req = CheckPose.Request(pose=pose(x, y, 2.0))
        if seeded and seed is not None:
            req.use_seed, req.seed = True, seed
        t0 = time.perf_counter()
        future = cli.call_async(req)
        spin_until_done(executor, future, 10.0)
        dt = time.perf_counter() - t0
        if k >= 20:
            latencies.append(dt)
        seed = future.result().solution
    return np.array(latencies) * 1e3


def _print(what: str, ms: np.ndarray) -> None:
    print(f"{what}: p50 {np.percentile(ms, 50):.2f} ms, p99 {np.percentile(ms, 99):.2f} ms, "
          f"max {ms.max():.2f} ms over {ms.size} calls")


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
                   _round_trips(trivial, client.client_executor, calls, rng, False))
        finally:
            floor.terminate()
            floor.wait(timeout=30)
        for kind in ("single", "events"):
            executor = _executor(kind, client)
            for seeded in (False, True):
                _print(f"check_pose, client executor {kind}, {'seed' if seeded else 'no seed'}",
                       _round_trips(cli, executor, calls, rng, seeded))
        client.client_node.destroy_client(cli)
    finally:
        client.stop()
        node.terminate()
        node.wait(timeout=30)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 1000)
