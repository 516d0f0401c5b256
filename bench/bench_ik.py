"""IK throughput on the reference robot near its start pose.

Single-pose Newton (one array call per pose) and batched Newton (N poses in one
call), each seeded with the start pose's solution, poses within 1 cm of it (the
situation of the cross-section propagation).  Run: .venv/bin/python bench/bench_ik.py
"""

from __future__ import annotations

import os
import platform
import time

import numpy as np

from cdpr_workspace.kinematics import ik
from cdpr_workspace import load_robot


def machine() -> str:
    cpu = "unknown cpu"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}"


def main() -> None:
    robot = load_robot()
    start = np.array([*robot.start_xy, robot.section_altitude])
    seed = ik.solve_ik(robot, start)[0].unknowns[None]
    rng = np.random.default_rng(0)
    print(f"machine: {machine()}")
    print(f"{'mode':>8} {'N':>6} {'us/solve':>10} {'solves/s':>10} {'iter/solve':>10} {'converged':>9}")
    for n in (1, 100, 10_000):
        positions = start + np.c_[rng.uniform(-0.01, 0.01, (n, 2)), np.zeros(n)]
        geometry = ik.pose_geometry(robot, positions)
        seeds = np.repeat(seed, n, axis=0)
        repeats = max(3, 20_000 // n)
        ik.newton(robot, geometry, seeds)  # warm-up
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            for _ in range(repeats // 3 + 1):
                result = ik.newton(robot, geometry, seeds)
            best = min(best, (time.perf_counter() - t0) / (repeats // 3 + 1))
        mode = "single" if n == 1 else "batched"
        print(
            f"{mode:>8} {n:>6} {best / n * 1e6:>10.1f} {n / best:>10.0f} "
            f"{result.iterations.mean():>10.2f} {result.converged.mean():>9.3f}"
        )
    t0 = time.perf_counter()
    first = ik.solve_ik(robot, start)
    t_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    every = ik.solve_ik(robot, start, all_solutions=True)
    t_all = time.perf_counter() - t0
    print(f"first solution (statics + continuation): {t_first * 1e3:.1f} ms, {len(first)} solution")
    print(f"all-solutions search (600 seeds): {t_all * 1e3:.1f} ms, {len(every)} solutions")


if __name__ == "__main__":
    main()
