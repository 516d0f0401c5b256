"""Border poses and labels of the three paper cases, this tree against a baseline commit.

Cases 1, 2 and 3 (no condition; tension; tension + ground) on MARIONET-CRANE at
z = 2 m from (3, 8), alpha = 10, 5, 2, 1 and 0.5 cm, polygons off.  Each tree computes
them in its own process (the baseline from a `git worktree` under /tmp, as
bench/bench_speed.py makes it); the script prints, per case and alpha, the
border poses of each, those only one of them has, the common poses whose
status or primary condition differ, and the Newton iterations.
Run: .venv/bin/python scripts/compare_labels.py [BASELINE_COMMIT]
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASES = {1: (), 2: ("tension",), 3: ("tension", "ground")}
ALPHAS = (0.1, 0.05, 0.02, 0.01, 0.005)


def paper_sections(robot, alphas, **request):
    """(case, alpha, cross-section) of the three cases at z = 2 m from (3, 8), by
    whichever tree's package the caller's sys.path gives first."""
    try:
        from cdpr_workspace.section.border import SectionRequest, cross_section
    except ImportError:  # a tree before the layer subpackages (2026-12-18)
        from cdpr_workspace.border import SectionRequest, cross_section

    for case, conditions in CASES.items():
        for alpha in alphas:
            yield case, alpha, cross_section(robot, SectionRequest(altitude=2.0, alpha=alpha, start=(3.0, 8.0),
                                                                   conditions=conditions, **request))


def worker(tree: str) -> None:
    sys.path.insert(0, tree)
    from cdpr_workspace import load_robot

    out = {}
    for case, alpha, r in paper_sections(load_robot(), ALPHAS, polygon_tolerance=None):
        out[f"{case} {alpha}"] = {
            "points": [[round(float(x), 9), round(float(y), 9), bool(i), str(c)]
                       for x, y, i, c in zip(r.x, r.y, r.inside, r.condition)],
            "iterations": r.stats["newton_iterations"], "retries": r.stats["continuation_retries"]}
    print(json.dumps(out))


def sections(tree: Path, script: str = __file__) -> dict:
    """What ``script --worker TREE`` prints (its last line, JSON), computed by ``tree``'s package in a process
    of its own."""
    done = subprocess.run([sys.executable, script, "--worker", str(tree)], capture_output=True, text=True,
                          cwd="/tmp", check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(commit: str) -> int:
    sys.path.insert(0, str(ROOT / "bench"))
    from bench_speed import baseline_tree

    base, this = sections(baseline_tree(commit)), sections(ROOT)
    print(f"baseline {commit} against this tree")
    print(f"{'case':>4} {'alpha':>6} | {'border':>13} {'only base':>9} {'only this':>9} {'status':>6} {'label':>5} "
          f"| {'iterations':>15} {'retries':>11}")
    differences = 0
    for key in base:
        a = {(x, y): (i, c) for x, y, i, c in base[key]["points"]}
        b = {(x, y): (i, c) for x, y, i, c in this[key]["points"]}
        common = a.keys() & b.keys()
        status = sum(a[p][0] != b[p][0] for p in common)
        label = sum(a[p][1] != b[p][1] for p in common)
        only_a, only_b = len(a.keys() - b.keys()), len(b.keys() - a.keys())
        differences += status + label + only_a + only_b
        case, alpha = key.split()
        print(f"{case:>4} {float(alpha) * 100:>4g}cm | {len(a):>6} {len(b):>6} {only_a:>9} {only_b:>9} {status:>6} "
              f"{label:>5} | {base[key]['iterations']:>7} {this[key]['iterations']:>7} "
              f"{base[key]['retries']:>5} {this[key]['retries']:>5}")
    print("identical borders and labels" if differences == 0 else f"{differences} differences")
    return 0 if differences == 0 else 1


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--worker":
        worker(sys.argv[2])
    else:
        sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "2e84aa5"))
