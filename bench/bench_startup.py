"""Command-line start-up: wall time of whole `cdpr-workspace` processes, this tree
against a baseline commit, in one run.

`ik --position 3 8 2` and `section --alpha 0.05` (the robot file's section, to
stdout), each run 5 times per tree in interleaved rounds after one warm-up
(numba's cache filled), median reported; this tree also with
CDPR_WORKSPACE_AOT=0 (numba's JIT instead of the ahead-of-time module).  The
baseline is checked out with `git worktree` under /tmp, as bench_speed.py does,
and run with this venv's interpreter, its own package first on sys.path.
Run: .venv/bin/python bench/bench_startup.py [BASELINE_COMMIT] [RUNS]
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = {"ik": ["ik", "--position", "3", "8", "2"], "section 5 cm": ["section", "--alpha", "0.05"]}


def wall(tree: Path, argv: list[str], env: dict) -> float:
    code = f"import sys; sys.path.insert(0, {str(tree)!r}); from cdpr_workspace.cli import main; sys.exit(main())"
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code, *argv], check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, cwd="/tmp",
                   env={**os.environ, **env})
    return time.perf_counter() - t0


def main(commit: str, runs: int) -> None:
    sys.path.insert(0, str(ROOT / "bench"))
    from bench_ik import machine
    from bench_speed import baseline_tree

    trees = {"baseline": (baseline_tree(commit), {}), "this tree": (ROOT, {}),
             "this tree, JIT": (ROOT, {"CDPR_WORKSPACE_AOT": "0"})}
    print(f"machine: {machine()}; baseline {commit}; median of {runs} runs, wall time of the process [s]")
    print(f"{'command':>14} | " + " | ".join(f"{name:>14}" for name in trees))
    for label, argv in COMMANDS.items():
        times: dict[str, list[float]] = {name: [] for name in trees}
        for tree, env in trees.values():
            wall(tree, argv, env)  # numba's cache filled for this tree
        for _ in range(runs):
            for name, (tree, env) in trees.items():
                times[name].append(wall(tree, argv, env))
        print(f"{label:>14} | " + " | ".join(f"{statistics.median(t):>14.3f}" for t in times.values()), flush=True)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "39357a5", int(sys.argv[2]) if len(sys.argv) > 2 else 5)
