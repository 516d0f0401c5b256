"""Time docs/ros-workspace.md's colcon build on a machine with the ROS wheels
only, from a fresh clone of this checkout's HEAD (nothing `make setup` built is
in it: the install step's warm-up compiles every kernel a serving node uses).

    .venv/bin/python bench/bench_colcon.py        # after make setup (the underlay)

Prints the build's seconds in total and per package (colcon's own figures).
test/ros/test_colcon.py builds a copy that holds this checkout's compiled
cache instead, and checks the installed tree."""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from test.support.colcon_ws import ROOT, colcon_build  # noqa: E402


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="cdpr_colcon_") as tmp:
        ws = Path(tmp)
        subprocess.run(["git", "clone", "-q", str(ROOT), str(ws / "src" / "cdpr_workspace")], check=True)
        built, seconds = colcon_build(ws, timeout=1800)
        if built.returncode != 0:
            sys.exit(f"colcon build failed:\n{built.stdout[-3000:]}\n{built.stderr[-3000:]}")
        print(f"colcon build from a fresh clone: {seconds:.0f} s")
        for name, taken in re.findall(r"Finished <<< (\S+) \[([^\]]+)\]", built.stdout + built.stderr):
            print(f"  {name}: {taken}")


if __name__ == "__main__":
    main()
