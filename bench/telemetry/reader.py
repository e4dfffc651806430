"""Open a recording and read back its topics, decoded messages, metadata and attachments.

::

    rec = open_recording("run.mcap")
    for topic, log_time_ns, msg in rec.messages(["/vehicle/rotors"]):
        ...

A complete file is read through its summary and indexes (messages in log-time order). A file
without a footer (the recorder was killed) is read by scanning it front to back (messages in
file order, which is log-time order per writing thread), stopping cleanly at the damaged end;
``Recording.truncated`` tells which. Messages decode with the schema embedded in the file.
Anything wrong with the file raises a :class:`bench.errors.RecordingError` subclass.
"""

from __future__ import annotations

import io
import struct
import zlib
from collections.abc import Callable, Collection, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

from google.protobuf.message import DecodeError, Message
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Attachment, Channel, MessageIndex, Metadata, Schema
from mcap.records import Message as McapMessage
from mcap.summary import Summary
from mcap.writer import MCAP0_MAGIC

from bench.errors import CorruptRecording, RecordingError, TruncatedRecording
from bench.telemetry.scan import ScanReport, check_magic, scan
from bench.telemetry.schemas import message_class

#: (topic, log time in ns, decoded protobuf message)
Entry = tuple[str, int, Message]
#: footer record: opcode, length, summary start, summary offset start, summary CRC
_FOOTER = struct.Struct("<BQQQI")


@dataclass(frozen=True)
class TopicSummary:
    """Per-topic figures of a recording."""

    topic: str
    message_type: str
    count: int
    first_ns: int
    last_ns: int

    @property
    def rate_hz(self) -> float:
        """Mean rate between the first and the last message (0 for fewer than two)."""
        span = self.last_ns - self.first_ns
        return (self.count - 1) / (span * 1e-9) if self.count > 1 and span > 0 else 0.0


@dataclass(frozen=True)
class RecordingSummary:
    """What ``bench info`` shows."""

    path: str
    truncated: bool
    message_count: int
    start_ns: int
    end_ns: int
    topics: dict[str, TopicSummary]
    metadata: dict[str, dict[str, str]]
    #: attachment name -> (media type, size in bytes)
    attachments: dict[str, tuple[str, int]]

    @property
    def duration_s(self) -> float:
        """Seconds from the first to the last message."""
        return (self.end_ns - self.start_ns) * 1e-9


