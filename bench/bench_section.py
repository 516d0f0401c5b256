"""Cross-section benchmark: the paper's case 3 (singularity + ground) on
MARIONET-CRANE at z = 2 m, alpha = 5, 2, 1 cm.  Compute time only (the kernels are
compiled and cached before timing); best of 3 runs.  The border propagation
alone: polygons off (bench_polygons.py measures their extra cost).
Run: .venv/bin/python bench/bench_section.py
"""

from __future__ import annotations

import time

from bench_ik import machine

from cdpr_workspace import load_robot
from cdpr_workspace.section.border import SectionRequest, cross_section


def main() -> None:
    robot = load_robot()
    print(f"machine: {machine()}")
    print(f"{'alpha_cm':>8} {'seconds':>8} {'border':>7} {'solved':>7} {'newton_it':>9} {'us/pose':>8} {'retries':>7}")
    for alpha in (0.05, 0.02, 0.01):
        request = SectionRequest(altitude=robot.section_altitude, alpha=alpha, start=robot.start_xy,
                                 conditions=("ground",), polygon_tolerance=None)
        cross_section(robot, request)  # warm-up
        best, result = float("inf"), None
        for _ in range(3):
            t0 = time.perf_counter()
            result = cross_section(robot, request)
            best = min(best, time.perf_counter() - t0)
        s = result.stats
        print(f"{alpha * 100:>8g} {best:>8.3f} {s['border_poses']:>7} {s['poses_solved']:>7} "
              f"{s['newton_iterations']:>9} {best / s['poses_solved'] * 1e6:>8.1f} {s['continuation_retries']:>7}")


if __name__ == "__main__":
    main()
