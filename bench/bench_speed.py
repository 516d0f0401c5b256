"""Cross-section speed and memory, this tree against a baseline commit, in one run.

The paper's case 3 (tension + ground) on MARIONET-CRANE at z = 2 m from (3, 8):
compute time (kernels compiled and cached before timing, best of REPEATS runs)
with polygons off and at 1 mm, poses solved, and peak resident memory of the
process, at alpha = 4, 2, 1, 0.5 cm (and 1 mm for this tree: the baseline's
dense grid refuses it).  Every measurement runs in a fresh process with the
tree's package first on sys.path.  The baseline is checked out with
`git worktree` (default: 64be970, the last commit before the compiled
propagation) under /tmp.  This tree is measured twice: on one thread
(NUMBA_NUM_THREADS=1: from the ahead-of-time module when `make setup` built it,
the same compiled code) and on numba's default pool (the cores), which solves
the poses of a wave and the polygon edges in parallel.
This VM's speed drifts by up to 1.5x over seconds, so the three are measured in
ROUNDS interleaved rounds and each keeps its best; what two threads give on the
machine at the time (bench_scaling.py) is printed before and after.
Run: .venv/bin/python bench/bench_speed.py [BASELINE_COMMIT] [REPEATS] [ROUNDS]
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ALPHAS = (0.04, 0.02, 0.01, 0.005)


def worker(tree: str, alpha: float, polygons: bool, repeats: int) -> None:
    sys.path.insert(0, tree)
    import resource
    import time

    from cdpr_workspace import load_robot
    try:
        from cdpr_workspace.section.border import SectionRequest, cross_section
    except ImportError:  # a tree before the layer subpackages (2026-12-18)
        from cdpr_workspace.border import SectionRequest, cross_section

    robot = load_robot()
    request = SectionRequest(altitude=2.0, alpha=alpha, start=(3.0, 8.0), conditions=("tension", "ground"),
                             polygon_tolerance=1e-3 if polygons else None)
    cross_section(robot, SectionRequest(altitude=2.0, alpha=0.1, start=(3.0, 8.0)))  # kernels loaded
    best, result = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = cross_section(robot, request)
        best = min(best, time.perf_counter() - t0)
    import cdpr_workspace

    assert str(Path(cdpr_workspace.__file__).resolve()).startswith(str(Path(tree).resolve())), "wrong tree"
    stats = result.stats  # trees before 2026-12-18 count the propagation's poses only in poses_solved
    solved = stats.get("propagation_poses_solved", stats["poses_solved"]) + stats.get("polygon_poses_solved", 0)
    print(json.dumps({"seconds": best, "solved": solved, "border": result.stats["border_poses"],
        "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))


def measure(tree: Path, alpha: float, polygons: bool, repeats: int, threads: int | None = None) -> dict | None:
    env = dict(os.environ, **({"NUMBA_NUM_THREADS": str(threads)} if threads else {}))
    done = subprocess.run([sys.executable, __file__, "--worker", str(tree), str(alpha), str(int(polygons)),
                           str(repeats)], capture_output=True, text=True, cwd="/tmp", env=env)
    if done.returncode != 0:
        return None
    return json.loads(done.stdout.strip().splitlines()[-1])


def baseline_tree(commit: str) -> Path:
    tree = Path(f"/tmp/cdpr_workspace_baseline_{commit}")
    if not tree.exists():
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), commit], check=True,
                       capture_output=True)
    return tree


def best_of_rounds(trees: dict, alpha: float, polygons: bool, repeats: int, rounds: int) -> dict:
    """Each tree's fastest measurement over ``rounds`` interleaved rounds."""
    best: dict = {}
    for _ in range(rounds):
        for name, (tree, threads) in trees.items():
            if alpha < 0.005 and name == "baseline":
                continue
            row = measure(tree, alpha, polygons, repeats if alpha >= 0.005 else 1, threads)
            if row is not None and (name not in best or row["seconds"] < best[name]["seconds"]):
                best[name] = row
    return best


def main(commit: str, repeats: int, rounds: int) -> None:
    sys.path.insert(0, str(ROOT / "bench"))
    from bench_ik import machine

    print(f"machine: {machine()}; baseline {commit}; best of {repeats} runs in each of {rounds} rounds")
    print(f"before: {machine_scaling()}")
    trees = {"baseline": (baseline_tree(commit), None), "1 thread": (ROOT, 1), "pool": (ROOT, None)}
    print(f"this tree on 1 thread and on numba's pool ({os.cpu_count()} cores)")
    print(f"{'alpha':>6} {'polygons':>8} | {'baseline s':>10} {'solved':>7} {'MB':>5} | {'1 thread s':>10} "
          f"{'speed-up':>8} | {'pool s':>8} {'solved':>7} {'MB':>5} {'speed-up':>8}")
    for polygons in (False, True):
        for alpha in ALPHAS + ((0.001,) if not polygons else ()):
            rows = best_of_rounds(trees, alpha, polygons, repeats, rounds)
            b, one, t = rows.get("baseline"), rows["1 thread"], rows["pool"]
            base = f"{b['seconds']:>10.3f} {b['solved']:>7} {b['rss_mb']:>5.0f}" if b else f"{'refused':>10} {'':>7} {'':>5}"
            speed = (lambda row: f"{b['seconds'] / row['seconds']:>7.1f}x" if b else f"{'':>8}")
            assert one["solved"] == t["solved"] and one["border"] == t["border"], "threads changed the result"
            print(f"{alpha * 100:>5g}cm {'1 mm' if polygons else 'off':>8} | {base} | {one['seconds']:>10.3f} "
                  f"{speed(one)} | {t['seconds']:>8.3f} {t['solved']:>7} {t['rss_mb']:>5.0f} {speed(t)}", flush=True)
    print(f"after: {machine_scaling()}")


def machine_scaling() -> str:
    """bench_scaling.py's line: what two threads give on this machine now."""
    done = subprocess.run([sys.executable, str(ROOT / "bench" / "bench_scaling.py")], capture_output=True, text=True)
    return done.stdout.strip() or done.stderr.strip()[-200:]


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--worker":
        worker(sys.argv[2], float(sys.argv[3]), bool(int(sys.argv[4])), int(sys.argv[5]))
    else:
        main(sys.argv[1] if len(sys.argv) > 1 else "64be970", int(sys.argv[2]) if len(sys.argv) > 2 else 5,
             int(sys.argv[3]) if len(sys.argv) > 3 else 3)
