"""check_pose while cross-sections run and wait: 6 goals of the cross-section
action at alpha = 2 mm (2 compute on the long-work pool, 4 wait), and
check_pose called back to back until they are done (at most 400 calls).  The
node in-process (4-thread executor), the client in its own context.
Run: .venv/bin/python bench/bench_starvation.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import test.conftest  # noqa: E402,F401  (reserves this run's ROS domain)

import numpy as np  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402

from bench_ik import machine  # noqa: E402
from test.support.ros_fixtures import Running, spin_until_done  # noqa: E402
from test.test_ros_package import goal, ik_pose  # noqa: E402

from cdpr_workspace.ros.qos import CLIENT_QOS, action_services  # noqa: E402
from cdpr_workspace_msgs.action import ComputeCrossSection  # noqa: E402
from cdpr_workspace_msgs.srv import CheckPose  # noqa: E402


def main() -> None:
    print(f"machine: {machine()}")
    running = Running(name="starvation")
    try:
        actions = ActionClient(running.client_node, ComputeCrossSection, "/starvation/compute_cross_section",
                               **action_services(CLIENT_QOS))
        assert actions.wait_for_server(timeout_sec=10.0)
        handles = []
        for _ in range(6):
            sent = actions.send_goal_async(goal(0.002))
            spin_until_done(running.client_executor, sent, 10.0)
            handles.append(sent.result())
        results = [h.get_result_async() for h in handles]
        checks = running.client_node.create_client(CheckPose, "/starvation/check_pose", qos_profile=CLIENT_QOS)
        assert checks.wait_for_service(timeout_sec=10.0)
        time.sleep(0.3)
        waits = []
        while not all(r.done() for r in results) and len(waits) < 400:
            t0 = time.perf_counter()
            future = checks.call_async(CheckPose.Request(pose=ik_pose()))
            spin_until_done(running.client_executor, future, 30.0)
            waits.append(time.perf_counter() - t0)
        ms = np.array(waits) * 1e3
        print(f"check_pose while 6 sections ran or waited: {len(ms)} calls, p50 {np.median(ms):.1f} ms, "
              f"p99 {np.percentile(ms, 99):.1f} ms, max {ms.max():.1f} ms")
        running.client_node.destroy_client(checks)
        actions.destroy()
    finally:
        running.stop()


if __name__ == "__main__":
    main()
