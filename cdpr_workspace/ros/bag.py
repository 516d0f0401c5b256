"""Bags in the rosbag2 layout, MCAP storage: what ``ros2 bag record`` writes.

A bag is a directory ``<bag>/`` with ``metadata.yaml`` (rosbag2 version 9, Jazzy)
and ``<bag>_0.mcap``: MCAP profile ``ros2``, one ``ros2msg`` schema per type (the
.msg text followed by its dependencies), channels with encoding ``cdr`` and the
metadata ``offered_qos_profiles`` and ``topic_type_hash``, and a ``rosbag2``
metadata record holding the same YAML as metadata.yaml.  Serialisation of
messages is the caller's (bytes in); this module does file I/O only.

Crash safety and indexes: the MCAP file is chunked and indexed as rosbag2's
default MCAP profile writes it (chunk and message indexes, statistics and the
summary at close), so Foxglove's and Lichtblick's indexed reader opens it and
seeks.  A chunk is closed at least every CHUNK_PERIOD seconds (by a thread of
the writer when messages wait, and at each new topic) and goes to the file in
one ``pwrite`` together with an empty-summary footer that the next write
overwrites, so the file on disk is a complete streamable MCAP after every
chunk: a killed process (SIGKILL included) loses at most the last
CHUNK_PERIOD of messages, and ``bag recover`` then rebuilds the summary and
the indexes.  ``fsync`` runs at most every FSYNC_PERIOD seconds and at close.
``metadata.yaml`` is written at open, at each new topic, after each chunk (it
counts the messages on disk) and at close.  A write that fails (disk full) is
rolled back to the last complete chunk and raises :class:`BagError`; what was
written stays readable.  ``bag_recovery.recover`` rebuilds a finished bag from
any leftover file.
"""

from __future__ import annotations

import json
import os
import re
import struct
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import yaml
from mcap.writer import CompressionType, Writer

from ..errors import OperationError

BAG_VERSION = 9
PRIMITIVES = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
}
SEPARATOR = "=" * 80
MCAP_MAGIC = b"\x89MCAP0\r\n"
#: Footer record (opcode 0x02, length 20) with no summary, then the magic: what
#: makes the file a complete MCAP between two messages.
OPEN_FOOTER = b"\x02" + struct.pack("<QQQI", 20, 0, 0, 0) + MCAP_MAGIC
FSYNC_PERIOD = 1.0  # s
#: Longest time a message waits in memory for its chunk to be written [s].
CHUNK_PERIOD = 1.0
#: A chunk is closed at this size too (rosbag2's MCAP default is 768 KiB) [bytes].
CHUNK_BYTES = 786_432
#: metadata.yaml is rewritten with each chunk, and at most this often [s].
METADATA_PERIOD = CHUNK_PERIOD


class BagError(OperationError):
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


class _DurableFile:
    """The stream the MCAP writer writes to: bytes collect in memory and
    :meth:`commit` puts them on disk in one pwrite, followed by OPEN_FOOTER."""

    def __init__(self, path: Path):
        self.fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self.committed = 0  # bytes of complete records on disk
        self.pending = bytearray()
        self.last_sync = time.monotonic()

    def write(self, data) -> int:
        self.pending += data
        return len(data)

    def tell(self) -> int:
        return self.committed + len(self.pending)

    def flush(self) -> None:
        pass

    def pending_bytes(self) -> int:
        return len(self.pending)

    def commit(self, final: bool = False) -> None:
        data = bytes(self.pending) + (b"" if final else OPEN_FOOTER)
        try:
            done = 0
            while done < len(data):
                done += os.pwrite(self.fd, data[done:], self.committed + done)
        except OSError:
            # Back to the last complete state: the records before, and the footer.
            self.pending.clear()
            try:
                os.ftruncate(self.fd, self.committed)
                os.pwrite(self.fd, OPEN_FOOTER, self.committed)
            except OSError:
                pass
            raise
        self.committed += len(self.pending)
        self.pending.clear()
        if final:
            os.ftruncate(self.fd, self.committed)
        if final or time.monotonic() - self.last_sync >= FSYNC_PERIOD:
            os.fsync(self.fd)
            self.last_sync = time.monotonic()

    def close(self) -> None:
        os.close(self.fd)


