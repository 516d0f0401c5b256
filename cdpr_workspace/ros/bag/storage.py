"""The MCAP file of a bag, written crash-safe (the package's docstring says
how): chunks committed in one pwrite each with an empty-summary footer after
them, fsync at most every FSYNC_PERIOD, and the rosbag2 record and summary at
close."""

from __future__ import annotations

import os
import struct
import threading
import time
from pathlib import Path

import yaml
from mcap.writer import CompressionType, Writer

from .definitions import schema_text, type_hash
from .errors import BagError
from .metadata import Topic, bag_metadata, write_metadata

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
        self._topics: dict[tuple[str, str], Topic] = {}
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
        write_metadata(self.directory, self.metadata())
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
            self._topics[(topic, type_name)] = Topic(topic, type_name, qos_profiles, digest, channel)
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
        return bag_metadata(self._topics, self._on_disk, self._first, self._last, self.file_name)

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
