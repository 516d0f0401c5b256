"""Certification of robots of 3, 4, 6 and 8 cables, in one run: the pose
certificates of every in border pose and polygon vertex of each built-in
robot's section at 20 cm (tension + ground, its robot file's altitude,
orientation and start; certify.certify_section: Kantorovich on the 2n + 6
equations, with n - 6 rows fixing the tension distribution for n > 6 and the
free angles among the unknowns for n < 6, docs/method.md, section 11), and for
6 and 8 cables the largest certified cell (half-width, halving from 5 cm) at
the start pose with the cost of one Krawczyk test.  A crane has no cells yet.
Run: .venv/bin/python bench/bench_certify_cables.py [ALPHA]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cdpr_workspace import solve_ik  # noqa: E402
from cdpr_workspace.certify.krawczyk import certify_cell  # noqa: E402
from cdpr_workspace.certify.poses import certify_section  # noqa: E402
from cdpr_workspace.model.pose import rpy_to_matrix  # noqa: E402
from cdpr_workspace.model.robot import load_robot, share_file  # noqa: E402
from cdpr_workspace.section.border import SectionRequest, cross_section  # noqa: E402

ROBOTS = ("marionet_crane.yaml", "cogiro_8.yaml", "frame_8_fully_constrained.yaml", "marionet_crane_4.yaml",
          "marionet_crane_3.yaml")
HALF_WIDTHS = tuple(0.05 / 2 ** k for k in range(10))


def main(alpha: float) -> None:
    print("| robot | cables | in border poses certified | vertices certified | largest r0 | ms per certificate "
          "| largest cell at the start (half-width) | ms per cell test |")
    print("|---|---|---|---|---|---|---|---|")
    for name in ROBOTS:
        robot = load_robot(share_file("config", name))
        rotation = rpy_to_matrix(robot.section_rpy)
        request = SectionRequest(altitude=robot.section_altitude, alpha=alpha, start=robot.start_xy,
                                 rotation=rotation, conditions=("tension", "ground"))
        section = cross_section(robot, request)
        certify_section(robot, cross_section(robot, SectionRequest(altitude=robot.section_altitude, alpha=1.0,
                                                                   start=robot.start_xy, rotation=rotation)))
        t0 = time.perf_counter()
        s = certify_section(robot, section).summary
        ms = 1e3 * (time.perf_counter() - t0) / max(1, s.in_poses + s.vertices)
        cell, test_ms = "no cells for a crane", ""
        if robot.n_cables >= 6:
            position = (*robot.start_xy, robot.section_altitude)
            start = solve_ik(robot, position, rotation)[0].unknowns
            found, t0, tests = None, time.perf_counter(), 0
            for hw in HALF_WIDTHS:
                tests += 1
                c = certify_cell(robot, position, rotation, start, hw)
                if c.certified:
                    found = c
                    break
            test_ms = f"{1e3 * (time.perf_counter() - t0) / tests:.1f}"
            cell = "none down to 0.1 mm" if found is None else f"{found.half_width * 1e3:.3g} mm"
        r0 = "" if s.largest_r0_certified is None else f"{s.largest_r0_certified:.1e}"
        print(f"| {robot.name} | {robot.n_cables} | {s.in_poses_certified} of {s.in_poses} | "
              f"{s.vertices_certified} of {s.vertices} | {r0} | {ms:.1f} | {cell} | {test_ms} |")


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 0.2)
