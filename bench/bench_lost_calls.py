"""Calls lost with 50 clients: 5 client processes x 10 threads, each thread a
client node of its own calling check_pose and solve_ik back to back, against
`cdpr-workspace serve` in its own process.  A call with no answer after 10 s
counts as lost (by default; it is then sent again, so the run goes on); the bench prints
calls made, answered, lost.  LOST_AFTER=60 (environment) waits 60 s instead of
10 before counting a call lost, to tell a slow answer from a lost one.
The clients use CLIENT_QOS (cdpr_workspace/ros/qos.py); CLIENT_HISTORY=default
gives them rclpy's default response history (KEEP_LAST 10) instead, the one
that loses answers when many clients' answers reach every client.
Run: .venv/bin/python bench/bench_lost_calls.py [SECONDS]   (default 45)
"""

from __future__ import annotations

import multiprocessing
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import test.conftest  # noqa: E402,F401  (reserves this run's ROS domain)

import numpy as np  # noqa: E402

from bench_concurrency import load  # noqa: E402
from bench_ik import machine  # noqa: E402
from test.support.ros_fixtures import ClientThread  # noqa: E402

PROCESSES, THREADS = 5, 10
#: A call is counted lost when it has no answer after this long [s] (then sent again).
WAIT = float(os.environ.get("LOST_AFTER", "10"))
DEFAULT_HISTORY = os.environ.get("CLIENT_HISTORY") == "default"


def requests(k: int):
    """check_pose and solve_ik in turn at random poses near the start pose (bench_concurrency's)."""
    return load(k, np.random.default_rng(k))


def client_process(k: int, seconds: float, queue) -> None:
    stop = threading.Event()
    from rclpy.qos import qos_profile_services_default

    from cdpr_workspace.ros.qos import CLIENT_QOS

    qos = qos_profile_services_default if DEFAULT_HISTORY else CLIENT_QOS
    threads = [ClientThread(f"lost_calls_{k}_{t}", requests(100 * k + t), stop, resend_after=WAIT, qos_profile=qos)
               for t in range(THREADS)]
    for t in threads:
        t.start()
    time.sleep(seconds)
    stop.set()
    for t in threads:
        t.join(timeout=120)
    latencies = [lat for t in threads for _, lat, _ in t.results]
    queue.put((sum(len(t.results) for t in threads), sum(t.resent for t in threads),
               [t.trace for t in threads if t.error], sum(t.resent_first for t in threads), latencies))


def main(seconds: float) -> None:
    print(f"machine: {machine()}; {PROCESSES} processes x {THREADS} client threads for {seconds:g} s, "
          f"client response history {'rclpy default (KEEP_LAST 10)' if DEFAULT_HISTORY else 'CLIENT_QOS (KEEP_ALL)'}, "
          f"a call counted lost after {WAIT:g} s")
    node = subprocess.Popen([sys.executable, "-m", "cdpr_workspace.cli", "serve", "--ros-args", "-r",
                             "__node:=cdpr_workspace"], stderr=subprocess.DEVNULL)
    try:
        time.sleep(3.0)
        ctx = multiprocessing.get_context("spawn")
        queue = ctx.Queue()
        procs = [ctx.Process(target=client_process, args=(k, seconds, queue)) for k in range(PROCESSES)]
        for p in procs:
            p.start()
        results = [queue.get(timeout=seconds + 300) for _ in procs]
        for p in procs:
            p.join(timeout=60)
        answered = sum(r[0] for r in results)
        lost = sum(r[1] for r in results)
        errors = [e for r in results for e in r[2]]
        first = sum(r[3] for r in results)
        lat = np.array([x for r in results for x in r[4]])
        print(f"latency of answered calls: p50 {np.median(lat):.2f} s, p99 {np.percentile(lat, 99):.2f} s, "
              f"max {lat.max():.2f} s")
        print(f"calls answered {answered}, lost (no answer within {WAIT:g} s, sent again) {lost}, of which a "
              f"client's first call to a service {first}, "
              f"calls/s {answered / seconds:.0f}")
        for trace in errors:
            print(f"client error:\n{trace}")
    finally:
        node.terminate()
        node.wait(timeout=30)


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 45.0)
