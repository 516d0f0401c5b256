"""The numerical core imports no ROS module; the ROS layer is an adapter over it."""

import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "cdpr_workspace"
CORE = ["cdpr_workspace", "cdpr_workspace.robot", "cdpr_workspace.config_file", "cdpr_workspace.cable",
        "cdpr_workspace.ik", "cdpr_workspace.ik_kernel", "cdpr_workspace.propagation_kernel", "cdpr_workspace.fk",
        "cdpr_workspace.conditions", "cdpr_workspace.border", "cdpr_workspace.polygons", "cdpr_workspace.reach",
        "cdpr_workspace.plotting", "cdpr_workspace.cli"]


def test_core_modules_load_without_ros():
    code = (f"import importlib, sys; [importlib.import_module(m) for m in {CORE!r}]; "
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'sensor_msgs', 'geometry_msgs', 'cdpr_workspace_msgs', 'visualization_msgs') "
            "or m.startswith('cdpr_workspace.ros')); print(bad); sys.exit(1 if bad else 0)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr


def test_no_ros_import_in_core_sources():
    for path in PACKAGE.glob("*.py"):
        text = path.read_text()
        assert "import rclpy" not in text and "from rclpy" not in text, path.name
        # cli.py imports the ROS layer inside the serve, call and record commands only
        # (the first test checks that importing it loads no ROS module).
        assert "from .ros" not in text or path.name == "cli.py", path.name
