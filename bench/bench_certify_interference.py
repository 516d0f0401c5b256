"""Certified cells with the interference condition (certify/clearance.py,
docs/method.md sections 7 and 12), against the same section without it:
MARIONET-CRANE with the mast of section 12 across case 3 (z = 2 m), and
CoGiRo-size-8 at z = 2.5 m, whose body bounds its section.  For each, the
approximate area, the areas certified in, out and undecided, the cells tested
and the time on WORKERS processes; then the cost of one interference bound
over a certified cell (the mean of the cells' bounds, one process).
Run: .venv/bin/python bench/bench_certify_interference.py [--alpha 0.05] [--depth 3] [--workers 2]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import yaml  # noqa: E402

from bench_ik import machine  # noqa: E402
from cdpr_workspace.certify.bounds import IN, OUT  # noqa: E402
from cdpr_workspace.certify.cells import certify_section_cells  # noqa: E402
from cdpr_workspace.certify.clearance import interference_bounds  # noqa: E402
from cdpr_workspace.model.robot import robot_from_dict, share_file  # noqa: E402
from cdpr_workspace.section.border import SectionRequest, cross_section  # noqa: E402

MAST = {"name": "mast", "cylinder": {"center": [190.0, 800.0], "radius": 25.0, "z": [0.0, 260.0]}}  # cm


def robots():
    """(label, robot, altitude [m], start (x, y) [m], grid scale) of each case."""
    marionet = yaml.safe_load(share_file("config", "marionet_crane.yaml").read_text())
    cogiro = yaml.safe_load(share_file("config", "cogiro_8.yaml").read_text())
    mast = robot_from_dict(dict(marionet, obstacles=[MAST]), "marionet_crane_with_mast.yaml")
    return [("MARIONET-CRANE with the mast", mast, 2.0, mast.start_xy, 1.0),
            ("CoGiRo-size-8 (its body)", robot_from_dict(cogiro, "cogiro_8.yaml"), 2.5, (7.5, 5.5), 10.0)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--alpha", type=float, default=0.05, help="MARIONET's grid step [m] (CoGiRo's: 10 times)")
    parser.add_argument("--depth", type=int, default=3, help="bisection depth of the cells")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    print(machine())
    print(f"cells down to depth {args.depth}, {args.workers} processes")
    print("| robot | conditions | approximate area | certified in | certified out | undecided | cells tested "
          "| time |")
    print("|---|---|---|---|---|---|---|---|")
    for label, robot, z, start, scale in robots():
        alpha = args.alpha * scale
        for conditions in (("tension", "ground"), ("tension", "ground", "interference")):
            section = cross_section(robot, SectionRequest(altitude=z, alpha=alpha, start=start, conditions=conditions))
            t0 = time.perf_counter()
            cells = certify_section_cells(robot, section, depth=args.depth, workers=args.workers)
            seconds = time.perf_counter() - t0
            s = cells.summary
            print(f"| {label}, {alpha:g} m | {', '.join(conditions)} | {section.polygons.area:.3f} m² "
                  f"| {s.certified_area:.3f} m² | {s.certified_out_area:.3f} m² | {s.undecided_area:.3f} m² "
                  f"| {s.cells_tested} | {seconds:.0f} s |", flush=True)
        certified = [leaf.certificate for leaf in cells.leaves if leaf.status in (IN, OUT)
                     and leaf.certificate is not None][:200]
        z_b = z + robot.attachments[:, 2] - robot.winches[:, 2]
        t0 = time.perf_counter()
        for cert in certified:
            interference_bounds(robot, cert, np.eye(3), z_b)
        per = (time.perf_counter() - t0) / max(len(certified), 1)
        print(f"  {label}: one interference bound over a certified cell: {per * 1e3:.1f} ms "
              f"(mean of {len(certified)} cells)", flush=True)


if __name__ == "__main__":
    main()
