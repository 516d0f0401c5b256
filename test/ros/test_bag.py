"""Bags: the rosbag2 layout read back by two independent readers (rosbags and
mcap_ros2), the node recording through SIGTERM / SIGINT, the standalone recorder."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from test.support.ros_fixtures import Running

from mcap.reader import make_reader  # noqa: E402
from mcap_ros2.reader import read_ros2_messages  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.rosbag2 import Reader  # noqa: E402

from cdpr_workspace.section.border import SectionRequest, cross_section  # noqa: E402
from cdpr_workspace.ros import convert  # noqa: E402
from cdpr_workspace.ros.bag import BagError, BagWriter, qos_dict  # noqa: E402
from cdpr_workspace.ros.node import LATCHED  # noqa: E402
from cdpr_workspace.ros.qos import CLIENT_QOS  # noqa: E402
from cdpr_workspace_msgs.srv import ComputeCrossSection  # noqa: E402

CLOUD = "/cdpr_workspace/border"


def clouds_rosbags(bag: Path) -> list[np.ndarray]:
    out = []
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            if conn.topic == CLOUD:
                msg = reader.deserialize(raw, conn.msgtype)
                out.append(np.frombuffer(msg.data.tobytes(), dtype=convert.CLOUD_DTYPE, count=msg.width))
    return out


def clouds_mcap_ros2(bag: Path) -> list[np.ndarray]:
    (mcap_file,) = bag.glob("*.mcap")
    return [
        np.frombuffer(bytes(m.ros_msg.data), dtype=convert.CLOUD_DTYPE, count=m.ros_msg.width)
        for m in read_ros2_messages(str(mcap_file))
        if m.channel.topic == CLOUD
    ]


@pytest.fixture(scope="module")
def sections(robot):
    return [cross_section(robot, SectionRequest(altitude=2.0, alpha=a, start=(3.0, 8.0), conditions=("ground",)))
            for a in (0.1, 0.05)]


def test_writer_round_trip_through_both_readers(tmp_path, robot, sections):
    bag_dir = tmp_path / "bag"
    with BagWriter(bag_dir) as bag:
        bag.add_topic(CLOUD, "sensor_msgs/msg/PointCloud2", [qos_dict(LATCHED)])
        for k, s in enumerate(sections):
            cloud = convert.point_cloud(s, "world", __import__("builtin_interfaces.msg").msg.Time(sec=k))
            bag.write(CLOUD, serialize_message(cloud), 1_000_000_000 * (k + 1))
    assert (bag_dir / "metadata.yaml").is_file() and (bag_dir / "bag_0.mcap").is_file()
    for read in (clouds_rosbags, clouds_mcap_ros2):
        got = read(bag_dir)
        assert len(got) == 2
        for points, s in zip(got, sections):
            np.testing.assert_allclose(points["x"], s.x, atol=1e-6)
            assert list(points["condition"]) == [convert.CONDITION_CODES[c] for c in s.condition]
    with Reader(bag_dir) as reader:  # metadata.yaml
        assert reader.message_count == 2 and reader.duration == 1_000_000_001
        (conn,) = reader.connections
        assert conn.digest.startswith("RIHS01_") and conn.ext.offered_qos_profiles[0].depth == 1
    with open(bag_dir / "bag_0.mcap", "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        records = {m.name: m.metadata for m in reader.iter_metadata()}
        schema = next(iter(reader.get_summary().schemas.values()))
    assert header.profile == "ros2" and "rosbag2" in records
    assert "serialized_metadata" in records["rosbag2"]
    assert schema.encoding == "ros2msg" and b"MSG: sensor_msgs/PointField" in schema.data


def test_writer_refuses_misuse(tmp_path):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    with pytest.raises(BagError, match="exists and is not empty"):
        BagWriter(tmp_path / "full")
    bag = BagWriter(tmp_path / "b")
    with pytest.raises(BagError, match="was not added"):
        bag.write("/nope", b"", 1)
    bag.close()
    with pytest.raises(BagError, match="is closed"):
        bag.add_topic(CLOUD, "sensor_msgs/msg/PointCloud2", [])
    bag.close()  # idempotent


def _serve(tmp_path: Path, env: dict) -> subprocess.Popen:
    params = tmp_path / "params.yaml"
    params.write_text("cdpr_workspace:\n  ros__parameters:\n    compute_on_start: true\n"
                      "    default_alpha: 0.05\n    default_conditions: [ground]\n")
    return subprocess.Popen(
        [sys.executable, "-m", "cdpr_workspace.cli", "serve", "--params", str(params), "--record",
         str(tmp_path / "bags")],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
    )


def _wait_for_line(proc: subprocess.Popen, needle: str, timeout: float = 90.0) -> list[str]:
    lines, end = [], time.monotonic() + timeout
    os.set_blocking(proc.stdout.fileno(), False)
    while time.monotonic() < end:
        line = proc.stdout.readline()
        if line:
            lines.append(line)
            if needle in line:
                return lines
        elif proc.poll() is not None:
            break
        else:
            time.sleep(0.05)
    raise AssertionError(f"{needle!r} not seen; output:\n{''.join(lines)}")


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_signal_leaves_a_readable_bag_with_every_cloud(tmp_path, robot, sig):
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    env = dict(os.environ)
    proc = _serve(tmp_path, env)
    try:
        _wait_for_line(proc, "start-up cross-section")
        # One more section through the service, then the signal.
        context = Context()
        rclpy.init(context=context)
        node = Node("signal_test_client", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        client = node.create_client(ComputeCrossSection, "/cdpr_workspace/compute_cross_section",
                                    qos_profile=CLIENT_QOS)
        assert client.wait_for_service(timeout_sec=10)
        req = ComputeCrossSection.Request(alpha=0.1, conditions=["ground"])
        future = client.call_async(req)
        executor.spin_until_future_complete(future, timeout_sec=30)
        response = future.result()
        node.destroy_client(client)
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
        assert response.success
        proc.send_signal(sig)
        output, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, output
    (bag_dir,) = (tmp_path / "bags").iterdir()
    expected = [cross_section(robot, SectionRequest(altitude=2.0, alpha=a, start=(3.0, 8.0),
                                                    conditions=("ground",))) for a in (0.05, 0.1)]
    for read in (clouds_rosbags, clouds_mcap_ros2):
        got = read(bag_dir)
        assert len(got) == 2
        for points, s in zip(got, expected):
            np.testing.assert_allclose(points["x"], s.x, atol=1e-6)
            np.testing.assert_allclose(points["y"], s.y, atol=1e-6)
    np.testing.assert_allclose(got[1]["x"], response.border.x, atol=1e-6)
    # Indexed as rosbag2 writes it: the seeking reader finds every message
    # through the summary's chunk and message indexes (what Foxglove opens).
    from mcap.reader import SeekingReader

    (file,) = bag_dir.glob("*.mcap")
    with open(file, "rb") as f:
        reader = SeekingReader(f)
        summary = reader.get_summary()
        assert summary.chunk_indexes and all(i.message_index_offsets for i in summary.chunk_indexes)
        count = summary.statistics.message_count
        assert count >= 4 and sum(1 for _ in reader.iter_messages()) == count  # two clouds, their markers


def _recorded(bag: Path, count: int, timeout: float = 60.0) -> bool:
    """Whether the bag being recorded holds ``count`` messages within ``timeout``
    s (a chunk is closed at least every second)."""
    from test.support.bags import mcap_count

    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            if mcap_count(bag)[0] >= count:
                return True
        except Exception:  # no file yet, or a chunk being written
            pass
        time.sleep(0.2)
    return False


def test_standalone_recorder(tmp_path, robot):
    running = Running({"default_alpha": 0.1})
    recorder = None
    try:
        # A first, latched cloud before the recorder starts.
        assert running.call(ComputeCrossSection, "compute_cross_section",
                            ComputeCrossSection.Request(conditions=["ground"])).success
        recorder = subprocess.Popen(
            [sys.executable, "-m", "cdpr_workspace.cli", "record", "-o", str(tmp_path / "rec"), CLOUD],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        _wait_for_line(recorder, f"recording {CLOUD}")
        # Each cloud in the bag (readable while recorded) before the next step: the
        # latched first one before the second is published (a later match would
        # get the second only), the second before the signal.
        assert _recorded(tmp_path / "rec", 1), "the latched cloud was not recorded"
        assert running.call(ComputeCrossSection, "compute_cross_section",
                            ComputeCrossSection.Request(alpha=0.05, conditions=["ground"])).success
        assert _recorded(tmp_path / "rec", 2), "the second cloud was not recorded"
        recorder.send_signal(signal.SIGINT)
        output, _ = recorder.communicate(timeout=30)
        assert recorder.returncode == 0, output
    finally:
        if recorder is not None and recorder.poll() is None:
            recorder.kill()
        running.stop()
    for read in (clouds_rosbags, clouds_mcap_ros2):
        got = read(tmp_path / "rec")
        assert [len(p) for p in got] == [len(s.x) for s in (
            cross_section(robot, SectionRequest(altitude=2.0, alpha=a, start=(3.0, 8.0), conditions=("ground",)))
            for a in (0.1, 0.05))]
    with Reader(tmp_path / "rec") as reader:
        (conn,) = reader.connections
        assert conn.msgtype == "sensor_msgs/msg/PointCloud2"
        assert conn.ext.offered_qos_profiles[0].durability.name == "TRANSIENT_LOCAL"
