"""Every command's JSON answer, this tree against a baseline commit, value for value.

The answers a refactor must leave bit-identical, each computed by each tree's
own package in a process of its own (the baseline from a `git worktree` under
/tmp, as bench/bench_speed.py makes it): IK (first and all solutions, a turned
platform, a slack-cable search with no solution), FK from IK's rest lengths,
pose checks, a path with its margins and first violation, cross-sections of
the paper's cases 1-3 with polygons, and with pose and vertex certificates and
certified grid cells.  Timings ("seconds" keys) are left out; every other
value, float to the last digit, must be equal.
Run: .venv/bin/python scripts/compare_results.py [BASELINE_COMMIT]
"""

from __future__ import annotations

import contextlib
import io
import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PATH_CSV = "x,y,z\n3,8,2\n2,8,2\n0.5,8,2\n"
COMMANDS = (
    ["ik", "--position", "3", "8", "2"],
    ["ik", "--position", "3", "8", "2", "--all"],
    ["ik", "--position", "2.5", "9", "1.5", "--rpy", "0.05", "-0.03", "0.2"],
    ["ik", "--position", "1", "5", "2"],
    ["fk", "--rest-length", "{rest_lengths}", "--guess", "3", "8", "2", "0", "0", "0"],
    ["fk", "--rest-length", "{rest_lengths}", "--all"],
    ["check", "--position", "3", "8", "2", "--conditions", "tension,ground"],
    ["check", "--position", "0.5", "8", "2", "--conditions", "tension,ground"],
    ["path", "--file", "{path_csv}", "--conditions", "tension,ground"],
    ["section", "--alpha", "0.05"],
    ["section", "--alpha", "0.05", "--conditions", "tension"],
    ["section", "--alpha", "0.02", "--conditions", "tension,ground"],
    ["section", "--alpha", "0.1", "--conditions", "tension,ground", "--rpy", "0.05", "0", "0.1", "--start", "2.5",
     "7.5"],
    ["section", "--alpha", "0.1", "--conditions", "tension,ground", "--certify", "--certify-depth", "1"],
)


def _timeless(value):
    if isinstance(value, dict):
        return {k: _timeless(v) for k, v in value.items() if "seconds" not in k}
    if isinstance(value, list):
        return [_timeless(v) for v in value]
    return value


def worker(tree: str) -> None:
    sys.path.insert(0, tree)
    import cdpr_workspace
    from cdpr_workspace.cli import main

    assert str(Path(cdpr_workspace.__file__).resolve()).startswith(str(Path(tree).resolve())), "wrong tree"
    answers, rest_lengths = [], None
    with tempfile.TemporaryDirectory() as scratch:
        path_csv = Path(scratch, "path.csv")
        path_csv.write_text(PATH_CSV)
        for command in COMMANDS:
            argv = []
            for a in command:
                if a == "{rest_lengths}":
                    argv += [repr(v) for v in rest_lengths]
                else:
                    argv.append(a.format(path_csv=path_csv))
            out = io.StringIO()
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
                code = main(argv)
            if code == 2:  # a command this script spells wrong compares nothing
                raise SystemExit(f"{' '.join(argv)}: refused as input (exit code 2)")
            answer = json.loads(out.getvalue()) if out.getvalue().strip() else None
            if command[:2] == ["ik", "--position"] and rest_lengths is None:
                rest_lengths = answer["solutions"][0]["rest_length"]
            answers.append({"command": " ".join(command), "exit": code, "answer": _timeless(answer)})
    print(json.dumps(answers))


def _differences(a, b, where: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{where}.{k}: only in one" for k in a.keys() ^ b.keys()]
        for k in a.keys() & b.keys():
            out += _differences(a[k], b[k], f"{where}.{k}")
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{where}: {len(a)} against {len(b)} items"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in _differences(x, y, f"{where}[{i}]")]
    return [] if a == b else [f"{where}: {a!r} against {b!r}"]


def main(commit: str) -> int:
    sys.path[:0] = [str(ROOT / "bench"), str(ROOT / "scripts")]
    from bench_speed import baseline_tree
    from compare_labels import sections

    base, this = sections(baseline_tree(commit), __file__), sections(ROOT, __file__)
    print(f"baseline {commit} against this tree")
    total = 0
    for a, b in zip(base, this):
        found = _differences(a, b)
        total += len(found)
        print(f"{'identical' if not found else f'{len(found)} differences'}: {a['command']}")
        for line in found[:5]:
            print("    " + line)
    print("identical answers" if total == 0 else f"{total} differences")
    return 0 if total == 0 else 1


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--worker":
        worker(sys.argv[2])
    else:
        sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "HEAD"))