class BagWriter:
    """Write one bag directory; thread-safe.  ``close()`` finalises it.

    ``schemas``: type name -> (schema text, type hash) for types this machine
    does not have (recovering a bag); otherwise they are read from the installed
    .msg files.
    """

    def __init__(self, directory: str | Path, schemas: dict | None = None, file_name: str | None = None,
                 *, fresh: bool = True):
        self.directory = Path(directory)
        if fresh and self.directory.exists() and any(self.directory.iterdir()):
            raise BagError(f"bag: directory {str(self.directory)!r} exists and is not empty")
        self.directory.mkdir(parents=True, exist_ok=True)
        self.file_name = file_name or f"{self.directory.name}_0.mcap"
        self._stream = _DurableFile(self.directory / self.file_name)
        # Chunked and indexed, without compression: every reader opens it
        # without extra codecs.
        self._writer = Writer(self._stream, compression=CompressionType.NONE, use_chunking=True,
                              chunk_size=CHUNK_BYTES)
        self._writer.start(profile="ros2", library="cdpr_workspace")
        # add_metadata flushes the writer's buffer (the header) first: the file is
        # a complete, empty MCAP from the start.
        self._writer.add_metadata("cdpr_workspace", {"writer": f"chunked, a complete file after every chunk "
                                                               f"(at least every {CHUNK_PERIOD:g} s)"})
        self._stream.commit()
        self._known_schemas = dict(schemas or {})
        # (topic, type) -> its channel: a topic whose type changes while it is
        # recorded gets a channel per type, as MCAP allows.
        self._topics: dict[tuple[str, str], _Topic] = {}
        self._latest_type: dict[str, str] = {}
        self._schemas: dict[str, int] = {}
        self._lock = threading.Lock()
        self._first: int | None = None
        self._last: int | None = None
        self._metadata_written = 0.0
        self.closed = False
        self.error: str | None = None  # why recording stopped, when a write failed
        self._dirty = False  # messages in memory, not yet in a chunk on disk
        self._chunk_started = time.monotonic()  # when the oldest waiting message came
        self._on_disk: dict[tuple[str, str], int] = {}  # messages per topic in chunks on disk
        self._write_metadata()
        # Messages reach the file within CHUNK_PERIOD even when no message comes
        # after them (a killed process loses at most that much).
        self._stop = threading.Event()
        threading.Thread(target=self._keep_chunks, name="bag_chunks", daemon=True).start()

    def _keep_chunks(self) -> None:
        while not self._stop.wait(CHUNK_PERIOD / 4):
            with self._lock:
                if self.closed:
                    return
                if self._dirty and time.monotonic() - self._chunk_started >= CHUNK_PERIOD:
                    try:
                        self._commit_chunk()
                    except BagError:
                        return

    def _commit_chunk(self) -> None:
        """Close the chunk in progress and put it on disk, then metadata.yaml
        (under the lock)."""
        self._writer.flush()
        try:
            self._stream.commit()
        except OSError as error:
            self.error = f"bag: writing {str(self.directory)!r} failed ({error.strerror}); recording stopped"
            self._abandon()
            raise BagError(self.error) from None
        self._dirty = False
        self._on_disk = {key: t.count for key, t in self._topics.items()}
        self._try_metadata()

    def _write_metadata(self) -> None:
        """metadata.yaml as it stands now, replaced atomically."""
        text = yaml.safe_dump({"rosbag2_bagfile_information": self.metadata()}, sort_keys=False)
        tmp = self.directory / ".metadata.yaml.tmp"
        tmp.write_text(text)
        os.replace(tmp, self.directory / "metadata.yaml")
        self._metadata_written = time.monotonic()

    def add_topic(self, topic: str, type_name: str, qos_profiles: list[dict]) -> None:
        """Declare a topic of a type before its first message (idempotent).  The
        same topic with another type gets a channel of its own."""
        with self._lock:
            self._check_open()
            if (topic, type_name) in self._topics:
                return
            known = self._known_schemas.get(type_name)
            if type_name not in self._schemas:
                text = known[0] if known else schema_text(type_name)  # bytes as recovered, or text
                self._schemas[type_name] = self._writer.register_schema(
                    name=type_name, encoding="ros2msg", data=text if isinstance(text, bytes) else text.encode())
            digest = known[1] if known else type_hash(type_name)
            if self._dirty:  # the messages before the new topic go out first
                self._commit_chunk()
            channel = self._writer.register_channel(
                topic=topic,
                message_encoding="cdr",
                schema_id=self._schemas[type_name],
                metadata={
                    "offered_qos_profiles": yaml.safe_dump(qos_profiles, sort_keys=False),
                    "topic_type_hash": digest,
                },
            )
            self._topics[(topic, type_name)] = _Topic(topic, type_name, qos_profiles, digest, channel)
            self._latest_type[topic] = type_name
            self._write_metadata()

    def write(self, topic: str, data: bytes, log_time: int, publish_time: int | None = None,
              type_name: str | None = None) -> None:
        """One serialised (CDR) message of ``type_name`` (default: the type the
        topic was last added with); times in nanoseconds since the epoch."""
        with self._lock:
            self._check_open()
            entry = self._topics.get((topic, type_name or self._latest_type.get(topic, "")))
            if entry is None:
                raise BagError(f"topic: {topic!r} was not added to the bag")
            self._writer.add_message(
                channel_id=entry.channel,
                log_time=int(log_time),
                data=bytes(data),
                publish_time=int(log_time if publish_time is None else publish_time),
                sequence=entry.count,
            )
            if not self._dirty:
                self._dirty, self._chunk_started = True, time.monotonic()
            entry.count += 1
            self._first = log_time if self._first is None else min(self._first, log_time)
            self._last = log_time if self._last is None else max(self._last, log_time)
            if self._stream.pending_bytes() >= CHUNK_BYTES or time.monotonic() - self._chunk_started >= CHUNK_PERIOD:
                self._commit_chunk()

    @property
    def message_count(self) -> int:
        """Messages written (those of the chunk in progress included)."""
        return sum(t.count for t in self._topics.values())

    @property
    def messages_on_disk(self) -> int:
        """Messages in chunks on disk: what a kill now would leave."""
        return sum(self._on_disk.values())

    def flush(self) -> None:
        """Put the chunk in progress on disk now (the node does after each
        border it records: a border is worth a chunk of its own)."""
        with self._lock:
            self._check_open()
            if self._dirty:
                self._commit_chunk()

    def size_bytes(self) -> int:
        """Bytes of the bag's files on disk now."""
        try:
            return sum(f.stat().st_size for f in self.directory.iterdir() if f.is_file())
        except OSError:  # the directory was removed under us: nothing readable there
            return 0

    def metadata(self) -> dict:
        """metadata.yaml's content: the messages in chunks on disk."""
        start = self._first or 0
        duration = (self._last or 0) - start
        on_disk = {key: self._on_disk.get(key, 0) for key in self._topics}
        count = sum(on_disk.values())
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
                    "message_count": on_disk[key],
                }
                for key, t in self._topics.items()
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

    def _try_metadata(self) -> None:
        try:
            self._write_metadata()
        except OSError:  # a full disk: the MCAP file stays the reference
            pass

    def _abandon(self) -> None:
        """Stop after a failed write: the file keeps its last complete state."""
        self.closed = True
        self._stop.set()
        self._try_metadata()
        try:
            self._stream.close()
        except OSError:
            pass

    def close(self) -> None:
        """Write the rosbag2 record, the MCAP summary and metadata.yaml (idempotent).

        On a full disk the summary may not fit: the bag then stays as it was after
        its last message (readable, without summary) and BagError says so."""
        with self._lock:
            if self.closed:
                return
            self.closed = True
            self._stop.set()
            self._on_disk = {key: t.count for key, t in self._topics.items()}  # after finish(), all of them
            info = self.metadata()
            try:
                self._writer.add_metadata("rosbag2",
                                          {"serialized_metadata": yaml.safe_dump(info, sort_keys=False)})
                self._writer.finish()
                self._stream.commit(final=True)
                self._stream.close()
                self._write_metadata()
            except OSError as error:
                self.error = f"bag: finishing {str(self.directory)!r} failed ({error.strerror})"
                self._abandon()
                raise BagError(self.error + "; every message written so far stays readable") from None

    def _check_open(self) -> None:
        if self.closed:
            raise BagError(f"bag: {str(self.directory)!r} is closed")

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def new_bag_directory(parent: Path, name: str) -> Path:
    """Create ``parent/name`` (or ``name_1``, ``name_2``, ... when taken) atomically:
    two processes never share a bag directory."""
    parent.mkdir(parents=True, exist_ok=True)
    for k in range(10_000):
        directory = parent / (name if k == 0 else f"{name}_{k}")
        try:
            directory.mkdir()
            return directory
        except FileExistsError:
            continue
    raise BagError(f"bag: no free directory name {name}_* left in {str(parent)!r}")
