"""Run the benchmarks docs/performance.template.md names and write
docs/performance.md: each ``{{bench: SCRIPT ARGS}}`` line becomes the command,
the machine, the date and the commit it ran on, then the benchmark's own output
(a markdown table as it is, anything else as a code block).  The prose of the
template explains the numbers without quoting them, so that the page cannot
drift from what the benchmarks measure.
Run: .venv/bin/python scripts/performance_report.py [NAME ...]   (make performance;
about 15 min on 2 cores; NAMEs: only the benchmarks whose script contains one,
the others keep their tables from the current page)
"""

from __future__ import annotations

import os
import platform
import re
import subprocess
import sys
import time
from datetime import date
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TEMPLATE = ROOT / "docs" / "performance.template.md"
PAGE = ROOT / "docs" / "performance.md"
PLACEHOLDER = re.compile(r"^\{\{bench: (?P<command>[^}]+)\}\}$", re.M)
#: Marks each generated block in the page, so that a partial run keeps the others.
BEGIN, END = "<!-- bench: {} -->", "<!-- end bench -->"
#: Longest a benchmark may run [s].
TIMEOUT = 1800


def machine() -> str:
    """CPU model, cores, memory and the versions every number depends on."""
    import numba
    import numpy

    cpu = "unknown CPU"
    memory = ""
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name"))
        kib = next(int(line.split()[1]) for line in open("/proc/meminfo") if line.startswith("MemTotal"))
        memory = f", {kib / 2**20:.0f} GiB"
    except (OSError, StopIteration):
        pass
    return (f"{cpu}, {os.cpu_count()} cores{memory}; Python {platform.python_version()}, numpy {numpy.__version__}, "
            f"numba {numba.__version__}")


def commit() -> str:
    """The commit measured, "+changes" when the tree differs from it."""
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                          check=True).stdout.strip()
    # (the page itself, which this script is rewriting, does not count)
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".",
                            f":!{PAGE.relative_to(ROOT)}"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.strip()
    return head + ("+changes" if dirty else "")


def run(command: str, where: str) -> str:
    """The generated block of one benchmark."""
    argv = command.split()
    t0 = time.monotonic()
    done = subprocess.run([sys.executable, *argv], cwd=ROOT, capture_output=True, text=True, timeout=TIMEOUT,
                          env=dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST"))
    if done.returncode != 0:
        raise SystemExit(f"performance_report: {command} failed (exit {done.returncode}):\n{done.stderr[-3000:]}")
    output = done.stdout.strip()
    lines = output.splitlines()
    table = bool(lines) and all(line.startswith("|") or not line.strip() for line in lines[:2]) \
        and any(line.startswith("|---") for line in lines)
    body = output if table else f"```\n{output}\n```"
    header = (f"`.venv/bin/python {command}` — {where}; {date.today().isoformat()}, commit {commit()}, "
              f"{time.monotonic() - t0:.0f} s:")
    return "\n".join([BEGIN.format(command), header, "", body, END])


def previous_blocks() -> dict[str, str]:
    """The generated blocks of the current page, by command."""
    if not PAGE.exists():
        return {}
    text = PAGE.read_text()
    found = re.finditer(r"<!-- bench: (?P<command>[^>]+?) -->\n.*?" + re.escape(END), text, re.S)
    return {m["command"]: m[0] for m in found}


def main(names: list[str]) -> None:
    template = TEMPLATE.read_text()
    where = machine()
    blocks = previous_blocks()
    commands = [m["command"].strip() for m in PLACEHOLDER.finditer(template)]

    def page() -> str:
        # A benchmark not run yet keeps its table, or its placeholder line.
        return PLACEHOLDER.sub(lambda m: blocks.get(m["command"].strip(), m[0]), template)

    for command in commands:
        if names and not any(name in command.split()[0] for name in names):
            continue
        print(f"performance_report: {command}", file=sys.stderr, flush=True)
        blocks[command] = run(command, where)
        PAGE.write_text(page())  # what is measured is kept, whatever fails next
    missing = [c for c in commands if c not in blocks]
    PAGE.write_text(page())
    print(f"performance_report: wrote {PAGE.relative_to(ROOT)}" + (f"; not measured yet: {', '.join(missing)}"
                                                                     if missing else ""), file=sys.stderr)


if __name__ == "__main__":
    main(sys.argv[1:])
