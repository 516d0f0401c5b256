"""Latency of check_pose and solve_ik under load: 8 clients, each a process of
its own as controllers would be, calling them while cross-sections run back to
back, against the same 8 clients without the sections.  The node is
`cdpr-workspace serve` in its own process (its default single-threaded
executor; sections on their own pool).
Run: [BENCH_ONLY=check_pose] [BENCH_SEED=1] [BENCH_CLIENTS=8] [BENCH_EXECUTOR=events] .venv/bin/python bench/bench_concurrency.py [SECONDS]   (default 20 per phase)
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
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
import test.conftest  # noqa: E402,F401  (a ROS domain of this run's own, never the environment's)

import numpy as np  # noqa: E402

from bench_ik import machine  # noqa: E402
from test.support.ros_fixtures import ClientThread  # noqa: E402
from test.support.ros_fixtures import pose  # noqa: E402

from cdpr_workspace_msgs.srv import CheckPose, ComputeCrossSection, SolveIK  # noqa: E402

CLIENTS = int(os.environ.get("BENCH_CLIENTS", "8"))


#: BENCH_ONLY=check_pose: the clients call check_pose alone (the issue's
#: throughput target); by default they alternate check_pose and solve_ik (whose
#: first-solution search near the border can take 100 ms).
ONLY = os.environ.get("BENCH_ONLY", "")
#: BENCH_SEED=1: each check_pose passes the solution of the client's previous
#: answer as its seed (a controller following a path); default: no seed.
SEEDED = os.environ.get("BENCH_SEED", "") == "1"
#: BENCH_EXECUTOR=events: the clients spin rclpy.experimental.EventsExecutor
#: instead of the SingleThreadedExecutor.
EVENTS = os.environ.get("BENCH_EXECUTOR", "") == "events"


def load(k: int, rng: np.random.Generator, answers: list):
    while True:
        x, y = 2.6 + rng.uniform(-0.3, 0.3), 8.0 + rng.uniform(-0.5, 0.5)
        request = CheckPose.Request(pose=pose(x, y, 2.0))
        last = next((r for s, _, r in reversed(answers) if s == "check_pose"), None) if SEEDED else None
        if last is not None and last.reachable:
            request.use_seed, request.seed = True, last.solution
        yield CheckPose, "check_pose", request
        if ONLY != "check_pose":
            yield SolveIK, "solve_ik", SolveIK.Request(pose=pose(x, y, 2.0))


def client_process(k: int, seconds: float, queue) -> None:
    """One client: calls for ``seconds``, then sends (service, latency, ok) rows."""
    stop = threading.Event()
    answers: list = []
    kind = {}
    if EVENTS:
        from rclpy.experimental import EventsExecutor

        kind = {"executor_type": EventsExecutor}
    thread = ClientThread(f"bench_client_{k}", load(k, np.random.default_rng(k), answers), stop, **kind)
    thread.results = answers
    thread.start()
    time.sleep(seconds)
    stop.set()
    thread.join(timeout=120)
    rows = [(s, lat, bool(r.reachable if s == "check_pose" else r.success)) for s, lat, r in thread.results]
    queue.put((rows, repr(thread.error) if thread.error else None, thread.resent))


class _Rows:
    def __init__(self, rows):
        self.results = [(s, lat, ok) for s, lat, ok in rows]


def phase(seconds: float, with_sections: bool):
    stop = threading.Event()
    ctx = multiprocessing.get_context("spawn")
    queue = ctx.Queue()
    procs = [ctx.Process(target=client_process, args=(k, seconds, queue)) for k in range(CLIENTS)]
    sections = []
    section_thread = None
    if with_sections:
        def sections_forever():
            request = ComputeCrossSection.Request(alpha=0.01, conditions=[])  # case 1 at 1 cm, ~0.7 s
            client = ClientThread("bench_sections", iter(lambda: (ComputeCrossSection, "compute_cross_section",
                                                                   request), None), stop)
            client.run()
            sections.extend(client.results)

        section_thread = threading.Thread(target=sections_forever, daemon=True)
        section_thread.start()
    for p in procs:
        p.start()
    results = [queue.get(timeout=seconds + 180) for _ in procs]
    for p in procs:
        p.join(timeout=60)
    stop.set()
    if section_thread is not None:
        section_thread.join(timeout=120)
    threads = [_Rows(rows) for rows, _, _ in results]
    errors = [e for _, e, _ in results if e]
    resent = sum(r for _, _, r in results)
    if resent:
        errors.append(f"{resent} call(s) had no answer within 10 s and were sent again")
    return threads, sections, errors


def report(title: str, threads, sections, errors, seconds: float) -> None:
    print(f"\n{title}: {CLIENTS} clients for {seconds:g} s" + (f", {len(sections)} cross-sections "
          f"({np.mean([r.seconds for _, _, r in sections]):.2f} s each) ran meanwhile" if sections else ""))
    print(f"{'service':>12} {'calls':>6} {'not_ok':>6} {'p50_ms':>7} {'p90_ms':>7} {'p99_ms':>7} {'max_ms':>7} {'calls/s':>8}")
    for service in ("check_pose",) if ONLY == "check_pose" else ("check_pose", "solve_ik"):
        rows = [(lat, ok) for t in threads for s, lat, ok in t.results if s == service]
        lat = np.array([r[0] for r in rows]) * 1e3
        failed = sum(1 for _, ok in rows if not ok)
        print(f"{service:>12} {len(lat):>6} {failed:>6} {np.percentile(lat, 50):>7.2f} {np.percentile(lat, 90):>7.2f} "
              f"{np.percentile(lat, 99):>7.2f} {lat.max():>7.1f} {len(lat) / seconds:>8.0f}")
    if errors:
        print(f"client errors: {errors}")


def main(seconds: float) -> None:
    log = open(os.environ.get("NODE_LOG", os.devnull), "w")
    node = subprocess.Popen([sys.executable, "-m", "cdpr_workspace.cli", "serve"], stdout=log, stderr=log)
    try:
        print(f"machine: {machine()}")
        print("not_ok: check_pose answered unreachable (random poses near the border), solve_ik refused")
        report("without load", *phase(seconds, False), seconds)
        report("while cross-sections run", *phase(seconds, True), seconds)
    finally:
        node.terminate()
        node.wait(timeout=30)


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 20.0)
