"""Bags in the rosbag2 layout, MCAP storage: what ``ros2 bag record`` writes.

A bag is a directory ``<bag>/`` with ``metadata.yaml`` (rosbag2 version 9, Jazzy)
and ``<bag>_0.mcap``: MCAP profile ``ros2``, one ``ros2msg`` schema per type (the
.msg text followed by its dependencies), channels with encoding ``cdr`` and the
metadata ``offered_qos_profiles`` and ``topic_type_hash``, and a ``rosbag2``
metadata record holding the same YAML as metadata.yaml.  Serialisation of
messages is the caller's (bytes in); this module does file I/O only.
"""

from __future__ import annotations

import json
import os
import re
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

import yaml
from mcap.writer import CompressionType, Writer

BAG_VERSION = 9
PRIMITIVES = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
}
SEPARATOR = "=" * 80


class BagError(RuntimeError):
    """A bag that cannot be written (directory exists, unknown type, closed)."""


def _share_dir(package: str) -> Path:
    """share/<package> under AMENT_PREFIX_PATH, else under this interpreter's
    prefix (the venv, where the ros-jazzy wheels install, with no variable set)."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]
    for prefix in prefixes:
        path = Path(prefix) / "share" / package
        if path.is_dir():
            return path
    raise BagError(f"type: package {package!r} is not installed")


def _split(type_name: str) -> tuple[str, str]:
    """'sensor_msgs/msg/PointCloud2' -> ('sensor_msgs', 'PointCloud2')."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise BagError(f"type: {type_name!r} is not of the form package/msg/Type")


def msg_text(type_name: str) -> str:
    package, name = _split(type_name)
    path = _share_dir(package) / "msg" / f"{name}.msg"
    if not path.is_file():
        raise BagError(f"type: no message definition {str(path)!r}")
    return path.read_text()


def _dependencies(package: str, text: str) -> list[str]:
    found = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line or "=" in line.split()[0]:
            continue
        field_type = re.sub(r"\[.*?\]$", "", line.split()[0])
        field_type = re.sub(r"<=\d+$", "", field_type)
        if len(line.split()) > 2 and "=" in line:  # a constant
            continue
        if field_type in PRIMITIVES:
            continue
        if "/" not in field_type:
            field_type = "std_msgs/Header" if field_type == "Header" else f"{package}/{field_type}"
        dep_package, dep_name = field_type.split("/")[0], field_type.split("/")[-1]
        found.append(f"{dep_package}/msg/{dep_name}")
    return found


def schema_text(type_name: str) -> str:
    """The ``ros2msg`` schema of a type: its .msg text, then each dependency once
    (recursively) after a separator line and ``MSG: pkg/Type``."""
    package, _ = _split(type_name)
    main = msg_text(type_name)
    parts = [main.rstrip("\n")]
    seen = {type_name}
    queue = _dependencies(package, main)
    while queue:
        dep = queue.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        text = msg_text(dep)
        dep_package, dep_name = _split(dep)
        parts.append(f"{SEPARATOR}\nMSG: {dep_package}/{dep_name}\n{text.rstrip(chr(10))}")
        queue.extend(_dependencies(dep_package, text))
    return "\n".join(parts) + "\n"


def type_hash(type_name: str) -> str:
    """RIHS01 hash of a type, from the .json its package installs."""
    package, name = _split(type_name)
    path = _share_dir(package) / "msg" / f"{name}.json"
    try:
        hashes = json.loads(path.read_text())["type_hashes"]
    except (OSError, KeyError, ValueError):
        return ""
    return next((h["hash_string"] for h in hashes if h["type_name"] == f"{package}/msg/{name}"), "")


