"""The interference condition's cost (docs/method.md, section 12): its margin
alone per pose (interference.worst_pairs over solved poses), and cross-sections
with and without it, polygons off, one thread, best of 3 after a warm-up.

- MARIONET-CRANE, case 3 (tension, ground) at z = 2 m, 2 and 1 cm: 13 pairs,
  the nearest always cables 1 and 2 at the platform (the condition never binds);
- CoGiRo-size-8 (tension) at z = 2.5 m, 5 cm, in x 0.35-2.5 m, y 2-7 m, where
  cables 2 and 8 cross and the condition cuts a line (28 pairs);
- MARIONET-CRANE with a mast across case 3 (the obstacle of
  test_obstacle_section.py: 13 pairs and 6 cables against the mast), 2 cm.

Run: .venv/bin/python bench/bench_interference.py
"""

from __future__ import annotations

import time

import numpy as np
from bench_ik import machine

from cdpr_workspace import load_robot, solve_ik
from cdpr_workspace.kinematics.ik import pose_geometry
from cdpr_workspace.model.interference import worst_pairs
from cdpr_workspace.model.robot import robot_from_dict, share_file
from cdpr_workspace.section.border import SectionRequest, cross_section


def _best(function, repeats: int = 3) -> tuple[float, object]:
    function()  # warm-up (compiled, caches)
    best, result = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = function()
        best = min(best, time.perf_counter() - t0)
    return best, result


def _margin_cost(robot, position) -> float:
    """Microseconds per pose of worst_pairs, over 2000 copies of one pose."""
    y = solve_ik(robot, position)[0].unknowns
    positions = np.repeat(np.asarray(position, dtype=float)[None], 2000, axis=0)
    g = pose_geometry(robot, positions)
    ys = np.repeat(y[None], 2000, axis=0)
    seconds, _ = _best(lambda: worst_pairs(robot, ys, g.x_b, g.z_b, g.u, g.lever))
    return seconds / 2000 * 1e6


def main() -> None:
    print(f"machine: {machine()}")
    import yaml

    marionet = load_robot()
    cogiro = load_robot(share_file("config", "cogiro_8.yaml"))
    with open(share_file("config", "marionet_crane.yaml")) as f:
        data = yaml.safe_load(f)
    mast = {"name": "mast", "cylinder": {"center": [190.0, 800.0], "radius": 25.0, "z": [0.0, 260.0]}}
    with_mast = robot_from_dict(dict(data, obstacles=[mast], name="with a mast"), "marionet_crane.yaml + a mast")
    for robot, position in ((marionet, (3.0, 8.0, 2.0)), (cogiro, (1.5, 4.5, 2.5)), (with_mast, (3.0, 8.0, 2.0))):
        pairs = len(robot.interference_pairs[0])
        print(f"{robot.name}: margin of one pose {_margin_cost(robot, position):.1f} us ({pairs} pairs, "
              f"{len(robot.obstacles)} obstacles)")
    cases = [(marionet, alpha, ("tension", "ground"), None) for alpha in (0.02, 0.01)]
    cases.append((cogiro, 0.05, ("tension",), (0.35, 2.5, 2.0, 7.0)))
    cases.append((with_mast, 0.02, ("tension", "ground"), None))
    print(f"{'robot':>14} {'alpha_cm':>8} {'without_s':>9} {'with_s':>8} {'ratio':>6} {'solved':>7} {'out_interf':>10}")
    for robot, alpha, conditions, region in cases:
        start = robot.start_xy if region is None else (1.5, 4.5)
        times = []
        for extra in ((), ("interference",)):
            request = SectionRequest(altitude=robot.section_altitude, alpha=alpha, start=start,
                                     conditions=conditions + extra, region=region, polygon_tolerance=None,
                                     threads=1)
            seconds, section = _best(lambda request=request: cross_section(robot, request))
            times.append(seconds)
        out = int(np.sum(section.condition == "interference"))
        print(f"{robot.name:>14} {alpha * 100:>8g} {times[0]:>9.3f} {times[1]:>8.3f} {times[1] / times[0]:>6.2f} "
              f"{section.stats['poses_solved']:>7} {out:>10}")


if __name__ == "__main__":
    main()
