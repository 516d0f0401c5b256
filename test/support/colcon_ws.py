"""A colcon workspace holding this repository, built as docs/ros-workspace.md
says for a machine with the ROS wheels only: the venv's local_setup.bash (which
`make setup` writes) is the underlay, and the nested interface package is the
second base path.  Used by test/ros/test_colcon.py and bench/bench_colcon.py."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
VENV_BIN = Path(sys.executable).parent
BASE_PATHS = ["src", "src/cdpr_workspace/msg_defs"]


def clean_env(**extra) -> dict:
    """No ROS variable but discovery: install/setup.bash must bring the rest."""
    env = {"HOME": os.environ.get("HOME", "/tmp"), "PATH": "/usr/bin:/bin",
           "ROS_DOMAIN_ID": os.environ.get("ROS_DOMAIN_ID", "0"), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    env.update(extra)
    return env


def built_by_setup() -> list[str]:
    """What `make setup` built in this checkout for this machine (untracked):
    numba's on-disk cache, the ahead-of-time module and the certification
    formulas, relative to the checkout."""
    package = ROOT / "cdpr_workspace"
    built = [*package.glob("**/__pycache__/*.nbi"), *package.glob("**/__pycache__/*.nbc"),
             *package.glob("compiled/_aot*"), package / "certify" / "_closure_cache.json"]
    return [str(path.relative_to(ROOT)) for path in built if path.is_file()]


def copy_checkout(src: Path, with_setup_builds: bool) -> None:
    """The tracked files of this checkout into ``src`` (as a clone has them),
    and, when asked, what `make setup` built here (with their mtimes, which
    numba's cache index checks)."""
    files = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-z"], capture_output=True, check=True).stdout
    names = files.decode().split("\0") + (built_by_setup() if with_setup_builds else [])
    for name in names:
        if name and (ROOT / name).is_file():
            (src / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, src / name)


def in_underlay(ws: Path, command: str, timeout: float) -> subprocess.CompletedProcess:
    """``command`` in ``ws`` with the venv's local_setup.bash sourced, as the
    recipe does (PATH /usr/bin:/bin and the venv's bin only)."""
    underlay = VENV_BIN.parent / "local_setup.bash"
    if not underlay.is_file():
        raise FileNotFoundError(f"{underlay} is missing: `make setup` writes it")
    env = clean_env(PATH=os.environ["PATH"])
    return subprocess.run(["bash", "-c", f"source {underlay} && {command}"], cwd=ws, env=env,
                          capture_output=True, text=True, timeout=timeout)


def colcon_build(ws: Path, timeout: float = 900) -> tuple[subprocess.CompletedProcess, float]:
    """The recipe's `colcon build` in ``ws``: (its process, seconds)."""
    started = time.monotonic()
    built = in_underlay(ws, f"colcon build --base-paths {' '.join(BASE_PATHS)} --cmake-args "
                        "-DPython3_EXECUTABLE=$(command -v python3) -DBUILD_TESTING=OFF", timeout)
    return built, time.monotonic() - started
