"""Fuzz the node's three services with random and malformed requests (the
strategies of test/fuzz_strategies.py): every answer must be well formed, and
after each request a valid IK request must be answered correctly.
Run: .venv/bin/python bench/fuzz_services.py [N]   (N requests in all, default 10000)
"""

from __future__ import annotations

import os
import sys
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
import test.conftest  # noqa: E402,F401  (a ROS domain of this run's own, never the environment's)

import numpy as np  # noqa: E402
from hypothesis import HealthCheck, given, settings  # noqa: E402

from bench_ik import machine  # noqa: E402
from test.support.fuzz_strategies import SERVICES, check_answer  # noqa: E402
from test.support.ros_fixtures import Running, spin_until_done  # noqa: E402
from test.test_fuzz import FUZZ_PARAMETERS  # noqa: E402
from test.support.ros_fixtures import pose  # noqa: E402

from cdpr_workspace_msgs.srv import SolveIK  # noqa: E402


def main(total: int) -> None:
    running = Running(FUZZ_PARAMETERS)
    valid = running.client(SolveIK, "solve_ik")
    shares = {"solve_ik": 0.4, "check_pose": 0.4, "compute_cross_section": 0.2}
    outcomes: dict[str, Counter] = {s: Counter() for s in SERVICES}
    latency: dict[str, list[float]] = {s: [] for s in SERVICES}
    wrong_valid = 0
    t_start = time.perf_counter()

    def call(client, request):
        future = client.call_async(request)
        spin_until_done(running.client_executor, future, 120)
        if not future.done():
            raise AssertionError("no answer within 120 s")
        return future.result()

    try:
        def campaign(service: str, examples: int):
            srv_type, strategy = SERVICES[service]
            client = running.client(srv_type, service)

            @settings(max_examples=examples, deadline=None, database=None, suppress_health_check=list(HealthCheck))
            @given(strategy)
            def one(request):
                nonlocal wrong_valid
                t0 = time.perf_counter()
                response = call(client, request)
                latency[service].append(time.perf_counter() - t0)
                outcomes[service][check_answer(service, response)] += 1
                again = call(valid, SolveIK.Request(pose=pose(3.0, 8.0, 2.0)))
                if not (again.success and abs(min(again.solutions[0].rest_length) - 9.2452) < 1e-3):
                    wrong_valid += 1

            one()

        for service, share in shares.items():
            campaign(service, int(total * share))
            print(f"{service}: {len(latency[service])} requests, {time.perf_counter() - t_start:.0f} s",
                  file=sys.stderr, flush=True)
    finally:
        running.stop()
    elapsed = time.perf_counter() - t_start
    n = sum(len(v) for v in latency.values())
    print(f"machine: {machine()}")
    print(f"{n} fuzzed requests (+ {n} valid IK checks) in {elapsed:.1f} s; node stayed up; "
          f"valid IK answered wrongly after a fuzzed request: {wrong_valid}")
    print(f"{'service':>22} {'requests':>8} {'p50_ms':>7} {'p99_ms':>7} {'max_ms':>7}  outcomes")
    for service in SERVICES:
        lat = np.array(latency[service]) * 1e3
        print(f"{service:>22} {len(lat):>8} {np.percentile(lat, 50):>7.2f} {np.percentile(lat, 99):>7.2f} "
              f"{lat.max():>7.1f}  {dict(outcomes[service])}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 10_000)
