"""``bag recover``: a finished bag from whatever a crash or a damaged disk left.

The MCAP file is read record by record (opcode, length, content, each content
parsed by the ``mcap`` package's record types), and so is a chunk whose CRC
fails.  A record that does not parse —
a region zeroed or overwritten, a record cut off by a crash — is skipped: the
scan **resynchronises** on the next offset where a valid record starts and the
record after it starts validly too, so every intact message after a damaged
region is kept.  A message whose channel, or a channel whose schema, is not in
the file is dropped and counted, never a traceback.

Nothing is lost by recovering:

- a file that is not MCAP (no magic and header) is refused, untouched;
- a complete bag (an MCAP summary with chunk indexes, a metadata.yaml that
  counts its messages) is left as it is ("already complete"); one written
  unchunked (by an earlier version) is rebuilt chunked and indexed;
- the recovered bag is written first into a hidden directory beside the
  original; the original is then kept as ``<file>.orig`` (``.orig.1``, ... when
  that name is taken: an earlier backup is never overwritten) before the
  recovered file takes its name, so at every instant the directory holds the
  original under one of its two names.
"""

from __future__ import annotations

import os
import shutil
import stat
import struct
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path

import yaml

from ...model.config_file import short
from .errors import BagError
from .storage import MCAP_MAGIC, BagWriter

#: Largest MCAP file recovered (read into memory) [bytes].
MAX_RECOVER_BYTES = 8 << 30


@dataclass(frozen=True)
class Recovery:
    """What :func:`recover` found and did."""

    directory: Path
    messages: int
    topics: int
    #: Bytes of the file that held no readable record (damaged or cut off).
    dropped_bytes: int
    #: Where the original is kept; None when nothing was changed.
    backup: Path | None
    #: Damaged regions skipped, and messages or channels dropped for want of
    #: their channel or schema.
    damaged_regions: int = 0
    dropped_messages: int = 0
    complete: bool = False  # the bag was already complete: nothing changed

    def as_dict(self) -> dict:
        return {"directory": str(self.directory), "messages": self.messages, "topics": self.topics,
                "dropped_bytes": self.dropped_bytes, "damaged_regions": self.damaged_regions,
                "dropped_messages": self.dropped_messages, "already_complete": self.complete,
                "backup": None if self.backup is None else str(self.backup)}


def _parsers():
    from mcap import records as R
    from mcap.opcode import Opcode

    return {Opcode.HEADER: R.Header.read, Opcode.FOOTER: R.Footer.read, Opcode.SCHEMA: R.Schema.read,
            Opcode.CHANNEL: R.Channel.read, Opcode.MESSAGE: R.Message.read, Opcode.CHUNK: R.Chunk.read,
            Opcode.MESSAGE_INDEX: R.MessageIndex.read, Opcode.CHUNK_INDEX: R.ChunkIndex.read,
            Opcode.ATTACHMENT: R.Attachment.read, Opcode.ATTACHMENT_INDEX: R.AttachmentIndex.read,
            Opcode.STATISTICS: R.Statistics.read, Opcode.METADATA: R.Metadata.read,
            Opcode.METADATA_INDEX: R.MetadataIndex.read, Opcode.SUMMARY_OFFSET: R.SummaryOffset.read,
            Opcode.DATA_END: R.DataEnd.read}