class Recording:
    """A recording on disk; see :func:`open_recording`."""

    def __init__(self, path: Path, index: Summary | None) -> None:
        self.path = path
        #: the file's own summary section; None for a footer-less file, read by scanning
        self._index = index
        self._summary: RecordingSummary | None = None
        self._decoders: dict[tuple[int, bytes], Callable[[bytes], Message]] = {}

    @property
    def truncated(self) -> bool:
        """True when the file has no summary (no footer) and is read by scanning."""
        return self._index is None

    def topics(self) -> dict[str, str]:
        """Topic -> full message type name (``bench.RotorState``), in channel order."""
        return {t.topic: t.message_type for t in self.summary().topics.values()}

    def messages(self, topics: Collection[str] | None = None) -> Iterator[Entry]:
        """Yield ``(topic, log_time_ns, message)``, optionally only for ``topics``."""
        wanted = None if topics is None else set(topics)
        if self._index is None:
            channels: dict[int, tuple[str, Callable[[bytes], Message]]] = {}
            schemas: dict[int, Schema] = {}
            for record in scan(self.path, ScanReport()):
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    if record.schema_id in schemas:
                        channels[record.id] = (record.topic, self._decoder(schemas[record.schema_id]))
                elif isinstance(record, McapMessage) and record.channel_id in channels:
                    topic, decode = channels[record.channel_id]
                    if wanted is None or topic in wanted:
                        yield topic, record.log_time, self._decode(decode, record.data, topic)
            return
        with self._open() as f, _damage_is_corruption(self.path, "is damaged"):
            reader = SeekingReader(f, validate_crcs=True)
            for schema, channel, message in reader.iter_messages(topics=wanted, log_time_order=True):
                if schema is None:
                    continue
                decode = self._decoder(schema)
                yield channel.topic, message.log_time, self._decode(decode, message.data, channel.topic)

    @cached_property
    def metadata(self) -> dict[str, dict[str, str]]:
        """Metadata record name -> string map."""
        return self.summary().metadata

    @cached_property
    def attachments(self) -> dict[str, tuple[str, bytes]]:
        """Attachment name -> (media type, bytes)."""
        if self._index is None:
            return {a.name: (a.media_type, a.data) for a in scan(self.path, ScanReport()) if isinstance(a, Attachment)}
        with self._open() as f, _damage_is_corruption(self.path, "has damaged attachments"):
            return {a.name: (a.media_type, a.data) for a in SeekingReader(f).iter_attachments()}

    def verify(self) -> ScanReport:
        """Read every record front to back, checking each chunk's CRC and decompression.

        The summary section alone cannot see damage inside a chunk (its counts were written
        before): ``bad_chunks`` / ``bad_chunk_offsets`` say where the bytes are damaged, and
        ``messages`` how many messages are readable.
        """
        report = ScanReport()
        for _ in scan(self.path, report):
            pass
        return report

    def summary(self) -> RecordingSummary:
        """Counts, rates, times, metadata and attachment names (computed once)."""
        if self._summary is None:
            if self._index is None:
                self._summary = _summary_by_scan(self.path)
            else:
                with self._open() as f, _damage_is_corruption(self.path, "has a damaged summary section"):
                    self._summary = _summary_from_index(self.path, f, self._index)
        return self._summary

    def _open(self) -> io.BufferedReader:
        try:
            return open(self.path, "rb")
        except OSError as exc:
            raise RecordingError(f"cannot open recording {self.path}: {exc.strerror}") from exc

    def _decoder(self, schema: Schema) -> Callable[[bytes], Message]:
        key = (schema.id, schema.data)
        decode = self._decoders.get(key)
        if decode is None:
            try:
                decode = message_class(schema).FromString
            except ValueError as exc:
                raise CorruptRecording(f"{self.path}: {exc}") from exc
            self._decoders[key] = decode
        return decode

    def _decode(self, decode: Callable[[bytes], Message], data: bytes, topic: str) -> Message:
        try:
            return decode(data)
        except DecodeError as exc:
            raise CorruptRecording(f"{self.path}: a message on {topic} does not decode ({exc})") from exc


@contextmanager
def _damage_is_corruption(path: Path, what: str) -> Iterator[None]:
    """Turn whatever mcap, zstd, struct or protobuf raise on damaged bytes into CorruptRecording."""
    try:
        yield
    except RecordingError:
        raise
    except Exception as exc:
        detail = " ".join(str(exc).split())[:200]
        raise CorruptRecording(f"{path} {what} ({type(exc).__name__}: {detail}); try `bench recover`") from exc


def open_recording(path: str | Path) -> Recording:
    """Open ``path``: indexed if it has a valid summary, else by scanning (``truncated``).

    Raises ``RecordingError`` (missing, empty, not MCAP), ``TruncatedRecording`` (nothing
    readable after the header) or ``CorruptRecording``.
    """
    path = Path(path)
    check_magic(path)
    summary = _read_summary(path)
    if summary is None:
        report = ScanReport()
        if not any(True for _ in scan(path, report)) and not report.complete:
            raise TruncatedRecording(f"{path} ends early and holds no readable data ({report.stopped})")
    return Recording(path, summary)


def _read_summary(path: Path) -> Summary | None:
    """The summary section, or None when the footer is missing or the summary fails its CRC."""
    with open(path, "rb") as f:
        try:
            if not _summary_crc_ok(f):
                return None
            f.seek(0)
            summary = SeekingReader(f).get_summary()
        except Exception:
            return None
    if summary is None or summary.statistics is None:
        return None
    return summary


