"""check_pose round trip, one client, one host: the node is `cdpr-workspace serve`
in its own process, the client calls check_pose at random poses within 0.5 m of
(3, 8, 2) m, without a seed (the answer depends on the request alone) and with
the previous answer's solution as an explicit seed (a controller on a path).
Run: .venv/bin/python bench/bench_latency.py [CALLS]   (default 1000 per mode)
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import test.conftest  # noqa: E402,F401  (reserves this run's ROS domain)

import numpy as np  # noqa: E402

from bench_ik import machine  # noqa: E402
from test.ros_fixtures import Running, spin_until_done  # noqa: E402
from test.test_node import pose  # noqa: E402

from cdpr_workspace.ros.qos import CLIENT_QOS  # noqa: E402
from cdpr_workspace_msgs.srv import CheckPose  # noqa: E402


def main(calls: int) -> None:
    print(f"machine: {machine()}; ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']}")
    node = subprocess.Popen([sys.executable, "-m", "cdpr_workspace.cli", "serve", "--ros-args", "-r",
                             "__node:=latency_node"], stderr=subprocess.DEVNULL)
    client = Running.client_only()
    try:
        cli = client.client_node.create_client(CheckPose, "/latency_node/check_pose", qos_profile=CLIENT_QOS)
        assert cli.wait_for_service(timeout_sec=60.0)
        time.sleep(0.5)
        rng = np.random.default_rng(0)
        for mode in ("no seed", "seed"):
            latencies, seed = [], None
            for k in range(calls + 20):
                x, y = 3.0 + rng.uniform(-0.5, 0.5), 8.0 + rng.uniform(-0.5, 0.5)
                req = CheckPose.Request(pose=pose(x, y, 2.0))
                if mode == "seed" and seed is not None:
                    req.use_seed, req.seed = True, seed
                t0 = time.perf_counter()
                future = cli.call_async(req)
                spin_until_done(client.client_executor, future, 10.0)
                dt = time.perf_counter() - t0
                if k >= 20:  # warm-up
                    latencies.append(dt)
                seed = future.result().solution
            ms = np.array(latencies) * 1e3
            print(f"check_pose, {mode}: p50 {np.percentile(ms, 50):.2f} ms, p99 {np.percentile(ms, 99):.2f} ms, "
                  f"max {ms.max():.2f} ms over {calls} calls")
        client.client_node.destroy_client(cli)
    finally:
        client.stop()
        node.terminate()
        node.wait(timeout=30)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 1000)
