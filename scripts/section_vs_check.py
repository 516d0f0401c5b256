"""Border poses of a cross-section against check_pose at the same poses.

A section decides each pose from a neighbour's solution (docs/method.md,
section 5); check_pose decides it alone, from solve_ik's solution.  Both should
agree.  For each border pose of the section, the script runs check_pose with
the section's conditions and counts the poses whose in/out answer differs.
Where check_pose says in, its solution is verified independently of both
kernels: ik.residual (numpy) of the 2n + 6 equations, the tensions at both ends
against [min, max] and each cable's lowest point (cable.lowest_point) against
the ground.  A verified witness at a pose the section calls out is a false out
of the section; a section's in pose that check_pose calls out is a miss of
check_pose.
Run: .venv/bin/python scripts/section_vs_check.py [ROBOT_FILE] [ALPHA] [Z]
(default: config/cogiro_8.yaml, 0.1 m, the file's cross_section altitude).
"""

from __future__ import annotations

import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cdpr_workspace.kinematics import ik  # noqa: E402
from cdpr_workspace.model.cable import lowest_point, tension_at_platform, tension_at_winch  # noqa: E402
from cdpr_workspace.model.robot import load_robot  # noqa: E402
from cdpr_workspace.reach.pose_check import check_pose  # noqa: E402
from cdpr_workspace.section.border import SectionRequest, cross_section  # noqa: E402

CONDITIONS = ("tension", "ground")


def verified(robot, position, y) -> bool:
    """``y`` solves the 2n + 6 equations at ``position`` (1e-8 m, 1e-6 of the
    weight), keeps every tension within the distribution's limits and every
    cable above the ground: numpy, not the kernels."""
    geometry = ik.pose_geometry(robot, np.asarray(position, dtype=float)[None])
    closure, equilibrium = ik.residual(robot, geometry, y[None])
    t_max, floor = ik.distribution_limits(robot)
    fx, fz, l0 = y[:, 0], y[:, 1], y[:, 2]
    w, ea = robot.cable_weights, robot.stiffnesses
    ends = np.r_[tension_at_platform(fx, fz), tension_at_winch(fx, fz, l0, w)]
    low = lowest_point(fx, fz, l0, w, ea) + robot.winches[:, 2]
    return bool(np.abs(closure).max() < 1e-8 and np.abs(equilibrium).max() < 1e-6 * robot.platform_weight
                and np.all(ends <= np.r_[t_max, t_max]) and fx.min() >= floor and low.min() >= robot.ground_altitude)


def main() -> None:
    path = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "config" / "cogiro_8.yaml"
    robot = load_robot(path)
    alpha = float(sys.argv[2]) if len(sys.argv) > 2 else 0.1
    z = float(sys.argv[3]) if len(sys.argv) > 3 else robot.section_altitude
    start = robot.start_xy
    section = cross_section(robot, SectionRequest(altitude=z, alpha=alpha, start=start, conditions=CONDITIONS))
    t0 = time.perf_counter()
    pairs, false_out, unverified = Counter(), [], []
    for k in range(section.x.size):
        position = (float(section.x[k]), float(section.y[k]), z)
        check = check_pose(robot, position, conditions=CONDITIONS)
        pairs[("in" if section.inside[k] else f"out ({section.condition[k]})",
               "in" if check.reachable else f"out ({check.condition})")] += 1
        if check.reachable and not section.inside[k]:
            (false_out if verified(robot, position, check.solution.unknowns) else unverified).append(position)
    print(f"{robot.name}, z = {z:g} m, alpha {alpha * 100:g} cm, {'+'.join(CONDITIONS)}: "
          f"{section.x.size} border poses, check_pose in {time.perf_counter() - t0:.1f} s")
    for (mine, theirs), count in sorted(pairs.items()):
        print(f"  section {mine:<22} check_pose {theirs:<22} {count:6d}")
    print(f"  section out where check_pose's solution is a verified witness: {len(false_out)}"
          f" (not verified: {len(unverified)})")
    for position in false_out[:10]:
        print(f"    ({position[0]:.2f}, {position[1]:.2f}) m")


if __name__ == "__main__":
    main()
