"""Certification cost and reach: `section --certify` on the paper's case 3 at
5 cm and 2 cm (every in border pose and polygon vertex), and the cell
certificate (certify.certify_cell) at three poses for half-widths of 0.1 mm to
1 cm.  Run: .venv/bin/python bench/bench_certify.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from bench_ik import machine  # noqa: E402
from cdpr_workspace import load_robot, solve_ik  # noqa: E402
from cdpr_workspace.border import SectionRequest, cross_section  # noqa: E402
from cdpr_workspace.certify import certify_cell, certify_section  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    robot = load_robot(ROOT / "config" / "marionet_crane.yaml")
    print(f"machine: {machine()}")
    certify_section(robot, cross_section(robot, SectionRequest(altitude=2.0, alpha=0.1, start=(3.0, 8.0))))  # warm
    for alpha in (0.05, 0.02):
        section = cross_section(robot, SectionRequest(altitude=2.0, alpha=alpha, start=(3.0, 8.0),
                                                      conditions=("tension", "ground")))
        t0 = time.perf_counter()
        s = certify_section(robot, section)["summary"]
        seconds = time.perf_counter() - t0
        print(f"case 3, alpha {alpha * 100:g} cm: {s['in_poses_certified']} of {s['in_poses']} in border poses and "
              f"{s['vertices_certified']} of {s['vertices']} vertices certified in {seconds:.1f} s "
              f"({1e3 * seconds / (s['in_poses'] + s['vertices']):.1f} ms each); section {section.stats['seconds']:.2f} s")
    print("cell certificates (h; certified when h <= 1/2):")
    for position in ((3.0, 8.0, 2.0), (2.0, 7.0, 2.0), (1.5, 9.0, 2.0)):
        first = solve_ik(robot, position)[0]
        y0 = np.c_[first.fx, first.fz, first.rest_length]
        cells = [(hw, certify_cell(robot, position, np.eye(3), y0, hw).h) for hw in (1e-4, 1e-3, 1e-2)]
        print(f"  at {position}: " + ", ".join(f"half-width {hw * 1e3:g} mm: h = {h:.3g}" for hw, h in cells))


if __name__ == "__main__":
    main()
