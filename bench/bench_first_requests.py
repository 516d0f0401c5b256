"""A fresh node's first answers: `cdpr-workspace serve` started as `make run`
starts it (its 1 cm start-up section), then one client's first `solve_ik`,
`check_pose` and `check_path`, and a first cross-section goal (1 mm, a few
seconds of work) canceled 0.5 s in, each timed from the client; and the node's own log: its warm-up, the time
from "serving" to the start-up section's publication.

Run: .venv/bin/python bench/bench_first_requests.py [RUNS]  (about 20 s a run
with numba's cache filled by make setup; a markdown table on stdout)
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
import test.conftest  # noqa: E402,F401  (a ROS domain of this run's own)


def one_run(lines_out: list) -> dict:
    import rclpy
    from geometry_msgs.msg import Pose
    from rclpy.action import ActionClient
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from cdpr_workspace.ros.qos import CLIENT_QOS, action_services
    from cdpr_workspace_msgs.action import ComputeCrossSection
    from cdpr_workspace_msgs.srv import CheckPath, CheckPose, SolveIK

    namespace = f"first_{os.getpid()}_{len(lines_out)}"
    node_name = f"{namespace}/cdpr_workspace"  # the params file's /**/cdpr_workspace key matches it
    started = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "cdpr_workspace.cli", "serve", "--params",
                             str(ROOT / "config" / "cdpr_workspace.yaml"), "--ros-args", "-r", f"__ns:=/{namespace}"],
                            stderr=subprocess.PIPE, text=True, cwd=ROOT)
    stamps: dict[str, float] = {}
    lines: list[str] = []

    def read():
        for line in proc.stderr:
            lines.append(line.rstrip())
            now = time.monotonic()
            if "kernels ready" in line:
                stamps.setdefault("warm", now)
            if "serving " in line:
                stamps.setdefault("serving", now)
            if "start-up cross-section" in line or "z=2 m alpha=0.01 m" in line:
                stamps.setdefault("published", now)

    threading.Thread(target=read, daemon=True).start()
    context = Context()
    rclpy.init(context=context)
    node = Node("first_requests_client", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    out = {}
    try:
        end = time.monotonic() + 300
        while "serving" not in stamps and time.monotonic() < end and proc.poll() is None:
            time.sleep(0.01)
        out["start to serving [s]"] = stamps["serving"] - started
        pose = Pose()
        pose.position.x, pose.position.y, pose.position.z, pose.orientation.w = 3.0, 8.0, 2.0, 1.0
        for name, srv, request in (("solve_ik", SolveIK, SolveIK.Request(pose=pose)),
                                   ("check_pose", CheckPose, CheckPose.Request(pose=pose)),
                                   ("check_path", CheckPath, CheckPath.Request(poses=[pose, _moved(pose, 0.5)]))):
            client = node.create_client(srv, f"/{node_name}/{name}", qos_profile=CLIENT_QOS)
            assert client.wait_for_service(timeout_sec=30)
            time.sleep(0.2)  # the response path matches after the request path (ros_fixtures.SETTLE)
            t0 = time.perf_counter()
            future = client.call_async(request)
            executor.spin_until_future_complete(future, timeout_sec=60)
            out[f"first {name} [ms]"] = 1e3 * (time.perf_counter() - t0)
            answer = future.result()
            assert answer is not None, name
            assert answer.success if hasattr(answer, "success") else answer.condition != "invalid_request", name
            node.destroy_client(client)
        action = ActionClient(node, ComputeCrossSection, f"/{node_name}/compute_cross_section",
                              **action_services(CLIENT_QOS))
        assert action.wait_for_server(timeout_sec=30)
        time.sleep(0.2)
        sent = action.send_goal_async(ComputeCrossSection.Goal(alpha=0.001))
        executor.spin_until_future_complete(sent, timeout_sec=30)
        handle = sent.result()
        t_goal = time.monotonic()
        while time.monotonic() - t_goal < 0.5:
            executor.spin_once(timeout_sec=0.05)
        result = handle.get_result_async()
        t0 = time.perf_counter()
        handle.cancel_goal_async()
        executor.spin_until_future_complete(result, timeout_sec=120)
        out["first goal: cancel to result [ms]"] = 1e3 * (time.perf_counter() - t0)
        assert result.result().result.truncated_reason == "canceled", result.result().result.message
        action.destroy()
        end = time.monotonic() + 60
        while "published" not in stamps and time.monotonic() < end:
            time.sleep(0.05)
        assert "published" in stamps, "\n".join(lines)
        out["serving to start-up section [s]"] = stamps["published"] - stamps["serving"]
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
        proc.terminate()
        proc.wait(30)
    warm = next((line for line in lines if "kernels ready" in line), "")
    lines_out.append(re.sub(r"^\[\w+\] \[[\d.]+\] \[[\w.]+\]: ", "", warm))
    return out


def _moved(pose, dx):
    from geometry_msgs.msg import Pose

    moved = Pose()
    moved.position.x, moved.position.y, moved.position.z = pose.position.x - dx, pose.position.y, pose.position.z
    moved.orientation.w = 1.0
    return moved


def main(runs: int) -> None:
    warm_lines: list[str] = []
    results = [one_run(warm_lines) for _ in range(runs)]
    keys = list(results[0])
    print("| measure | " + " | ".join(f"run {k + 1}" for k in range(runs)) + " |")
    print("|---|" + "---|" * runs)
    for key in keys:
        print(f"| {key} | " + " | ".join(f"{r[key]:.1f}" if "[s]" in key else f"{r[key]:.0f}" for r in results) + " |")
    for line in warm_lines:
        print(f"\nnode log: `{line}`")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 2)
