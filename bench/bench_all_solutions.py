"""`ik --all` (solve_ik(all_solutions=True)) on robots of 3, 4, 6 and 8 cables.

At POSES reproducible random positions per robot (x, y over the winches' box
from 5 % to 95 %, z from 0.5 m to 0.5 m below the highest winch; identity
orientation, a crane's file yaw): how many solutions the answer lists and how
long it takes.  For six cables the solutions are isolated points; for a crane
(3 to 5 cables) equilibria with their own orientations
(crane.search_crane_solutions); for more than six cables one member per family
of the tension distribution (ik._families; docs/method.md, section 11).  The
histogram says, per count of solutions, at how many poses the answer listed
that many; "with a solution" counts the poses whose answer is not empty.
Run: .venv/bin/python bench/bench_all_solutions.py [POSES]
"""

from __future__ import annotations

import platform
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cdpr_workspace import load_robot, solve_ik  # noqa: E402
from cdpr_workspace.model.robot import share_file  # noqa: E402

ROBOTS = ("marionet_crane.yaml", "marionet_crane_4.yaml", "marionet_crane_3.yaml", "cogiro_8.yaml",
          "frame_8_fully_constrained.yaml")


def positions(robot, count: int, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo, hi = robot.winches.min(axis=0), robot.winches.max(axis=0)
    xy = lo[:2] + (hi[:2] - lo[:2]) * rng.uniform(0.05, 0.95, (count, 2))
    return np.c_[xy, rng.uniform(0.5, hi[2] - 0.5, count)]


def main(count: int) -> None:
    print(f"{platform.processor() or platform.machine()}, Python {platform.python_version()}; {count} poses per robot")
    print(f"{'robot':28s} {'cables':>6s} {'with a solution':>15s} {'s per pose':>10s}  solutions listed: poses")
    for name in ROBOTS:
        robot = load_robot(share_file("config", name))
        rpy = robot.section_rpy
        solve_ik(robot, robot.winches.mean(axis=0) - [0.0, 0.0, 1.0], rpy, all_solutions=True)  # compile, warm up
        counts = []
        t0 = time.perf_counter()
        for p in positions(robot, count):
            counts.append(len(solve_ik(robot, p, rpy, all_solutions=True)))
        seconds = (time.perf_counter() - t0) / count
        histogram = ", ".join(f"{k}: {v}" for k, v in sorted(Counter(counts).items()))
        print(f"{robot.name:28s} {robot.n_cables:6d} {sum(c > 0 for c in counts):15d} {seconds:10.2f}  {histogram}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 30)
