"""Certification cost and reach on the paper's case 3 (MARIONET-CRANE, z = 2 m,
tension and ground): the certificate of every in border pose and polygon vertex
(certify.certify_section) at 5 cm and 2 cm, and the largest certified cell
half-width at five poses (certify.krawczyk.certify_cell).  The certified cells of
a whole section: bench_certify_cells.py.
Run: .venv/bin/python bench/bench_certify.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from bench_ik import machine  # noqa: E402
from cdpr_workspace import load_robot, solve_ik  # noqa: E402
from cdpr_workspace.section.border import SectionRequest, cross_section  # noqa: E402
from cdpr_workspace.certify.poses import certify_section  # noqa: E402
from cdpr_workspace.certify.krawczyk import certify_cell  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
HALF_WIDTHS = (0.05, 0.025, 0.0125, 0.006, 0.003, 0.001, 0.0001)


def main() -> None:
    robot = load_robot(ROOT / "config" / "marionet_crane.yaml")
    print(f"machine: {machine()}")
    certify_section(robot, cross_section(robot, SectionRequest(altitude=2.0, alpha=0.1, start=(3.0, 8.0))))  # warm
    sections = {}
    for alpha in (0.05, 0.02):
        section = sections[alpha] = cross_section(robot, SectionRequest(altitude=2.0, alpha=alpha, start=(3.0, 8.0),
                                                                        conditions=("tension", "ground")))
        t0 = time.perf_counter()
        s = certify_section(robot, section).summary.as_dict()
        seconds = time.perf_counter() - t0
        print(f"case 3, alpha {alpha * 100:g} cm: {s['in_poses_certified']} of {s['in_poses']} in border poses and "
              f"{s['vertices_certified']} of {s['vertices']} vertices certified in {seconds:.1f} s "
              f"({1e3 * seconds / (s['in_poses'] + s['vertices']):.1f} ms each); section {section.stats['seconds']:.2f} s")
    print("largest certified cell (half-width), contraction |K| / r, and the cost of one test:")
    certify_cell(robot, (2.0, 7.0, 2.0), np.eye(3), _solution(robot, (2.0, 7.0, 2.0)), 0.01)  # sympy formulas
    for position in ((2.0, 7.0, 2.0), (1.5, 9.0, 2.0), (4.0, 6.0, 2.0), (2.5, 8.5, 2.0), (3.0, 8.0, 2.0)):
        y0 = _solution(robot, position)
        t0, tests = time.perf_counter(), 0
        for hw in HALF_WIDTHS:
            c = certify_cell(robot, position, np.eye(3), y0, hw)
            tests += 1
            if c.certified:
                break
        ms = 1e3 * (time.perf_counter() - t0) / tests
        found = f"{c.half_width * 1e3:g} mm, contraction {c.contraction:.3f}" if c.certified else "none"
        print(f"  at {position}: {found} ({ms:.1f} ms a test)")


def _solution(robot, position):
    first = solve_ik(robot, position)[0]
    return np.c_[first.fx, first.fz, first.rest_length]


if __name__ == "__main__":
    main()
