"""The cross-section action: feedback interval and cancel latency.

The node runs in-process (4-thread executor), the client in its own context;
ROS traffic on loopback, in a domain reserved like the tests' (conftest.py).
- feedback: the largest gap between two feedback messages of a 1 cm section;
- cancel: time from sending the cancel request to receiving the (truncated)
  result, for a 0.25 cm section canceled 15 to 75 % into its uncanceled duration
  (measured first: sections got faster than any fixed delay).
Run: .venv/bin/python bench/bench_actions.py [RUNS]   (default 5)
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from bench_ik import machine  # noqa: E402
from test.support.ros_fixtures import Running, spin_until_done  # noqa: E402
from test.support.ros_fixtures import ActionCall, goal  # noqa: E402

from cdpr_workspace.section.border import CANCELED  # noqa: E402


def main(runs: int) -> None:
    print(machine())
    running = Running()
    try:
        ActionCall(running, goal(0.05)).wait()  # kernels compiled, paths matched
        gaps, counts = [], []
        for _ in range(runs):
            call = ActionCall(running, goal(0.01))
            call.wait()
            times = [t for t, _ in call.feedback]
            gaps.append(max(b - a for a, b in zip(times, times[1:])))
            counts.append(len(times))
            call.destroy()
        print(f"feedback, 1 cm section: {np.mean(counts):.1f} messages, largest gap "
              f"{np.median(gaps) * 1e3:.0f} ms median, {max(gaps) * 1e3:.0f} ms max over {runs} runs")
        whole = ActionCall(running, goal(0.0025))
        duration = whole.wait().result.seconds  # how long the goal runs here, uncanceled
        whole.destroy()
        latencies, phases = [], []
        for k in range(runs):
            call = ActionCall(running, goal(0.0025))
            running.wait_for(lambda: False, (0.15 + 0.6 * k / max(runs - 1, 1)) * duration)
            phases.append(call.feedback[-1][1].phase if call.feedback else "none")
            t0 = time.monotonic()
            spin_until_done(running.client_executor, call.handle.cancel_goal_async(), 10.0)
            answer = call.wait(60.0)
            latencies.append(time.monotonic() - t0)
            assert answer.result.truncated_reason == CANCELED, answer.result.truncated_reason
            call.destroy()
        print(f"cancel, 0.25 cm section ({duration:.2f} s uncanceled), canceled 15 to 75 % into it: cancel sent -> "
              f"truncated result received in "
              f"{np.median(latencies) * 1e3:.0f} ms median, {max(latencies) * 1e3:.0f} ms max over {runs} runs; "
              "phases at the cancel: "
              + ", ".join(f"{p} {phases.count(p)}" for p in sorted(set(phases))))
    finally:
        running.stop()


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