class _Scanner:
    """The records of an MCAP file's bytes, skipping what does not parse."""

    def __init__(self, data: bytes, start: int = len(MCAP_MAGIC)):
        from mcap.data_stream import ReadDataStream
        from mcap.opcode import Opcode

        self.data, self.start, self.parsers, self.stream = data, start, _parsers(), ReadDataStream
        self.message, self.chunk = Opcode.MESSAGE, Opcode.CHUNK
        self.damaged = 0  # regions skipped
        self.dropped_bytes = 0

    def _plausible(self, pos: int, cut_ok: bool = False) -> bool:
        """A record header at ``pos`` whose length fits the file (or the end);
        ``cut_ok``: a record cut off by the end of the file counts too (what a
        crash mid-write leaves)."""
        data = self.data
        if pos == len(data) or data[pos:pos + 8] == MCAP_MAGIC:
            return True
        if data[pos] not in self.parsers:
            return False
        if pos + 9 > len(data):
            return cut_ok
        return cut_ok or pos + 9 + struct.unpack_from("<Q", data, pos + 1)[0] <= len(data)

    def record_at(self, pos: int):
        """(record, end offset) of a valid record at ``pos``, else None."""
        data = self.data
        if pos + 9 > len(data) or data[pos] not in self.parsers:
            return None
        opcode = data[pos]
        length = struct.unpack_from("<Q", data, pos + 1)[0]
        end = pos + 9 + length
        if end > len(data):
            return None
        from mcap.exceptions import McapError

        stream = self.stream(BytesIO(data[pos + 9:end]))
        try:
            record = (self.parsers[opcode](stream, length) if opcode == self.message
                      else self.parsers[opcode](stream))
        except (McapError, struct.error, UnicodeDecodeError, ValueError, OverflowError, MemoryError, KeyError):
            return None
        if stream.count > length:
            return None
        return record, end

    def _resync(self, pos: int) -> int:
        """The first offset after ``pos`` where a valid record starts and is
        followed by a plausible one (the file's end counts)."""
        import numpy as np

        data = self.data
        view = np.frombuffer(data, dtype=np.uint8, offset=pos, count=len(data) - pos)
        candidates = np.flatnonzero(np.isin(view, np.fromiter(self.parsers, dtype=np.uint8))) + pos
        for p in candidates.tolist():
            found = self.record_at(p)
            if found is not None and self._plausible(found[1]):
                return p
        return len(data)

    def records(self):
        data = self.data
        pos = self.start
        from mcap.records import Footer

        while pos < len(data):
            if data[pos:pos + 8] == MCAP_MAGIC and pos + 8 == len(data):
                return  # the closing magic
            # A record is taken when it parses and what follows starts like a
            # record (or the file's end, or a record the end cut off): a record
            # whose tail was overwritten is not taken with garbage in it.
            found = self.record_at(pos)
            if found is None or not self._plausible(found[1], cut_ok=True):
                nxt = self._resync(pos + 1)
                self.damaged += 1
                self.dropped_bytes += nxt - pos
                pos = nxt
                continue
            record, end = found
            pos = end
            if isinstance(record, Footer):
                continue  # an open footer (the writer's) or the final one: records may follow
            yield record


def _chunk_records(chunk, scanner: _Scanner):
    """The records inside a chunk.  A damaged one (its CRC fails) is scanned
    record by record like the file, so its intact records are kept; a damaged
    compressed chunk cannot be, and is dropped whole (counted)."""
    from mcap.stream_reader import breakup_chunk

    try:
        return breakup_chunk(chunk, validate_crc=True)
    except Exception:  # noqa: BLE001 -- a damaged chunk: a CRC, a codec or a parse error
        pass
    if chunk.compression:
        scanner.damaged += 1
        scanner.dropped_bytes += len(chunk.data)
        return []
    inner = _Scanner(chunk.data, start=0)
    found = list(inner.records())
    scanner.damaged += max(1, inner.damaged)
    scanner.dropped_bytes += inner.dropped_bytes
    return found


def _regular(path: Path, what: str) -> None:
    try:
        info = path.lstat()
    except FileNotFoundError:
        return
    except OSError as error:
        raise BagError(f"bag: cannot read {short(str(path))} ({error.strerror})") from None
    if not stat.S_ISREG(info.st_mode):
        kind = "a directory" if stat.S_ISDIR(info.st_mode) else "not a regular file (a pipe, a device or a link)"
        raise BagError(f"bag: {what} {short(str(path))} is {kind}, expected a file")


