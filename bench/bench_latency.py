"""check_pose round trip, one client, one host: the node is `cdpr-workspace serve`
in its own process, the client calls check_pose at random poses within 0.5 m of
(3, 8, 2) m without a seed (the answer depends on the request alone; about half
are out), and along a path of 1 cm steps with the last solution as an explicit
seed (a controller on a path), each with the client spinning rclpy's SingleThreadedExecutor,
rclpy.experimental.EventsExecutor, or no executor at all (direct: send, then
wait on a wait set holding the one client, as a synchronous C++ client does);
and the round trip of an empty answer from a trivial server (the floor of
rclpy and Fast DDS) with a spinning and a direct client, the latter just before
and after each of its check_pose runs (this machine's noise moves the floor by
up to 2x from run to run).  Each line gives the answers' mix of conditions and,
where some are out, the percentiles of the reachable ones: an out pose is
decided by solve_ik's 200-start search (45-65 ms).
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
from test.support.ros_fixtures import Running, spin_until_done  # noqa: E402
from test.support.ros_fixtures import pose  # noqa: E402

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


class _Requests:
    """The check_pose requests of one mode, call after call.  ``path`` false:
    random poses within 0.5 m of (3, 8, 2) m, no seed (about half are out).
    ``path`` true: a controller on a path, 1 cm steps of a random walk from
    (3, 8, 2) m that steps back to its last reachable pose after an out one, each
    call seeded with the last reachable answer's solution."""

    def __init__(self, rng, path: bool):
        self.rng, self.path = rng, path
        self.here = self.last_in = np.array([3.0, 8.0])
        self.seed = None

    def next(self):
        if self.path:
            step = self.rng.normal(size=2)
            self.here = self.last_in + 0.01 * step / np.linalg.norm(step)
        else:
            self.here = np.array([3.0, 8.0]) + self.rng.uniform(-0.5, 0.5, 2)
        req = CheckPose.Request(pose=pose(float(self.here[0]), float(self.here[1]), 2.0))
        if self.path and self.seed is not None:
            req.use_seed, req.seed = True, self.seed
        return req

    def answered(self, answer) -> None:
        if answer.reachable:
            self.last_in, self.seed = self.here, answer.solution


def _round_trips(call, calls: int, requests: _Requests, warm_up: int = 20) -> tuple[np.ndarray, list[str]]:
    """Round trips [ms] of ``calls`` calls (``warm_up`` more first, not counted)
    and the answers' conditions, in call order."""
    latencies, conditions = [], []
    for k in range(calls + warm_up):
        req = requests.next()
        t0 = time.perf_counter()
        answer = call(req)
        dt = time.perf_counter() - t0
        if k >= warm_up:
            latencies.append(dt)
            conditions.append(answer.condition)
        requests.answered(answer)
    return np.array(latencies) * 1e3, conditions


def _bracketed(check, floor, calls: int, rng, path: bool):
    """check_pose round trips with empty answers (the floor) just before and just
    after them: this machine's noise moves the floor by up to 2x from run to run,
    and what the node adds is the difference.  (Alternating short blocks of the
    two instead slows both: each process finds its caches cold.)  Returns
    (check_pose as _round_trips, floor before and after [ms])."""
    half = max(1, calls // 2)
    before = _round_trips(floor, half, _Requests(rng, False))[0]
    measured = _round_trips(check, calls, _Requests(rng, path))
    after = _round_trips(floor, half, _Requests(rng, False))[0]
    return measured, (before, after)


MODES = {False: "random poses, no seed", True: "path of 1 cm steps, seeded"}


def _print(what: str, measured: tuple[np.ndarray, list[str]], floor: tuple | None = None) -> None:
    """One line: percentiles, the answers' mix, and where some were out, the
    percentiles of the reachable ones (an out pose pays solve_ik's multi-start
    search); with ``floor``, the empty answers' p50 just before and after."""
    ms, conditions = measured
    counts = Counter(conditions)
    mix = ", ".join(f"{n} {c or 'empty'}" for c, n in sorted(counts.items(), key=lambda item: -item[1]))
    line = (f"{what}: p50 {np.percentile(ms, 50):.2f} ms, p99 {np.percentile(ms, 99):.2f} ms, "
            f"max {ms.max():.2f} ms over {ms.size} calls (answers: {mix})")
    reachable = ms[np.array(conditions) == "none"]
    if 0 < reachable.size < ms.size:
        line += f"; reachable ones p50 {np.percentile(reachable, 50):.2f} ms, p99 {np.percentile(reachable, 99):.2f} ms"
    if floor is not None:
        line += f"; floor p50 {np.percentile(floor[0], 50):.2f} ms before, {np.percentile(floor[1], 50):.2f} ms after"
    print(line)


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
                   _round_trips(_call_spinning(trivial, client.client_executor), calls, _Requests(rng, False)))
            for kind in ("single", "events"):
                executor = _executor(kind, client)
                for path in (False, True):
                    _print(f"check_pose, client executor {kind}, {MODES[path]}",
                           _round_trips(_call_spinning(cli, executor), calls, _Requests(rng, path)))
            executor.remove_node(client.client_node)
            direct_floor = _call_direct(trivial, client.client_context)
            for path in (False, True):
                _print(f"check_pose, client direct, {MODES[path]}",
                       *_bracketed(_call_direct(cli, client.client_context), direct_floor, calls, rng, path))
        finally:
            floor.terminate()
            floor.wait(timeout=30)
        client.client_node.destroy_client(cli)
    finally:
        client.stop()
        node.terminate()
        node.wait(timeout=30)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 1000)
