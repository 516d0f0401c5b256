"""`bag recover` on damaged and hostile input: every intact message after a
damaged region kept, an earlier backup never overwritten, non-MCAP files
refused untouched, every malformed input a one-line error."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from cdpr_workspace.ros.bag import BagWriter
from cdpr_workspace.ros.bag import recover

from test.support.bags import mcap_count, rosbags_strings

CLI = [sys.executable, "-m", "cdpr_workspace.cli"]


def killed_bag(directory: Path, count: int = 60, payload: int = 40) -> Path:
    """A bag as a killed writer leaves it: messages, the open footer, no summary,
    and metadata.yaml as written at open."""
    bag = BagWriter(directory)
    bag.add_topic("/t", "std_msgs/msg/String", [])
    for k in range(count):
        bag.write("/t", serialize_message(String(data=f"m{k:03d}" + "x" * payload)), time.time_ns())
    bag.flush()
    bag._abandon()  # as SIGKILL after the chunk reached the disk: no close(), no summary
    (file,) = directory.glob("*.mcap")
    return file


def offsets_of_messages(file: Path) -> list[int]:
    data = file.read_bytes()
    return [k for k in range(len(data)) if data.startswith(b"m0", k) or data.startswith(b"m1", k)]


def run_cli(*args) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, "bag", "recover", *map(str, args)], capture_output=True, text=True, timeout=120)


def test_a_zeroed_hole_loses_only_the_messages_in_it(tmp_path):
    """600 zeroed bytes in the middle of 60 messages: the scan resynchronises on
    the next record, so every message outside the hole is kept."""
    file = killed_bag(tmp_path / "b")
    data = bytearray(file.read_bytes())
    start = len(data) // 2
    data[start:start + 600] = bytes(600)
    file.write_bytes(bytes(data))
    intact = sum(1 for k in range(60) if (f"m{k:03d}".encode() in data))
    report = recover(tmp_path / "b")
    assert report.damaged_regions >= 1 and report.dropped_bytes >= 600
    kept = rosbags_strings(tmp_path / "b")
    assert len(kept) == report.messages
    # Every message whose bytes are whole outside the hole is back (a message cut by
    # the hole's edges is the only other loss).
    assert report.messages >= intact - 2 and report.messages < 60
    assert kept == sorted(kept)  # in order
    assert mcap_count(tmp_path / "b") == (report.messages, report.messages)


def test_recovering_twice_never_overwrites_the_backup(tmp_path):
    file = killed_bag(tmp_path / "b")
    original = file.read_bytes()
    first = recover(tmp_path / "b")
    assert first.backup.read_bytes() == original and first.messages == 60
    second = recover(tmp_path / "b")  # complete now: nothing to do
    assert second.complete and second.backup is None
    assert first.backup.read_bytes() == original
    # A damaged recovered file recovered again: a second backup, the first one kept.
    data = bytearray(file.read_bytes())
    data[-30:] = bytes(30)  # its summary damaged
    file.write_bytes(bytes(data))
    third = recover(tmp_path / "b")
    assert third.backup != first.backup and third.backup.name.endswith(".orig.1")
    assert first.backup.read_bytes() == original and third.messages == 60


@pytest.mark.parametrize("content", [os.urandom(4096), bytes(4096), b"\x89MCAP0\r\n", b"12345678"],
                         ids=["random", "zeros", "magic only", "8 bytes"])
def test_a_file_that_is_not_mcap_is_refused_untouched(tmp_path, content):
    directory = tmp_path / "b"
    directory.mkdir()
    (directory / "b_0.mcap").write_bytes(content)
    done = run_cli(directory)
    assert done.returncode == 2, done.stderr
    assert "not an MCAP file" in done.stderr and done.stderr.count("\n") == 1
    assert sorted(p.name for p in directory.iterdir()) == ["b_0.mcap"]
    assert (directory / "b_0.mcap").read_bytes() == content


def raw_bag(directory: Path, qos: str = "[]\n", schema: bytes = b"string data\n", count: int = 5,
            schema_of_channel: int | None = None, stray_channel: int | None = None) -> None:
    """An MCAP written by mcap's own writer, with no metadata.yaml: a channel's
    QoS text and a schema's bytes as given; ``schema_of_channel``: the schema id
    the channel names (one not in the file); ``stray_channel``: one more message
    on that channel id (never declared)."""
    from mcap.writer import Writer

    directory.mkdir()
    with open(directory / f"{directory.name}_0.mcap", "wb") as f:
        writer = Writer(f)
        writer.start(profile="ros2", library="test")
        sid = writer.register_schema("std_msgs/msg/String", "ros2msg", schema)
        cid = writer.register_channel("/t", "cdr", schema_of_channel or sid,
                                      {"offered_qos_profiles": qos, "topic_type_hash": ""})
        for k in range(count):
            writer.add_message(cid, k + 1, serialize_message(String(data=f"m{k}")), k + 1)
        if stray_channel is not None:
            writer.add_message(stray_channel, count + 1, serialize_message(String(data="stray")), count + 1)
        writer.finish()


def test_unknown_channels_schemas_and_bad_qos_are_dropped_not_tracebacks(tmp_path):
    # A channel pointing at a schema that is not in the file: its messages dropped.
    raw_bag(tmp_path / "a", schema_of_channel=77)
    report = recover(tmp_path / "a")
    assert report.messages == 0 and report.dropped_messages == 5
    # Unreadable QoS YAML: the topic is kept, without QoS.
    raw_bag(tmp_path / "b", qos="[: :\n")
    assert recover(tmp_path / "b").messages == 5
    assert rosbags_strings(tmp_path / "b") == [f"m{k}" for k in range(5)]
    # A schema whose text is not UTF-8: kept as the bytes it was.
    raw_bag(tmp_path / "c", schema=b"string d\xffta\n")
    assert recover(tmp_path / "c").messages == 5
    assert mcap_count(tmp_path / "c") == (5, 5)
    # A message of a channel the file never declared: dropped, the others kept.
    raw_bag(tmp_path / "d", stray_channel=99)
    report = recover(tmp_path / "d")
    assert report.messages == 5 and report.dropped_messages == 1


def test_directories_and_pipes_in_the_bag_are_one_line_errors(tmp_path):
    directory = tmp_path / "d"
    (directory / "d_0.mcap").mkdir(parents=True)
    done = run_cli(directory)
    assert done.returncode == 2 and "is a directory" in done.stderr and done.stderr.count("\n") == 1
    other = tmp_path / "m"
    killed_bag(other, count=3)
    (other / "metadata.yaml").unlink()
    (other / "metadata.yaml").mkdir()
    done = run_cli(other)
    assert done.returncode == 2 and "metadata" in done.stderr and "is a directory" in done.stderr
    fifo = tmp_path / "f"
    fifo.mkdir()
    os.mkfifo(fifo / "f_0.mcap")
    t0 = time.monotonic()
    done = run_cli(fifo)
    assert done.returncode == 2 and "not a regular file" in done.stderr and time.monotonic() - t0 < 30


def test_the_cli_reports_what_it_did(tmp_path):
    killed_bag(tmp_path / "b", count=4)
    done = run_cli(tmp_path / "b")
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report["messages"] == 4 and not report["already_complete"] and report["backup"].endswith(".orig")
    again = run_cli(tmp_path / "b")
    assert again.returncode == 0 and json.loads(again.stdout)["already_complete"]
    assert "already complete" in again.stderr


def test_metadata_follows_the_messages_without_a_close(tmp_path):
    """metadata.yaml counts the messages within METADATA_PERIOD of the last one,
    with no later message to trigger it: a killed writer leaves it current."""
    import yaml

    from cdpr_workspace.ros.bag import METADATA_PERIOD

    bag = BagWriter(tmp_path / "m")
    bag.add_topic("/t", "std_msgs/msg/String", [])
    for k in range(3):
        bag.write("/t", serialize_message(String(data=f"m{k}")), time.time_ns())
    deadline = time.monotonic() + 3 * METADATA_PERIOD + 2

    def count() -> int:
        info = yaml.safe_load((tmp_path / "m" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        return info["message_count"]

    while count() != 3 and time.monotonic() < deadline:
        time.sleep(0.1)
    assert count() == 3
    bag._abandon()  # as a kill: never closed


def test_a_closed_bag_is_chunked_and_indexed(tmp_path):
    """What Foxglove's indexed reader needs: chunk indexes with message indexes
    in the summary; mcap's seeking reader reads every message through them and
    seeks by time."""
    from mcap.reader import SeekingReader

    bag = BagWriter(tmp_path / "i")
    bag.add_topic("/a", "std_msgs/msg/String", [])
    bag.add_topic("/b", "std_msgs/msg/String", [])
    t0 = 1_700_000_000_000_000_000
    for k in range(3000):
        bag.write("/a" if k % 3 else "/b", serialize_message(String(data=f"m{k}" + "x" * 500)), t0 + k * 1000)
        if k % 700 == 0:
            bag.flush()
    bag.close()
    (file,) = (tmp_path / "i").glob("*.mcap")
    with open(file, "rb") as f:
        reader = SeekingReader(f)
        summary = reader.get_summary()
        assert summary.statistics.message_count == 3000 and len(summary.chunk_indexes) >= 3
        assert all(index.message_index_offsets for index in summary.chunk_indexes)
        assert sum(1 for _ in reader.iter_messages()) == 3000
        later = [m.log_time for _, _, m in reader.iter_messages(start_time=t0 + 2500 * 1000)]
        assert later == [t0 + k * 1000 for k in range(2500, 3000)]
        assert sum(1 for _ in reader.iter_messages(topics=["/b"])) == 1000


def test_a_killed_writer_loses_at_most_the_last_chunk_period(tmp_path):
    """Messages written more than CHUNK_PERIOD before a kill are on disk, read
    by the streaming reader, with no write after them to push them out."""
    from mcap.reader import NonSeekingReader

    from cdpr_workspace.ros.bag import CHUNK_PERIOD

    bag = BagWriter(tmp_path / "k")
    bag.add_topic("/t", "std_msgs/msg/String", [])
    for k in range(50):
        bag.write("/t", serialize_message(String(data=f"m{k}")), time.time_ns())
    time.sleep(CHUNK_PERIOD * 1.5 + 0.5)
    bag.write("/t", serialize_message(String(data="last")), time.time_ns())
    bag._abandon()  # as SIGKILL: the last message was still in memory
    (file,) = (tmp_path / "k").glob("*.mcap")
    with open(file, "rb") as f:
        got = [m.data for _, _, m in NonSeekingReader(f).iter_messages()]
    assert len(got) == 50


def test_an_unchunked_bag_is_rebuilt_with_indexes(tmp_path):
    """A finished bag without chunks (as this package wrote them before): recover
    rebuilds it chunked and indexed, the original kept."""
    from mcap.reader import SeekingReader
    from mcap.writer import Writer

    directory = tmp_path / "old"
    directory.mkdir()
    with open(directory / "old_0.mcap", "wb") as f:
        writer = Writer(f, use_chunking=False)
        writer.start(profile="ros2", library="test")
        sid = writer.register_schema("std_msgs/msg/String", "ros2msg", b"string data\n")
        cid = writer.register_channel("/t", "cdr", sid, {"offered_qos_profiles": "[]\n", "topic_type_hash": ""})
        for k in range(7):
            writer.add_message(cid, k + 1, serialize_message(String(data=f"m{k}")), k + 1)
        writer.finish()
    (directory / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  message_count: 7\n")
    report = recover(directory)  # complete but for its indexes
    assert not report.complete and report.messages == 7 and report.backup.exists()
    with open(directory / "old_0.mcap", "rb") as f:
        reader = SeekingReader(f)
        assert reader.get_summary().chunk_indexes and sum(1 for _ in reader.iter_messages()) == 7
    assert recover(directory).complete
