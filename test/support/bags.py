"""Bags read back without the package's help: by rosbags and by mcap's own readers."""

from __future__ import annotations

from pathlib import Path

from mcap.reader import NonSeekingReader, make_reader
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore


def rosbags_strings(bag: Path) -> list[str]:
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        return [reader.deserialize(raw, conn.msgtype).data for conn, _, raw in reader.messages()
                if conn.msgtype == "std_msgs/msg/String"]


def mcap_count(bag: Path) -> tuple[int, int]:
    (file,) = bag.glob("*.mcap")
    with open(file, "rb") as f:
        seeking = sum(1 for _ in make_reader(f).iter_messages())
    with open(file, "rb") as f:
        streaming = sum(1 for _ in NonSeekingReader(f).iter_messages())
    return seeking, streaming


def has_summary(bag: Path) -> bool:
    (file,) = bag.glob("*.mcap")
    with open(file, "rb") as f:
        return make_reader(f).get_summary() is not None
