"""Where a redundant robot's pose costs more: Newton 1 cm from a solved neighbour.

A cross-section solves each pose from a neighbour's solution (docs/method.md,
section 5).  This script isolates that step: from the solution of every in
border pose of the robot's 1 cm section (tension + ground), Newton
(ik.newton, the section's budget: MAX_ITERATIONS iterations, stall after
STALL_AFTER) solves the four poses 1 cm away.  It prints, per robot, the
iterations and the time per solve (one thread), the histogram of iterations
and the share of solves that end on the budget rather than at a stationary
point of the tension distribution.

For the redundant robots it then solves each of SAMPLE poses again from that
answer with a budget of REFERENCE_ITERATIONS iterations, which reaches the
maximiser u* of the soft minimum Phi (section 11), and compares the two
answers: how much Phi (a fraction of the largest tension) the budgeted solve
left, and how far its rest lengths are from u*'s.  Where the first is a
micro-newton and the second centimetres, Phi is flat along the family there:
the member a budgeted solve reports depends on where it started, and the
iterations go into ascents whose gain the next restoration gives back.
CoGiRo-size-6 (CoGiRo-size-8 without cables 7 and 8, bench_cables.py) is
the six-cable reference on the same frame.
Run: .venv/bin/python bench/bench_distribution.py [SAMPLE]
"""

from __future__ import annotations

import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from bench_cables import six_of_cogiro  # noqa: E402

from cdpr_workspace.kinematics import ik  # noqa: E402
from cdpr_workspace.kinematics.ik_kernel import DISTRIBUTION_ITERATIONS  # noqa: E402
from cdpr_workspace.kinematics.ik_kernel import MARGIN_ROWS, soft_min as soft_min_kernel  # noqa: E402
from cdpr_workspace.kinematics.continuation import MAX_ITERATIONS, STALL_AFTER  # noqa: E402
from cdpr_workspace.model.robot import load_robot, share_file  # noqa: E402
from cdpr_workspace.section.border import SectionRequest, cross_section  # noqa: E402

CASES = (("CoGiRo-size-6", 2.5, (5.0, 3.0)), ("cogiro_8.yaml", 2.5, (7.5, 5.5)),
         ("frame_8_fully_constrained.yaml", 3.0, (7.5, 5.5)))
STEPS = ((0.01, 0.0), (-0.01, 0.0), (0.0, 0.01), (0.0, -0.01))
REFERENCE_ITERATIONS = 400


def soft_min(robot, y):
    """Phi of section 11's 3n tension margins (fractions of the largest
    tension) at the robot's starting sharpness: the kernel's own soft_min."""
    t_max, floor = ik.distribution_limits(robot)
    n = robot.n_cables
    kappa = ik.distribution_sharpness(robot)
    params = np.r_[floor, kappa, t_max, np.full(n, np.nan)]  # (ik_kernel.P_*: no ground margin)
    m = np.empty(MARGIN_ROWS * n)
    phi, _ = soft_min_kernel(np.ascontiguousarray(y[:, 0]), np.ascontiguousarray(y[:, 1]),
                             np.ascontiguousarray(y[:, 2]), robot.cable_weights, robot.stiffnesses, np.zeros(n),
                             params, False, kappa, np.empty((m.size, 3)), m)
    return phi


def main() -> None:
    sample = int(sys.argv[1]) if len(sys.argv) > 1 else 400
    print(f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}; "
          f"Newton 1 cm from the in border poses of each 1 cm section, budget {MAX_ITERATIONS} "
          f"(stall after {STALL_AFTER}), one thread")
    for name, z, start in CASES:
        robot = six_of_cogiro() if name == "CoGiRo-size-6" else load_robot(share_file("config", name))
        section = cross_section(robot, SectionRequest(altitude=z, alpha=0.01, start=start, threads=1,
                                                      conditions=("tension", "ground"), polygon_tolerance=None))
        ins = np.flatnonzero(section.inside & section.own_solution)
        points = np.concatenate([np.c_[section.x[ins] + dx, section.y[ins] + dy, np.full(ins.size, z)]
                                 for dx, dy in STEPS])
        seeds = np.concatenate([section.solutions[ins]] * len(STEPS))
        geometry = ik.pose_geometry(robot, points)
        warm = geometry.take(slice(0, 8))  # compiled before the timing
        ik.newton(robot, warm, seeds[:8].copy(), max_iterations=MAX_ITERATIONS, stall_after=STALL_AFTER)
        t0 = time.perf_counter()
        result = ik.newton(robot, geometry, seeds.copy(), max_iterations=MAX_ITERATIONS, stall_after=STALL_AFTER)
        seconds = time.perf_counter() - t0
        its = result.iterations
        budget = MAX_ITERATIONS + (0 if robot.n_cables == 6 else DISTRIBUTION_ITERATIONS)
        print(f"\n{robot.name} ({robot.n_cables} cables): {its.size} solves, converged "
              f"{100 * result.converged.mean():.1f} %, {its.mean():.2f} iterations and "
              f"{1e6 * seconds / its.size:.1f} us per solve; {100 * (its >= MAX_ITERATIONS).mean():.1f} % "
              f"end at {MAX_ITERATIONS} iterations or more (budget {budget} once the equations hold)")
        print("  iterations: " + ", ".join(f"{k}: {c}" for k, c in enumerate(np.bincount(its)) if c))
        if robot.n_cables == 6:
            continue
        pick = np.random.default_rng(0).choice(np.flatnonzero(result.converged), min(sample, its.size), replace=False)
        again = ik.newton(robot, geometry.take(pick), result.y[pick].copy(), max_iterations=REFERENCE_ITERATIONS)
        done = again.converged & (again.iterations < REFERENCE_ITERATIONS)
        gap = np.array([soft_min(robot, again.y[k]) - soft_min(robot, result.y[p]) for k, p in enumerate(pick)])
        moved = np.abs(again.y[:, :, 2] - result.y[pick][:, :, 2]).max(axis=1)
        escaped = ik.escape_margin(robot, geometry.take(pick), again.y) > 0.0
        q = (50, 90, 99)
        print(f"  {pick.size} of them solved again with {REFERENCE_ITERATIONS} iterations: "
              f"{100 * done.mean():.0f} % reach a stationary point, Phi rises by "
              + " ".join(f"p{p} {v:.1e}" for p, v in zip(q, np.percentile(gap, q)))
              + " [fraction of t_max], the largest rest-length change is "
              + " ".join(f"p{p} {v:.3g}" for p, v in zip(q, np.percentile(moved, q)))
              + f" m; {100 * (moved > 1.0).mean():.0f} % move a rest length by more than 1 m, "
              f"{100 * escaped.mean():.0f} % end beyond the escape bound")


if __name__ == "__main__":
    main()
