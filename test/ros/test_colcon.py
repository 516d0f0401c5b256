"""The repository as a ROS 2 user gets it: in a workspace's src/, built by
colcon, run from install/ with nothing but install/setup.bash sourced.

colcon (colcon-common-extensions, in requirements.txt) builds with the
project's venv as the ROS underlay (the ros-jazzy-* wheels); the interface
package is nested in msg_defs/, where colcon does not look by itself (it stops
at a package), hence the two base paths the README gives.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from test.support.colcon_ws import BASE_PATHS, VENV_BIN, clean_env, colcon_build, copy_checkout, in_underlay
from test.support.ros_fixtures import Running

from geometry_msgs.msg import Pose  # noqa: E402

from cdpr_workspace_msgs.srv import SolveIK  # noqa: E402

@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    """The repository in a workspace's src/, built by colcon.  The copy holds
    what `make setup` built in this checkout (numba's cache, the ahead-of-time
    module, the certification formulas), as a workspace whose src/ holds a
    set-up checkout has them: the install step's warm-up then loads every
    kernel from the cache (seconds) instead of compiling it (about three
    minutes).  Compiling from nothing is what `make setup` runs (the same
    cdpr_workspace.warmup); bench/bench_colcon.py times the recipe's build
    from a fresh clone."""
    assert (VENV_BIN / "colcon").is_file(), "colcon is missing: `make setup` installs colcon-common-extensions"
    ws = tmp_path_factory.mktemp("ws")
    copy_checkout(ws / "src" / "cdpr_workspace", with_setup_builds=True)
    listed = in_underlay(ws, f"colcon list --names-only --base-paths {' '.join(BASE_PATHS)}", 120)
    assert listed.stdout.split() == ["cdpr_workspace", "cdpr_workspace_msgs"], listed.stdout + listed.stderr
    built, seconds = colcon_build(ws)
    assert built.returncode == 0, built.stdout[-3000:] + built.stderr[-3000:]
    print(f"colcon build: {seconds:.0f} s")
    return ws


def _sourced(ws: Path, command: str, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", "-c", f"source {ws}/install/setup.bash && {command}"], env=clean_env(),
                          capture_output=True, text=True, cwd="/", **kwargs)


def test_installed_layout(workspace):
    install = workspace / "install"
    for path in ("cdpr_workspace/lib/cdpr_workspace/workspace_node", "cdpr_workspace/lib/cdpr_workspace/cdpr-workspace",
                 "cdpr_workspace/share/cdpr_workspace/config/marionet_crane.yaml",
                 "cdpr_workspace/share/cdpr_workspace/launch/workspace.launch.py",
                 "cdpr_workspace/share/ament_index/resource_index/packages/cdpr_workspace",
                 "cdpr_workspace_msgs/share/cdpr_workspace_msgs/action/ComputeCrossSection.action"):
        assert (install / path).is_file(), path


def test_plain_source_of_install_setup_is_enough(workspace):
    """With nothing but install/setup.bash sourced (PATH /usr/bin:/bin, no
    AMENT_PREFIX_PATH), the shell's python3 imports rclpy and the installed
    package: the install chains the venv's local_setup.bash, the underlay it
    was built on."""
    done = _sourced(workspace, "python3 -c 'import rclpy, cdpr_workspace_msgs.srv, cdpr_workspace; "
                    "print(cdpr_workspace.__file__)' && echo $AMENT_PREFIX_PATH", timeout=120)
    assert done.returncode == 0, done.stderr
    where, prefixes = done.stdout.split()
    assert where.startswith(str(workspace / "install")), where
    assert str(VENV_BIN.parent) in prefixes.split(":") and str(workspace / "install" / "cdpr_workspace") in prefixes


def test_installed_code_and_data_come_from_install(workspace):
    done = _sourced(workspace, f"{sys.executable} -c 'import cdpr_workspace, cdpr_workspace_msgs.action; "
                    "from cdpr_workspace.model.robot import default_robot_path; "
                    "print(cdpr_workspace.__file__, cdpr_workspace_msgs.__file__, default_robot_path())'",
                    timeout=120)
    assert done.returncode == 0, done.stderr
    paths = done.stdout.split()
    assert len(paths) == 3 and all(p.startswith(str(workspace / "install")) for p in paths), paths
    ik = _sourced(workspace, f"{workspace}/install/cdpr_workspace/lib/cdpr_workspace/cdpr-workspace ik "
                  "--position 3 8 2", timeout=120)
    assert ik.returncode == 0 and '"MARIONET-CRANE"' in ik.stdout, ik.stderr


def test_installed_node_serves_in_its_namespace(workspace):
    share = workspace / "install/cdpr_workspace/share/cdpr_workspace/config/marionet_crane.yaml"
    exe = workspace / "install/cdpr_workspace/lib/cdpr_workspace/workspace_node"
    node = subprocess.Popen(
        ["bash", "-c", f"source {workspace}/install/setup.bash && exec {exe} --ros-args -r __ns:=/crane1 "
         f"-p robot_file:={share}"], env=clean_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    client = Running.client_only()
    try:
        pose = Pose()
        pose.position.x, pose.position.y, pose.position.z = 3.0, 8.0, 2.0
        pose.orientation.w = 1.0
        response = client.call_raw(SolveIK, "/crane1/cdpr_workspace/solve_ik", SolveIK.Request(pose=pose), 60.0)
        assert response.success and response.robot == "MARIONET-CRANE" and len(response.solutions) == 1
    finally:
        client.stop()
        node.terminate()
        out, _ = node.communicate(timeout=30)
    assert node.returncode == 0, out
    assert str(share) in out  # the robot named by -p, from the installed share directory
