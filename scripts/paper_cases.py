"""Run the paper's three cases (Merlet, CK 2017; docs/method.md, section 8) on MARIONET-CRANE
at alpha = 10, 5, 2, 1, 0.5 cm and write docs/paper_cases.md with its figures.

Run: .venv/bin/python scripts/paper_cases.py   (about a minute)
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from cdpr_workspace import load_robot
from cdpr_workspace.section.border import SectionRequest, cross_section
from cdpr_workspace.report.plotting import plot_section

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
CASES = {
    1: ("singularity / no IK only", ()),
    2: ("plus the tension limit", ("tension",)),
    3: ("plus the ground condition", ("tension", "ground")),
    # The paper's cases 1 and 2 as the paper computed them: no escape bound
    # (`--escape-bound inf`; docs/method.md, section 4).
    "1-unbounded": ("case 1 without the escape bound", ()),
    "2-unbounded": ("case 2 without the escape bound", ("tension",)),
}
ALPHAS_CM = (10, 5, 2, 1, 0.5)


def case_robot(robot, case):
    return robot.with_escape_bound(math.inf) if str(case).endswith("unbounded") else robot


def run_all(robot):
    results = {}
    for case, (_, conditions) in CASES.items():
        for alpha_cm in ALPHAS_CM:
            request = SectionRequest(altitude=robot.section_altitude, alpha=alpha_cm / 100, start=robot.start_xy,
                                     conditions=conditions)
            cross_section(case_robot(robot, case), request)  # compiled kernels warm, then the timed run
            results[case, alpha_cm] = cross_section(case_robot(robot, case), request)
            s = results[case, alpha_cm].stats
            print(f"case {case} alpha {alpha_cm} cm: {s['border_poses']} border poses, {s['seconds']:.2f} s",
                  file=sys.stderr)
    return results


def fmt_length(v: float) -> str:
    return f"{v:.2f}" if v < 1000 else f"{v / 1000:.1f} km"


def tables(results) -> str:
    out = []
    for case, (title, conditions) in CASES.items():
        out.append(f"## Case {case}: {title}\n" if isinstance(case, int) else f"## {title[0].upper()}{title[1:]}\n")
        out.append("| alpha | border poses | in | out by condition | poses solved (propagation) | Newton it. | seconds "
                   "| polygonal area [m²] | runs of the chains |")
        out.append("|---|---|---|---|---|---|---|---|---|")
        for a in ALPHAS_CM:
            r = results[case, a]
            counts = r.count_by_condition()
            by = ", ".join(f"{k} {v}" for k, v in sorted(counts.items()) if k != "none")
            s = r.stats
            closed = sum(c.closed for c in r.polygons.chains)
            runs = [run["condition"] for c in r.polygons.chains for run in c.runs()]
            by_run = ", ".join(f"{k} {runs.count(k)}" for k in sorted(set(runs)))
            out.append(f"| {a} cm | {s['border_poses']} | {counts.get('none', 0)} | {by} | {s['propagation_poses_solved']} "
                       f"| {s['propagation_newton_iterations']} | {s['seconds']:.2f} | {r.polygons.area:.4f} "
                       f"({closed} closed chains) | {len(runs)}: {by_run} |")
        out.append("")
        out.append("Per cable, over the in poses of the border: maximal tension at the winch [N] / maximal rest "
                   "length [m].\n")
        out.append("| alpha | " + " | ".join(f"cable {i + 1}" for i in range(6)) + " |")
        out.append("|---|" + "---|" * 6)
        for a in ALPHAS_CM:
            r = results[case, a]
            cells = [f"{t:.0f} / {fmt_length(length)}" for t, length in zip(r.max_tension_at_winch, r.max_rest_length)]
            out.append(f"| {a} cm | " + " | ".join(cells) + " |")
        out.append("")
        for a in ALPHAS_CM:
            out.append(f"![case {case}, alpha {a} cm](figures/case{case}_alpha{a}cm.png)")
        out.append("")
    return "\n".join(out)


def main() -> None:
    robot = load_robot()
    results = run_all(robot)
    for (case, a), r in results.items():
        plot_section(r, case_robot(robot, case), DOCS / "figures" / f"case{case}_alpha{a}cm.png", dpi=80)
    summary = {f"case{c}_alpha{a}cm": {"border_poses": r.stats["border_poses"], "seconds": r.stats["seconds"],
                                       "counts": r.count_by_condition(),
                                       "max_tension_at_winch": np.round(r.max_tension_at_winch, 1).tolist(),
                                       "max_rest_length": np.round(r.max_rest_length, 3).tolist(),
                                       "polygon_area": r.polygons.area,
                                       "perimeter": r.polygons.perimeter}
               for (c, a), r in results.items()}
    (DOCS / "paper_cases.json").write_text(json.dumps(summary, indent=1) + "\n")
    template = (DOCS / "paper_cases.template.md").read_text()
    (DOCS / "paper_cases.md").write_text(template.replace("{{TABLES}}", tables(results)))


if __name__ == "__main__":
    main()
