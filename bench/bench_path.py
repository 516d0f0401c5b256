"""Controllers' interfaces, measured (issue: paths, FK, streaming).

1. check_path offline: sub-steps per second along a 20 m path at z = 2 m inside
   MARIONET-CRANE's workspace (back and forth between x = 1.2 and 2.9 m at y = 8 m,
   1 cm sub-steps, conditions tension and ground), kernels warm, best of 5.
2. solve_fk from a guess about 5 cm and 0.01 rad away: microseconds per solve
   (median over 200 poses near (3, 8, 2) m), and the share solved by the compiled
   Newton alone.
3. ~/check_path with 1 000 waypoints (the 20 m path, every 2 cm): round-trip p50
   and p99 over 50 calls, node in its own process (`cdpr-workspace serve`).
4. Streaming: publish ~/query -> receive ~/reachability at 100 Hz (BENCH_RATE),
   1 000 queries along a 0.5 m line: p50, p99 and max latency, all answered?  And
   the streaming step alone, in a busy loop and with pauses between queries.
   BENCH_NODE="/path/to/script.py" runs the node through that script (profiling).
5. The floor: an rclpy node that republishes what it gets, same pacing.

Run: .venv/bin/python bench/bench_path.py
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
from cdpr_workspace import solve_ik  # noqa: E402
from cdpr_workspace.kinematics.fk import _compiled, solve_fk  # noqa: E402
from cdpr_workspace.reach.path import PathRequest, check_path  # noqa: E402
from cdpr_workspace.model.pose import rpy_to_matrix  # noqa: E402
from cdpr_workspace.model.robot import load_robot  # noqa: E402

CONDITIONS = ("tension", "ground")


def twenty_metres(spacing: float) -> np.ndarray:
    """Back and forth between x = 2.9 and 1.2 m at (y, z) = (8, 2) m, inside the
    workspace of tension and ground (its edges there: x = 0.99 and 3.07 m), 12
    legs: 20.4 m in all."""
    leg = np.arange(0.0, 1.7, spacing)
    xs = np.concatenate([2.9 - leg if k % 2 == 0 else 1.2 + leg for k in range(12)] + [[2.9]])
    return np.c_[xs, np.full(xs.size, 8.0), np.full(xs.size, 2.0)]


def offline(robot) -> None:
    points = twenty_metres(0.5)
    request = PathRequest(points, conditions=CONDITIONS, step=0.01)
    check_path(robot, request)  # warm
    best, result = np.inf, None
    for _ in range(5):
        t0 = time.perf_counter()
        result = check_path(robot, request)
        best = min(best, time.perf_counter() - t0)
    n = result.stats["substeps"]
    print(f"check_path offline: {result.stats['arc_length']:.1f} m, {len(points)} waypoints, {n} sub-steps "
          f"({result.stats['newton_iterations']} Newton iterations) in {best * 1e3:.1f} ms: "
          f"{n / best:,.0f} sub-steps/s; reachable: {result.ok}")


def fk(robot) -> None:
    rng = np.random.default_rng(3)
    times, kernel, alone, reached, n = [], [], 0, 0, 0
    while n < 200:
        p = np.array([3.0, 8.0, 2.0]) + rng.uniform(-0.5, 0.5, 3) * [1, 1, 0.5]
        rpy = rng.uniform(-0.05, 0.05, 3)
        found = solve_ik(robot, p, rpy)
        if not found or found[0].flags:
            continue
        n += 1
        guess, turned = p + rng.normal(0.0, 0.05 / np.sqrt(3), 3), rpy_to_matrix(rpy + rng.normal(0, 0.01, 3))
        t0 = time.perf_counter()
        alone += _compiled(robot, found[0].rest_length, guess, turned, None) is not None
        kernel.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        got = solve_fk(robot, found[0].rest_length, guess, turned)
        times.append(time.perf_counter() - t0)
        reached += bool(got) and np.linalg.norm(got[0].position - p) < 1e-9
    us = np.array(times) * 1e6
    print(f"solve_fk from 5 cm: the compiled solve median {np.median(kernel) * 1e6:.0f} us; the whole call median "
          f"{np.median(us):.0f} us, p90 {np.percentile(us, 90):.0f} us; compiled Newton alone reached {alone}/{n}; "
          f"pose recovered to 1e-9 m: {reached}/{n}")


def idle_gaps(robot) -> None:
    """The same streaming step with and without idle time between queries: on this
    machine a step after a 10 ms pause costs several times a step in a busy loop."""
    from cdpr_workspace.reach.path import Follower

    follower = Follower(robot, CONDITIONS)
    xs = np.linspace(3.0, 2.5, 400)
    for pause in (0.0, 0.001, 0.01):
        follower.reset()
        times = []
        for x in xs:
            t0 = time.perf_counter()
            follower.query(np.array([x, 8.0, 2.0]), np.eye(3))
            times.append(time.perf_counter() - t0)
            if pause:
                time.sleep(pause)
        print(f"Follower.query with {pause * 1e3:g} ms pauses: median {np.median(times[5:]) * 1e6:.0f} us")


def ros(calls: int = 50, queries: int = 1000) -> None:
    from cdpr_workspace_msgs.msg import Reachability
    from cdpr_workspace.ros.qos import CLIENT_QOS
    from cdpr_workspace_msgs.srv import CheckPath
    from test.support.ros_fixtures import Running, spin_until_done
    from test.support.ros_fixtures import pose

    node = subprocess.Popen([sys.executable, *os.environ.get("BENCH_NODE", "-m cdpr_workspace.cli").split(), "serve",
                             "--ros-args", "-r", "__node:=path_bench", "-p", "compute_on_start:=false"],
                            stderr=None if os.environ.get("BENCH_NODE") else subprocess.DEVNULL)
    client = Running.client_only()
    try:
        cli = client.client_node.create_client(CheckPath, "/path_bench/check_path", qos_profile=CLIENT_QOS)
        assert cli.wait_for_service(timeout_sec=60.0)
        time.sleep(0.5)
        points = twenty_metres(0.02)
        request = CheckPath.Request(poses=[pose(*p) for p in points[:1000]], conditions=list(CONDITIONS))
        latencies = []
        for k in range(calls + 3):
            t0 = time.perf_counter()
            future = cli.call_async(request)
            spin_until_done(client.client_executor, future, 30.0)
            if k >= 3:
                latencies.append(time.perf_counter() - t0)
        response = future.result()
        ms = np.array(latencies) * 1e3
        print(f"~/check_path, {len(request.poses)} waypoints ({response.substeps} sub-steps, "
              f"{response.seconds * 1e3:.1f} ms of compute): round trip p50 {np.percentile(ms, 50):.1f} ms, "
              f"p99 {np.percentile(ms, 99):.1f} ms over {calls} calls")
        client.client_node.destroy_client(cli)

        period = 1.0 / float(os.environ.get("BENCH_RATE", "100"))
        xs = np.linspace(3.0, 2.5, queries)
        lat, answered = paced_round_trips(client, Reachability, "/path_bench/reachability", "/path_bench/query",
                                          [pose(x, 8.0, 2.0) for x in xs], period)
        print(f"streaming at {1 / period:g} Hz: {answered}/{queries} answered; ~/query -> ~/reachability p50 "
              f"{np.percentile(lat, 50):.2f} ms, p99 {np.percentile(lat, 99):.2f} ms, max {lat.max():.2f} ms")
    finally:
        client.stop()
        node.terminate()
        node.wait(timeout=30)


def paced_round_trips(client, answer_type, answer_topic: str, query_topic: str, poses, period: float):
    """Publish one PoseStamped per pose every ``period`` seconds (stamp.sec = its
    number) and time each until the answer with that stamp arrives; (latencies
    [ms] of the answered ones, how many were answered)."""
    from geometry_msgs.msg import PoseStamped

    from cdpr_workspace.ros.stream import STREAM_QOS

    node = client.client_node
    received, sent = {}, {}
    sub = node.create_subscription(answer_type, answer_topic,
                                   lambda m: received.setdefault(m.header.stamp.sec, time.perf_counter()), STREAM_QOS)
    pub = node.create_publisher(PoseStamped, query_topic, STREAM_QOS)
    assert client.wait_for(lambda: pub.get_subscription_count() > 0 and sub.get_publisher_count() > 0, 30.0)
    client.wait_for(lambda: False, timeout=0.5)
    t_next = time.perf_counter()
    for k, p in enumerate(poses, start=1):
        msg = PoseStamped()
        msg.pose = p
        msg.header.stamp.sec = k
        while time.perf_counter() < t_next:
            client.client_executor.spin_once(timeout_sec=max(0.0, t_next - time.perf_counter()))
        sent[k] = time.perf_counter()
        pub.publish(msg)
        t_next += period
    client.wait_for(lambda: len(received) >= len(poses), timeout=10.0)
    node.destroy_subscription(sub)
    node.destroy_publisher(pub)
    return np.array([received[k] - sent[k] for k in sent if k in received]) * 1e3, len(received)


def echo_server() -> None:
    """A node that republishes every PoseStamped it gets: the floor of any rclpy
    answer to a topic, with nothing computed."""
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from cdpr_workspace.ros.stream import STREAM_QOS

    rclpy.init()
    node = Node("echo_bench")
    publisher = node.create_publisher(PoseStamped, "/echo_bench/out", STREAM_QOS)
    node.create_subscription(PoseStamped, "/echo_bench/in", publisher.publish, STREAM_QOS)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except KeyboardInterrupt:
        pass


def echo(queries: int = 500) -> None:
    from geometry_msgs.msg import PoseStamped

    from test.support.ros_fixtures import Running
    from test.support.ros_fixtures import pose

    server = subprocess.Popen([sys.executable, __file__, "--echo-server"], stderr=subprocess.DEVNULL)
    client = Running.client_only()
    try:
        lat, answered = paced_round_trips(client, PoseStamped, "/echo_bench/out", "/echo_bench/in",
                                          [pose(0.0, 0.0, 0.0)] * queries, 0.01)
        print(f"rclpy echo (nothing computed) at 100 Hz, two processes: p50 {np.percentile(lat, 50):.2f} ms, "
              f"p99 {np.percentile(lat, 99):.2f} ms ({answered}/{queries})")
    finally:
        client.stop()
        server.terminate()
        server.wait(timeout=30)


def main() -> None:
    if "--echo-server" in sys.argv:
        return echo_server()
    print(f"machine: {machine()}; ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']}")
    robot = load_robot()
    offline(robot)
    fk(robot)
    idle_gaps(robot)
    ros()
    echo()


if __name__ == "__main__":
    main()