def _complete(source: Path, directory: Path) -> bool:
    """An MCAP with its summary and chunk indexes (an unchunked bag of an older
    version is rebuilt, for indexed readers), and a metadata.yaml that counts
    its messages."""
    from mcap.reader import make_reader

    try:
        with open(source, "rb") as stream:
            summary = make_reader(stream).get_summary()
        if summary is None or summary.statistics is None:
            return False
        if summary.statistics.message_count and not summary.chunk_indexes:
            return False
        info = yaml.safe_load((directory / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        return int(info["message_count"]) == summary.statistics.message_count
    except Exception:  # noqa: BLE001 -- anything unreadable: not complete
        return False


def _free_backup(source: Path) -> Path:
    for k in range(10_000):
        backup = source.with_name(source.name + (".orig" if k == 0 else f".orig.{k}"))
        if not os.path.lexists(backup):
            return backup
    raise BagError(f"bag: no free backup name {source.name}.orig.* left")


def recover(directory: str | Path) -> Recovery:
    """Rebuild a finished bag (summary, rosbag2 record, metadata.yaml) in
    ``directory`` from its MCAP file (module docstring).  BagError, in one line,
    for anything that cannot be recovered; the directory is then unchanged."""
    from mcap.records import Channel, Chunk, Message, Schema

    directory = Path(directory)
    if not directory.is_dir():
        raise BagError(f"bag: {short(str(directory))} is not a bag directory")
    files = sorted(directory.glob("*.mcap"))
    if len(files) != 1:
        raise BagError(f"bag: expected one .mcap file in {short(str(directory))}, found {len(files)}")
    source = files[0]
    _regular(source, "file")
    _regular(directory / "metadata.yaml", "metadata")
    size = source.stat().st_size
    if size > MAX_RECOVER_BYTES:
        raise BagError(f"bag: {short(str(source))} is {size} bytes, more than {MAX_RECOVER_BYTES} recoverable")
    data = source.read_bytes()
    scanner = _Scanner(data)
    first = scanner.record_at(len(MCAP_MAGIC)) if data.startswith(MCAP_MAGIC) else None
    if first is None or type(first[0]).__name__ != "Header":
        raise BagError(f"bag: {short(str(source))} is not an MCAP file (no MCAP magic and header); left as it is")
    if _complete(source, directory):
        return Recovery(directory, 0, 0, 0, None, complete=True)

    schemas, channels, messages = {}, {}, []
    for record in scanner.records():
        for r in _chunk_records(record, scanner) if isinstance(record, Chunk) else [record]:
            if isinstance(r, Schema):
                schemas[r.id] = r
            elif isinstance(r, Channel):
                channels[r.id] = r
            elif isinstance(r, Message):
                messages.append(r)
    usable = {cid: c for cid, c in channels.items() if c.schema_id in schemas}
    kept = [m for m in messages if m.channel_id in usable]
    dropped = len(messages) - len(kept)
    # Messages in the order they were logged (a resynchronised scan keeps file order).
    kept.sort(key=lambda m: m.log_time)

    work = directory / ".recovering"
    shutil.rmtree(work, ignore_errors=True)
    try:
        _write(work, source.name, schemas, usable, kept)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    backup = _free_backup(source)
    try:
        os.link(source, backup)  # the original under its second name first
    except OSError:
        shutil.copy2(source, backup)
    os.replace(work / source.name, source)
    os.replace(work / "metadata.yaml", directory / "metadata.yaml")
    shutil.rmtree(work, ignore_errors=True)
    return Recovery(directory, len(kept), len({c.topic for c in usable.values()}), scanner.dropped_bytes, backup,
                    damaged_regions=scanner.damaged, dropped_messages=dropped)


def _write(work: Path, file_name: str, schemas: dict, channels: dict, messages: list) -> None:
    known = {s.name: (s.data, _channels_hash(channels, s.id)) for s in schemas.values()}
    bag = BagWriter(work, schemas=known, file_name=file_name)
    topic_types = {}
    for channel in channels.values():
        try:
            qos = yaml.safe_load(channel.metadata.get("offered_qos_profiles", "[]")) or []
        except yaml.YAMLError:
            qos = []  # unreadable QoS: the topic is kept without it
        if not isinstance(qos, list):
            qos = []
        type_name = schemas[channel.schema_id].name
        bag.add_topic(channel.topic, type_name, qos)
        topic_types[channel.id] = (channel.topic, type_name)
    for m in messages:
        topic, type_name = topic_types[m.channel_id]
        bag.write(topic, m.data, m.log_time, m.publish_time, type_name)
    bag.close()


def _channels_hash(channels: dict, schema_id: int) -> str:
    """The type hash the channels of a schema recorded (rosbag2's topic_type_hash)."""
    for channel in channels.values():
        if channel.schema_id == schema_id:
            return channel.metadata.get("topic_type_hash", "")
    return ""
