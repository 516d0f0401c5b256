"""Run every bad input of test/bad_inputs.py through the command line and the
services, and write the outcome table into docs/reliability.md (from
docs/reliability.template.md), with bench/bench_hostile.py's table of the hostile
cases.  Run: .venv/bin/python scripts/reliability_report.py
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
import test.conftest  # noqa: E402,F401  (a ROS domain of this run's own, never the environment's)

from cdpr_workspace.cli import main as cli_main  # noqa: E402
from test.support.bad_inputs import ALL, SERVICE_NAMES, cli_argv, refusal, service_request  # noqa: E402
from test.support.ros_fixtures import Running  # noqa: E402


def run_cli(entry, directory) -> str:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = cli_main(cli_argv(entry, directory))
    line = err.getvalue().strip().splitlines()[-1] if err.getvalue().strip() else ""
    line = line.replace(str(directory), "<tmp>")
    ok = (code == 0 and entry.needle in line) if entry.truncates else (code == 2 and entry.needle in line)
    return f"{'✓' if ok else '✗'} exit {code}: `{line.replace('cdpr-workspace: ', '')}`"


def run_service(entry, running) -> str:
    srv_type, request = service_request(entry)
    response = running.call(srv_type, SERVICE_NAMES[entry.service], request)
    ok, message = refusal(entry, response)
    ok = ok and entry.needle in message
    what = "truncated" if entry.truncates else ("condition invalid_request" if entry.service == "check"
                                                else "success false")
    return f"{'✓' if ok else '✗'} {what}: `{message}`"


def main() -> None:
    rows = ["| # | input | command line | service |", "|---|---|---|---|"]
    running = Running({"default_alpha": 0.05})
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for k, entry in enumerate(ALL, 1):
                cli = run_cli(entry, Path(tmp)) if entry.cli else "—"
                service = run_service(entry, running) if entry.service else "—"
                rows.append(f"| {k} | {entry.name} | {cli} | {service} |")
    finally:
        running.stop()
    import subprocess
    from datetime import date

    hostile = subprocess.run([sys.executable, str(ROOT / "bench" / "bench_hostile.py")], capture_output=True,
                             text=True, check=True, timeout=1200).stdout.strip()
    template = (ROOT / "docs" / "reliability.template.md").read_text()
    text = template.replace("{{MATRIX}}", "\n".join(rows)).replace("{{HOSTILE}}", hostile)
    (ROOT / "docs" / "reliability.md").write_text(text.replace("{{HOSTILE_DATE}}", date.today().isoformat()))
    print(f"{len(ALL)} inputs written to docs/reliability.md", file=sys.stderr)


if __name__ == "__main__":
    main()
