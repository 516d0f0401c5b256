"""Cross-sections of robots of 3, 4, 6 and 8 cables at 1 cm, in one run.

MARIONET-CRANE (6 cables, the paper's case 3: tension + ground at z = 2 m
from (3, 8)); the two built-in 8-cable robots of CoGiRo's size (docs/method.md,
section 11): CoGiRo-size-8 (suspended, 15 m x 11 m x 6 m, at z = 2.5 m) and
frame-8-fully-constrained (the same frame, at z = 3 m); CoGiRo-size-6, a
six-cable robot of the same size made here from CoGiRo-size-8 without its post
at (0, 11) m (cables 7 and 8), so that eight cables compare with six on one
frame; and the cranes MARIONET-CRANE-4 (yaw -0.5 rad imposed) and -3 on the
same frame and section as the six-cable one; all with tension + ground.  Each
section is computed once to compile and warm up, then timed (best of REPEATS)
on one thread and on numba's pool; the poses solved, the Newton iterations per
pose and the time per pose say where an 8-cable pose costs more (the tension
distribution's restoration and ascent steps, their 6 x 6 Schur complements and
the steps along a slack cable's curve, docs/method.md, section 11).  The last
column compares each section with MARIONET-CRANE's and, for CoGiRo's frame,
with CoGiRo-size-6's.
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
from cdpr_workspace.model.robot import load_robot, robot_from_dict, share_file  # noqa: E402
from cdpr_workspace.section.border import SectionRequest, cross_section  # noqa: E402

CASES = (
    ("marionet_crane.yaml", 2.0, (3.0, 8.0), (0.0, 0.0, 0.0)),
    ("CoGiRo-size-6", 2.5, (5.0, 3.0), (0.0, 0.0, 0.0)),
    ("cogiro_8.yaml", 2.5, (7.5, 5.5), (0.0, 0.0, 0.0)),
    ("frame_8_fully_constrained.yaml", 3.0, (7.5, 5.5), (0.0, 0.0, 0.0)),
    ("marionet_crane_4.yaml", 2.0, (3.0, 8.0), (0.0, 0.0, -0.5)),
    ("marionet_crane_3.yaml", 2.0, (3.0, 8.0), (0.0, 0.0, 0.0)),
)


def six_of_cogiro():
    """CoGiRo-size-8 without cables 7 and 8 (its post at (0, 11) m): a suspended
    six-cable robot of the same frame, platform and cable."""
    import yaml

    data = yaml.safe_load(share_file("config", "cogiro_8.yaml").read_text())
    data["winches"], data["attachments"] = data["winches"][:6], data["attachments"][:6]
    data["name"] = "CoGiRo-size-6"
    data.pop("cross_section", None)
    return robot_from_dict(data, source="CoGiRo-size-8 without cables 7 and 8")


def main() -> None:
    alpha = float(sys.argv[1]) if len(sys.argv) > 1 else 0.01
    repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 3
    jit.materialize()  # numba's pool for the threaded runs (the same compiled code)
    print(f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}; "
          f"alpha {alpha * 100:g} cm, polygons at 1 mm, best of {repeats}")
    print(" robot                      cables | threads        s    poses  it/pose  us/pose     area m2")
    base, frame = {}, {}
    for name, z, start, rpy in CASES:
        robot = six_of_cogiro() if name == "CoGiRo-size-6" else load_robot(share_file("config", name))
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
            if robot.name == "CoGiRo-size-6":
                frame[key] = best
            against = f"{best / base[key]:.2f}x MARIONET-CRANE's"
            if robot.n_cables == 8:
                against += f", {best / frame[key]:.2f}x CoGiRo-size-6's"
            print(f" {robot.name:<26} {robot.n_cables:>6} | {key:>7} {best:8.3f} {poses:8d} "
                  f"{stats['newton_iterations'] / poses:8.2f} {1e6 * best / poses:8.2f} "
                  f"{section.polygons.area:11.3f}   {against}")


if __name__ == "__main__":
    main()
