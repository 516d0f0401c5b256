"""The first hour of a user (issue 28): the node's defaults as documented,
params files that apply to nothing said so, a node that warms up before it
serves."""

from __future__ import annotations

from pathlib import Path

import yaml

from test.support.ros_fixtures import Running  # noqa: F401  (ROS or skip)

from cdpr_workspace.ros.settings import PARAMETERS, check_parameter_files  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def test_the_launch_defaults_are_the_documented_defaults():
    """launch/workspace.launch.py starts with config/node_defaults.yaml, whose
    values are the parameter table's defaults (docs/ros.md's table is that table)."""
    data = yaml.safe_load((ROOT / "config" / "node_defaults.yaml").read_text())
    values = data["/**/cdpr_workspace"]["ros__parameters"]
    defaults = {p.name: p.default for p in PARAMETERS}
    assert values and all(values[name] == defaults[name] for name in values), values
    assert values["compute_on_start"] is False and values["default_alpha"] == 0.05
    assert '"node_defaults.yaml"' in (ROOT / "launch" / "workspace.launch.py").read_text()
    page = (ROOT / "docs" / "ros.md").read_text()
    for p in PARAMETERS:
        assert p.row() in page, p.name


def test_a_params_file_for_another_node_name_is_said_so(tmp_path):
    """After -r __node:=winch_ws the file's cdpr_workspace: key applies to nothing."""
    config = str(ROOT / "config" / "cdpr_workspace.yaml")
    warnings = check_parameter_files(config, ["-r", "__node:=winch_ws"], "cdpr_workspace")
    assert len(warnings) == 1 and "has no entry for the node 'winch_ws'" in warnings[0]
    assert check_parameter_files(config, [], "cdpr_workspace") == []
    assert check_parameter_files(config, ["-r", "__ns:=/crane1"], "cdpr_workspace") == []


def test_a_node_warms_up_before_it_serves():
    """`serve` logs that its kernels are ready, from numba's cache (nothing
    compiled after make setup), before it says it serves."""
    import subprocess
    import sys
    import time

    proc = subprocess.Popen([sys.executable, "-m", "cdpr_workspace.cli", "serve", "--ros-args", "-r",
                             "__ns:=/warm_test"], stderr=subprocess.PIPE, text=True)
    lines = []
    try:
        end = time.monotonic() + 120
        for line in proc.stderr:
            lines.append(line)
            if "serving " in line or time.monotonic() > end:
                break
    finally:
        proc.terminate()
        proc.wait(30)
    ready = [k for k, line in enumerate(lines) if "kernels ready in" in line]
    serving = [k for k, line in enumerate(lines) if "serving " in line]
    assert ready and serving and ready[0] < serving[0], "".join(lines)
    assert "numba compiled" not in lines[ready[0]], lines[ready[0]]
