"""Cross-sections of robots of 6 and 8 cables at 1 cm, in one run.

MARIONET-CRANE (6 cables, the paper's case 3: tension + ground at z = 2 m
from (3, 8)) against the two built-in 8-cable robots of a similar size
(docs/method.md, section 11): CoGiRo-size-8 (suspended, 15 m x 11 m x 6 m, at
z = 2.5 m) and frame-8-fully-constrained (the same frame, at z = 3 m), both
with tension + ground, and the cranes MARIONET-CRANE-4 (yaw -0.5 rad imposed)
and -3 on the same frame and section as the six-cable one.  Each section is computed once to compile and warm up,
then timed (best of REPEATS) on one thread and on numba's pool; the poses
solved, the Newton iterations per pose and the time per pose say where an
8-cable pose costs more (the tension distribution's restoration and ascent
steps, their 6 x 6 Schur complements and the steps along a slack cable's
curve, docs/method.md, section 11).
Run: .venv/bin/python bench/bench_cables.py [ALPHA] [REPEATS]
"""

from __future__ import annotations

import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cdpr_workspace.compiled import jit  # noqa: E402
from cdpr_workspace.model.pose import rpy_to_matrix  # noqa: E402
from cdpr_workspace.model.robot import load_robot, share_file  # noqa: E402
from cdpr_workspace.section.border import SectionRequest, cross_section  # noqa: E402

CASES = (
    ("marionet_crane.yaml", 2.0, (3.0, 8.0), (0.0, 0.0, 0.0)),
    ("cogiro_8.yaml", 2.5, (7.5, 5.5), (0.0, 0.0, 0.0)),
    ("frame_8_fully_constrained.yaml", 3.0, (7.5, 5.5), (0.0, 0.0, 0.0)),
    ("marionet_crane_4.yaml", 2.0, (3.0, 8.0), (0.0, 0.0, -0.5)),
    ("marionet_crane_3.yaml", 2.0, (3.0, 8.0), (0.0, 0.0, 0.0)),
)


def main() -> None:
    alpha = float(sys.argv[1]) if len(sys.argv) > 1 else 0.01
    repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 3
    jit.materialize()  # numba's pool for the threaded runs (the same compiled code)
    print(f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}; "
          f"alpha {alpha * 100:g} cm, polygons at 1 mm, best of {repeats}")
    print(" robot                      cables | threads        s    poses  it/pose  us/pose     area m2")
    base = {}
    for name, z, start, rpy in CASES:
        robot = load_robot(share_file("config", name))
        for threads in (1, None):
            request = SectionRequest(altitude=z, alpha=alpha, start=start, conditions=("tension", "ground"),
                                     rotation=rpy_to_matrix(rpy), threads=threads)
            section = cross_section(robot, request)  # compile, warm
            best = float("inf")
            for _ in range(repeats):
                t0 = time.perf_counter()
                section = cross_section(robot, request)
                best = min(best, time.perf_counter() - t0)
            stats = section.stats
            poses = stats["poses_solved"]
            key = "1" if threads == 1 else "pool"
            base.setdefault(key, best)
            print(f" {robot.name:<26} {robot.n_cables:>6} | {key:>7} {best:8.3f} {poses:8d} "
                  f"{stats['newton_iterations'] / poses:8.2f} {1e6 * best / poses:8.2f} "
                  f"{section.polygons.area:11.3f}   {best / base[key]:.2f}x the 6-cable one")


if __name__ == "__main__":
    main()