def _duration(ns: int) -> dict:
    return {"sec": int(ns // 1_000_000_000), "nsec": int(ns % 1_000_000_000)}


def qos_dict(profile) -> dict:
    """rosbag2's QoS dictionary of an rclpy QoSProfile."""
    def name(policy) -> str:
        return policy.name.lower()

    return {
        "history": name(profile.history),
        "depth": int(profile.depth),
        "reliability": name(profile.reliability),
        "durability": name(profile.durability),
        "deadline": _duration(profile.deadline.nanoseconds),
        "lifespan": _duration(profile.lifespan.nanoseconds),
        "liveliness": name(profile.liveliness),
        "liveliness_lease_duration": _duration(profile.liveliness_lease_duration.nanoseconds),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }


@dataclass
class _Topic:
    name: str
    type: str
    qos: list[dict]
    hash: str
    channel: int
    count: int = 0


class BagWriter:
    """Write one bag directory; thread-safe.  ``close()`` finalises it."""

    def __init__(self, directory: str | Path):
        self.directory = Path(directory)
        if self.directory.exists() and any(self.directory.iterdir()):
            raise BagError(f"bag: directory {str(self.directory)!r} exists and is not empty")
        self.directory.mkdir(parents=True, exist_ok=True)
        self.file_name = f"{self.directory.name}_0.mcap"
        self._stream = open(self.directory / self.file_name, "wb")
        # No chunk compression: every reader opens it without extra codecs.
        self._writer = Writer(self._stream, compression=CompressionType.NONE)
        self._writer.start(profile="ros2", library="cdpr_workspace")
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._lock = threading.Lock()
        self._first: int | None = None
        self._last: int | None = None
        self.closed = False

    def add_topic(self, topic: str, type_name: str, qos_profiles: list[dict]) -> None:
        """Declare a topic before its first message (idempotent)."""
        with self._lock:
            self._check_open()
            if topic in self._topics:
                return
            if type_name not in self._schemas:
                self._schemas[type_name] = self._writer.register_schema(
                    name=type_name, encoding="ros2msg", data=schema_text(type_name).encode()
                )
            digest = type_hash(type_name)
            channel = self._writer.register_channel(
                topic=topic,
                message_encoding="cdr",
                schema_id=self._schemas[type_name],
                metadata={
                    "offered_qos_profiles": yaml.safe_dump(qos_profiles, sort_keys=False),
                    "topic_type_hash": digest,
                },
            )
            self._topics[topic] = _Topic(topic, type_name, qos_profiles, digest, channel)

    def write(self, topic: str, data: bytes, log_time: int, publish_time: int | None = None) -> None:
        """One serialised (CDR) message; times in nanoseconds since the epoch."""
        with self._lock:
            self._check_open()
            entry = self._topics.get(topic)
            if entry is None:
                raise BagError(f"topic: {topic!r} was not added to the bag")
            self._writer.add_message(
                channel_id=entry.channel,
                log_time=int(log_time),
                data=bytes(data),
                publish_time=int(log_time if publish_time is None else publish_time),
                sequence=entry.count,
            )
            entry.count += 1
            self._first = log_time if self._first is None else min(self._first, log_time)
            self._last = log_time if self._last is None else max(self._last, log_time)
            # Keep what is written on disk: a crash loses at most the summary.
            self._stream.flush()

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self._topics.values())

    def size_bytes(self) -> int:
        """Bytes of the bag's files on disk now."""
        try:
            return sum(f.stat().st_size for f in self.directory.iterdir() if f.is_file())
        except OSError:  # the directory was removed under us: nothing readable there
            return 0

    def metadata(self) -> dict:
        start = self._first or 0
        duration = (self._last or 0) - start
        count = self.message_count
        return {
            "version": BAG_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": t.name,
                        "type": t.type,
                        "serialization_format": "cdr",
                        "offered_qos_profiles": t.qos,
                        "type_description_hash": t.hash,
                    },
                    "message_count": t.count,
                }
                for t in self._topics.values()
            ],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.file_name],
            "files": [
                {
                    "path": self.file_name,
                    "starting_time": {"nanoseconds_since_epoch": start},
                    "duration": {"nanoseconds": duration},
                    "message_count": count,
                }
            ],
            "custom_data": None,
            "ros_distro": "jazzy",
        }

    def close(self) -> None:
        """Write the rosbag2 record, the MCAP summary and metadata.yaml (idempotent)."""
        with self._lock:
            if self.closed:
                return
            self.closed = True
            info = self.metadata()
            self._writer.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(info, sort_keys=False)})
            self._writer.finish()
            self._stream.close()
            text = yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False)
            (self.directory / "metadata.yaml").write_text(text)

    def _check_open(self) -> None:
        if self.closed:
            raise BagError(f"bag: {str(self.directory)!r} is closed")

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
