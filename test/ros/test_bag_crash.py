"""Bags that survive their writer: SIGKILL of a real recording process, SIGHUP,
a full disk (a file-size limit), simultaneous opens, and `bag recover`.

Every bag is read back by rosbags (which needs metadata.yaml and a complete
MCAP file) and by mcap's own readers, without this package's help.
"""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from test.support.ros_fixtures import Running

from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from cdpr_workspace.ros.bag import BagWriter, new_bag_directory  # noqa: E402
from cdpr_workspace.ros.bag import recover  # noqa: E402
from test.support.bags import has_summary, mcap_count, rosbags_strings  # noqa: E402

CLI = [sys.executable, "-m", "cdpr_workspace.cli"]
ROOT = Path(__file__).resolve().parents[2]


def test_a_killed_recorder_leaves_every_message_readable(tmp_path):
    """`cdpr-workspace record` killed with SIGKILL while messages arrive at 200 Hz:
    rosbags and mcap read the bag as it is, a contiguous run of the published
    messages; `bag recover` then finishes it with the same messages."""
    client = Running.client_only()
    publisher = client.client_node.create_publisher(String, "/crash_test", QoSProfile(
        depth=100, reliability=ReliabilityPolicy.RELIABLE))
    bag = tmp_path / "killed"
    recorder = subprocess.Popen([*CLI, "record", "--output", str(bag), "/crash_test"], stderr=subprocess.PIPE,
                                text=True)
    try:
        k = 0
        end = time.monotonic() + 60.0
        while time.monotonic() < end:  # until the recorder has written some messages
            publisher.publish(String(data=f"m{k}"))
            k += 1
            time.sleep(0.005)
            if k % 100 == 0 and (bag / "metadata.yaml").exists() and len(rosbags_strings(bag)) >= 50:
                break
        for _ in range(37):  # and some more, killed at an arbitrary moment
            publisher.publish(String(data=f"m{k}"))
            k += 1
            time.sleep(0.005)
        recorder.send_signal(signal.SIGKILL)
        recorder.wait(timeout=30)
    finally:
        client.client_node.destroy_publisher(publisher)
        client.stop()
    got = rosbags_strings(bag)
    assert len(got) >= 50
    first = int(got[0][1:])
    assert got == [f"m{first + n}" for n in range(len(got))]  # no gap, in order
    assert mcap_count(bag) == (len(got), len(got))
    assert not has_summary(bag)

    done = subprocess.run([*CLI, "bag", "recover", str(bag)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report["messages"] == len(got) and report["dropped_bytes"] == 0
    assert rosbags_strings(bag) == got and has_summary(bag)


def test_a_killed_node_keeps_its_recorded_borders(tmp_path):
    """The node computes the start-up section, records it (2 messages) and is
    killed with SIGKILL: both are readable as they are."""
    bags = tmp_path / "bags"
    node = subprocess.Popen([*CLI, "serve", "--record", str(bags), "--ros-args", "-r", "__node:=killed_node",
                             "-p", "compute_on_start:=true"], stderr=subprocess.PIPE, text=True)
    try:
        end = time.monotonic() + 90.0
        bag = None
        while time.monotonic() < end:
            found = list(bags.glob("*_????_??_??-??_??_??/metadata.yaml"))
            # A complete MCAP from the open on: readable while it is being written.
            if found and sum(mcap_count(found[0].parent)) == 4:
                bag = found[0].parent
                break
            time.sleep(0.2)
        assert bag is not None, "the start-up section was not recorded"
    finally:
        node.send_signal(signal.SIGKILL)
        node.wait(timeout=30)
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        topics = sorted(conn.topic for conn, _, _ in reader.messages())
    assert topics == ["/killed_node/border", "/killed_node/border_markers"]


def test_sighup_ends_the_node_like_sigint(tmp_path):
    bags = tmp_path / "bags"
    node = subprocess.Popen([*CLI, "serve", "--record", str(bags), "--ros-args", "-r", "__node:=hup_node"],
                            stderr=subprocess.PIPE, text=True)
    end = time.monotonic() + 60.0
    while time.monotonic() < end and not list(bags.glob("*_????_??_??-??_??_??/metadata.yaml")):
        time.sleep(0.1)
    time.sleep(1.0)  # serving
    node.send_signal(signal.SIGHUP)
    _, err = node.communicate(timeout=30)
    assert node.returncode == 0, err
    (bag,) = bags.glob("*_????_??_??-??_??_??")
    assert has_summary(bag) and "closed" in err


def test_a_full_disk_stops_recording_with_one_error_and_keeps_the_bag(tmp_path):
    """A file-size limit of 1 MB stands for a full disk: the write that does not
    fit raises BagError (ENOSPC and EFBIG take the same path), the file goes back
    to its last complete chunk, and every message before stays readable."""
    script = f"""
import resource, signal, time
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (1_000_000, 1_000_000))
from rclpy.serialization import serialize_message
from std_msgs.msg import String
from cdpr_workspace.ros.bag import BagError, BagWriter
bag = BagWriter({str(tmp_path / 'full')!r})
bag.add_topic("/big", "std_msgs/msg/String", [])
errors = 0
for k in range(40):
    try:
        bag.write("/big", serialize_message(String(data=f"m{{k}} " + "x" * 100_000)), time.time_ns())
    except BagError as error:
        errors += 1
        print("ERROR", error)
        break
print("WRITTEN", bag.message_count, "ON_DISK", bag.messages_on_disk, "ERRORS", errors, "CLOSED", bag.closed)
bag.close()
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "failed" in done.stdout and "recording stopped" in done.stdout
    written = int(done.stdout.split("WRITTEN")[1].split()[0])
    on_disk = int(done.stdout.split("ON_DISK")[1].split()[0])
    # The chunk that did not fit is lost (a chunk is about 7 of these messages);
    # every message of the chunks before it stays readable.
    assert 5 <= on_disk < written < 20 and "ERRORS 1 CLOSED True" in done.stdout
    got = rosbags_strings(tmp_path / "full")
    assert [s.split()[0] for s in got] == [f"m{k}" for k in range(on_disk)]


def test_simultaneous_opens_never_share_a_directory(tmp_path):
    made: list[Path] = []
    barrier = threading.Barrier(20)

    def open_one():
        barrier.wait()
        made.append(new_bag_directory(tmp_path, "rosbag2_same_second"))

    threads = [threading.Thread(target=open_one) for _ in range(20)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(set(made)) == 20 and all(p.is_dir() for p in made)


def test_recover_drops_a_cut_off_last_record(tmp_path):
    bag = BagWriter(tmp_path / "cut")
    bag.add_topic("/t", "std_msgs/msg/String", [])
    for k in range(5):
        bag.write("/t", serialize_message(String(data=f"m{k}")), time.time_ns())
        bag.flush()  # a chunk each
    bag._abandon()
    (file,) = (tmp_path / "cut").glob("*.mcap")
    data = file.read_bytes()
    file.write_bytes(data[:data.rindex(b"m4") + 1])  # the last chunk cut in the middle, as in a crash mid-write
    report = recover(tmp_path / "cut")
    assert report.messages == 4 and report.dropped_bytes > 0
    assert rosbags_strings(tmp_path / "cut") == [f"m{k}" for k in range(4)]
    assert report.backup.exists()


def test_record_refuses_a_bad_topic_and_says_when_nothing_was_recorded(tmp_path):
    bad = subprocess.run([*CLI, "record", "--output", str(tmp_path / "a"), "bad topic!"], capture_output=True,
                         text=True, timeout=60)
    assert bad.returncode == 2 and "topic: 'bad topic!' is not a valid topic name" in bad.stderr
    assert not (tmp_path / "a").exists()
    none = subprocess.run([*CLI, "record", "--output", str(tmp_path / "b"), "/nobody_publishes_this",
                           "--duration", "1"], capture_output=True, text=True, timeout=60)
    assert none.returncode == 3 and "no publisher found for /nobody_publishes_this" in none.stderr


def test_a_topic_whose_type_changes_keeps_both_types(tmp_path):
    """A publisher restarted with another type on a recorded topic: the new
    type's messages are recorded on a channel of their own (before, they were
    lost); rosbags and mcap read both, and so does the recovered bag."""
    from std_msgs.msg import Int32

    client = Running.client_only()
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    bag = tmp_path / "retyped"
    recorder = subprocess.Popen([*CLI, "record", "--output", str(bag), "/retyped"], stderr=subprocess.PIPE, text=True)
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(recorder.stderr), daemon=True).start()

    def publish_until_recorded(publisher, make, needle):
        end = time.monotonic() + 30.0
        while not any(needle in line for line in lines) and time.monotonic() < end:
            publisher.publish(make(-1))  # discovery: may or may not be recorded
            time.sleep(0.05)
        time.sleep(0.5)
        for k in range(20):
            publisher.publish(make(k))
            time.sleep(0.01)
        time.sleep(0.5)

    try:
        strings = client.client_node.create_publisher(String, "/retyped", qos)
        publish_until_recorded(strings, lambda k: String(data=f"s{k}"), "recording /retyped (std_msgs/msg/String)")
        client.client_node.destroy_publisher(strings)
        time.sleep(0.5)
        ints = client.client_node.create_publisher(Int32, "/retyped", qos)
        publish_until_recorded(ints, lambda k: Int32(data=k), "recording /retyped (std_msgs/msg/Int32)")
        client.client_node.destroy_publisher(ints)
        recorder.send_signal(signal.SIGINT)
        recorder.wait(timeout=30)
    finally:
        client.stop()
        if recorder.poll() is None:
            recorder.kill()
    assert recorder.returncode == 0, "".join(lines)
    assert any("its type changed" in line for line in lines), "".join(lines)

    def by_type(directory):
        with AnyReader([directory], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            got: dict[str, list] = {}
            for conn, _, raw in reader.messages():
                assert conn.topic == "/retyped"
                got.setdefault(conn.msgtype, []).append(reader.deserialize(raw, conn.msgtype).data)
            return got

    got = by_type(bag)
    assert [s for s in got["std_msgs/msg/String"] if s != "s-1"] == [f"s{k}" for k in range(20)]
    assert [v for v in got["std_msgs/msg/Int32"] if v != -1] == list(range(20))
    assert mcap_count(bag) == (sum(map(len, got.values())),) * 2
    done = subprocess.run([*CLI, "bag", "recover", str(bag)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert by_type(bag) == got