def _summary_crc_ok(f: io.BufferedReader) -> bool:
    """Check the footer's summary CRC (covers summary start .. the footer's offset fields)."""
    size = f.seek(0, io.SEEK_END)
    footer_at = size - len(MCAP0_MAGIC) - _FOOTER.size
    if footer_at < len(MCAP0_MAGIC):
        return False
    f.seek(footer_at)
    opcode, length, summary_start, _, crc = _FOOTER.unpack(f.read(_FOOTER.size))
    if opcode != Opcode.FOOTER or length != _FOOTER.size - 9 or not len(MCAP0_MAGIC) <= summary_start <= footer_at:
        return False
    if crc == 0 or summary_start == 0:  # the writer did not compute one
        return True
    f.seek(summary_start)
    return zlib.crc32(f.read(footer_at + _FOOTER.size - 4 - summary_start)) == int(crc)


def _summary_from_index(path: Path, f: io.BufferedReader, summary: Summary) -> RecordingSummary:
    stats = summary.statistics
    assert stats is not None  # _read_summary guarantees it
    first: dict[int, int] = {}
    last: dict[int, int] = {}
    for chunk in summary.chunk_indexes:  # exact first/last times from the message indexes
        for channel_id, offset in chunk.message_index_offsets.items():
            if channel_id not in first:
                first[channel_id] = _index_times(f, offset)[0]
    for chunk in reversed(summary.chunk_indexes):
        for channel_id, offset in chunk.message_index_offsets.items():
            if channel_id not in last:
                last[channel_id] = _index_times(f, offset)[1]
    topics = {}
    for channel in summary.channels.values():
        schema = summary.schemas.get(channel.schema_id)
        count = stats.channel_message_counts.get(channel.id, 0)
        topics[channel.topic] = TopicSummary(
            channel.topic,
            schema.name if schema else "",
            count,
            first.get(channel.id, stats.message_start_time),
            last.get(channel.id, stats.message_end_time),
        )
    f.seek(0)
    reader = SeekingReader(f)
    metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    attachments = {a.name: (a.media_type, a.data_size) for a in summary.attachment_indexes}
    return RecordingSummary(
        str(path),
        False,
        stats.message_count,
        stats.message_start_time,
        stats.message_end_time,
        topics,
        metadata,
        attachments,
    )


def _index_times(f: io.BufferedReader, offset: int) -> tuple[int, int]:
    """Earliest and latest log time in the message index record at ``offset``."""
    f.seek(offset + 9)  # opcode + length
    times = [t for t, _ in MessageIndex.read(ReadDataStream(f)).records]
    return min(times), max(times)


def _summary_by_scan(path: Path) -> RecordingSummary:
    schemas: dict[int, str] = {}
    channel_topic: dict[int, str] = {}
    topic_type: dict[str, str] = {}
    counts: dict[str, int] = {}
    first: dict[str, int] = {}
    last: dict[str, int] = {}
    metadata: dict[str, dict[str, str]] = {}
    attachments: dict[str, tuple[str, int]] = {}
    for record in scan(path, ScanReport()):
        if isinstance(record, Schema):
            schemas[record.id] = record.name
        elif isinstance(record, Channel):
            channel_topic[record.id] = record.topic
            topic_type.setdefault(record.topic, schemas.get(record.schema_id, ""))
        elif isinstance(record, McapMessage):
            topic = channel_topic[record.channel_id]
            t = record.log_time
            counts[topic] = counts.get(topic, 0) + 1
            first[topic] = min(first.get(topic, t), t)
            last[topic] = max(last.get(topic, t), t)
        elif isinstance(record, Attachment):
            attachments[record.name] = (record.media_type, len(record.data))
        elif isinstance(record, Metadata):
            metadata[record.name] = dict(record.metadata)
    topics = {t: TopicSummary(t, topic_type[t], counts.get(t, 0), first.get(t, 0), last.get(t, 0)) for t in topic_type}
    start = min(first.values(), default=0)
    end = max(last.values(), default=0)
    return RecordingSummary(str(path), True, sum(counts.values()), start, end, topics, metadata, attachments)
