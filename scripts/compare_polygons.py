"""Polygonal borders and path answers, this tree against a baseline commit, to the bit.

What compare_labels.py does not cover: the vertices and areas of the polygonal
border of cases 1, 2 and 3 (no condition; tension; tension + ground) on
MARIONET-CRANE at z = 2 m from (3, 8), alpha = 5, 2 and 1 cm, and a path check
(reached flags, conditions, solutions, first violation) over 3 m of the section
into the ground condition; both located by the continuation kernel's following.  Each tree
computes them in its own process (the baseline from a `git worktree` under /tmp,
as bench/bench_speed.py makes it).
Run: .venv/bin/python scripts/compare_polygons.py [BASELINE_COMMIT]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ALPHAS = (0.05, 0.02, 0.01)


def worker(tree: str) -> None:
    sys.path[:0] = [tree, str(ROOT / "scripts")]
    import numpy as np
    from compare_labels import paper_sections

    from cdpr_workspace import load_robot
    try:
        from cdpr_workspace.reach.path import PathRequest, check_path
    except ImportError:  # a tree before the layer subpackages (2026-12-18)
        from cdpr_workspace.path import PathRequest, check_path

    robot = load_robot()
    out = {}
    for case, alpha, r in paper_sections(robot, ALPHAS):
        out[f"case {case} at {alpha * 100:g} cm"] = [c.vertices.tolist() for c in r.polygons.chains] + [
            r.polygons.area]
    positions = np.array([[3, 8, 2], [2, 8, 2], [0.5, 8, 2], [0.5, 10, 2.5]], dtype=float)
    res = check_path(robot, PathRequest(positions=positions, conditions=("tension", "ground")))
    violation = res.first_violation
    out["path"] = [res.reachable.tolist(), [str(c) for c in res.condition], res.y.tolist(),
                   None if violation is None else [violation.arc_length, violation.condition]]
    print(json.dumps(out))


def main(commit: str) -> int:
    sys.path[:0] = [str(ROOT / "bench"), str(ROOT / "scripts")]
    from bench_speed import baseline_tree
    from compare_labels import sections

    base, this = sections(baseline_tree(commit), __file__), sections(ROOT, __file__)
    print(f"baseline {commit} against this tree")
    different = [key for key in base if base[key] != this.get(key)]
    for key in base:
        print(f"{key:>22}: {'DIFFERENT' if key in different else 'identical'}")
    return 1 if different else 0


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--worker":
        worker(sys.argv[2])
    else:
        sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "50b231d"))
