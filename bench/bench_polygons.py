"""Extra cost of the polygonal border (vertices within 1 mm of the crossing) over
the cross-section itself: the paper's case 3 at alpha = 5 and 1 cm, best of 3.
Run: .venv/bin/python bench/bench_polygons.py
"""

from __future__ import annotations

import time

from bench_ik import machine

from cdpr_workspace import load_robot
from cdpr_workspace.section.border import SectionRequest, cross_section


def best_of(robot, request, runs=3):
    cross_section(robot, request)
    best, result = float("inf"), None
    for _ in range(runs):
        t0 = time.perf_counter()
        result = cross_section(robot, request)
        best = min(best, time.perf_counter() - t0)
    return best, result


def main() -> None:
    robot = load_robot()
    print(f"machine: {machine()}")
    print(f"{'alpha_cm':>8} {'section_s':>9} {'with_poly_s':>11} {'extra':>6} {'vertices':>8} "
          f"{'poly_poses':>10} {'area_m2':>9}")
    for alpha in (0.05, 0.01):
        base = dict(altitude=robot.section_altitude, alpha=alpha, start=robot.start_xy, conditions=("ground",))
        plain, _ = best_of(robot, SectionRequest(**base, polygon_tolerance=None))
        both, result = best_of(robot, SectionRequest(**base, polygon_tolerance=1e-3))
        s = result.stats
        print(f"{alpha * 100:>8g} {plain:>9.3f} {both:>11.3f} {both / plain - 1:>6.0%} {s['polygon_vertices']:>8} "
              f"{s['polygon_poses_solved']:>10} {result.polygons.area:>9.4f}")


if __name__ == "__main__":
    main()
