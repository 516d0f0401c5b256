"""The hostile cases of issue 30 through the command line, timed: how long each
takes to be refused, bounded or finished, and what it answered.

Run: .venv/bin/python bench/bench_hostile.py  (about a minute; a markdown table
on stdout, for docs/reliability.md)
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "cdpr_workspace.cli"]


def alias_bomb(path: Path) -> Path:
    """1 KB of YAML whose first waypoint expands to 9 * 4**29 numbers."""
    lines = ["waypoints:", "  - - &a0 [1, 2, 3, 4, 5, 6, 7, 8, 9]"]
    lines += [f"    - &a{k} [*a{k - 1}, *a{k - 1}, *a{k - 1}, *a{k - 1}]" for k in range(1, 30)]
    path.write_text("\n".join(lines) + "\n")
    return path


def killed_bag(directory: Path) -> Path:
    """60 messages, the writer killed (no summary), 600 bytes zeroed mid-file."""
    sys.path.insert(0, str(ROOT))
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from cdpr_workspace.ros.bag import BagWriter

    bag = BagWriter(directory)
    bag.add_topic("/t", "std_msgs/msg/String", [])
    for k in range(60):
        bag.write("/t", serialize_message(String(data=f"m{k:03d}" + "x" * 40)), time.time_ns())
    bag.flush()
    bag._abandon()  # as SIGKILL after the chunk reached the disk
    (file,) = directory.glob("*.mcap")
    data = bytearray(file.read_bytes())
    data[len(data) // 2:len(data) // 2 + 600] = bytes(600)
    file.write_bytes(bytes(data))
    return directory


def main() -> None:
    tmp = Path(tempfile.mkdtemp())
    cases = [
        ("section --alpha 0.05 --polygon-tolerance 1e-14 --time-budget 5",
         ["section", "--alpha", "0.05", "--polygon-tolerance", "1e-14", "--time-budget", "5",
          "--json", str(tmp / "a.json")]),
        ("section --alpha 0.05 --polygon-tolerance 1e-10 --time-budget 5 (above the floor)",
         ["section", "--alpha", "0.05", "--polygon-tolerance", "1e-10", "--time-budget", "5",
          "--json", str(tmp / "b.json")]),
        ("section --alpha 0.05 --certify --time-budget 2",
         ["section", "--alpha", "0.05", "--certify", "--time-budget", "2", "--json", str(tmp / "c.json")]),
        ("section --alpha 0.01 --certify --time-budget 5",
         ["section", "--alpha", "0.01", "--certify", "--time-budget", "5", "--json", str(tmp / "d.json")]),
        ("atlas --z 1 1e6 1e-3", ["atlas", "--z", "1", "1e6", "1e-3", "--output", str(tmp / "e.h5")]),
        ("atlas --z 1 1e300 1e-300", ["atlas", "--z", "1", "1e300", "1e-300", "--output", str(tmp / "f.h5")]),
        ("atlas --scheduler 'not a url'", ["atlas", "--z", "2", "2", "1", "--scheduler", "not a url",
                                           "--output", str(tmp / "g.h5")]),
        ("path --file <1 KB alias bomb>", ["path", "--file", str(alias_bomb(tmp / "bomb.yaml"))]),
        ("bag recover <600 zeroed bytes in 60 messages>", ["bag", "recover", str(killed_bag(tmp / "bag"))]),
        ("bag recover, again", ["bag", "recover", str(tmp / "bag")]),
    ]
    print("| case | exit | seconds | on stderr (the truncation, else the last line) |")
    print("|---|---|---|---|")
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    for name, argv in cases:
        t0 = time.monotonic()
        done = subprocess.run([*CLI, *argv], capture_output=True, text=True, timeout=600, cwd=ROOT, env=env)
        seconds = time.monotonic() - t0
        lines = [line for line in done.stderr.replace("\r", "\n").splitlines() if line.strip()]
        # The line that says a result was cut, else the last one.
        said = next((line for line in lines if "truncated" in line), lines[-1] if lines else "")
        last = said.replace(str(tmp), "<tmp>").replace("|", "\\|")
        print(f"| `{name}` | {done.returncode} | {seconds:.2f} | {last[:220]} |")


if __name__ == "__main__":
    main()
