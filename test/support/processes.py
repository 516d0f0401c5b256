"""Processes of their own: a fresh interpreter, the command line."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def fresh(code: str, **env) -> str:
    """Run ``code`` in a fresh interpreter (nothing loaded yet); its stdout."""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300,
                          env={**os.environ, **env})
    assert done.returncode == 0, done.stderr
    return done.stdout


def cli_json(*argv):
    """``cdpr-workspace ARGV`` in a process of its own: (exit code, its JSON or None, stderr)."""
    done = subprocess.run([sys.executable, "-m", "cdpr_workspace.cli", *argv], capture_output=True, text=True,
                          timeout=120)
    return done.returncode, (json.loads(done.stdout) if done.stdout.strip() else None), done.stderr
