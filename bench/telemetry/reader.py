"""Open a recording and read back its topics, decoded messages, metadata and attachments.

::

    rec = open_recording("run.mcap")
    for topic, log_time_ns, msg in rec.messages(["/vehicle/rotors"]):
        ...
    rotors = rec.by_topic(["/vehicle/rotors"])["/vehicle/rotors"]  # whole topics, for columns

A complete file is read through its summary and indexes (messages in log-time order). A file
without a footer (the recorder was killed) is read by scanning it front to back (messages in
file order, which is log-time order per writing thread), stopping cleanly at the damaged end;
``Recording.truncated`` tells which. Messages decode with the schema embedded in the file.
Anything wrong with the file raises a :class:`bench.errors.RecordingError` subclass.
"""

from __future__ import annotations

import io
import itertools
import struct
import zlib
from collections.abc import Callable, Collection, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
from google.protobuf.message import DecodeError, Message
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Attachment, Channel, ChunkIndex, MessageIndex, Metadata, Schema
from mcap.records import Message as McapMessage
from mcap.summary import Summary
from mcap.writer import MCAP0_MAGIC

from bench.errors import CorruptRecording, RecordingError, TruncatedRecording
from bench.telemetry.scan import ScanReport, check_magic, chunk_data, scan, split_messages
from bench.telemetry.schemas import message_class

#: (topic, log time in ns, decoded protobuf message)
Entry = tuple[str, int, Message]
#: opcode and length, ahead of every record
_RECORD_HEAD_SIZE = 9
#: a message record up to its data: opcode, length, channel id, sequence, log time, publish time
_MESSAGE_HEAD_SIZE = 31
#: a message index record up to its entries: opcode, length, channel id, entries length in bytes
_MESSAGE_INDEX_HEAD = struct.Struct("<BQHI")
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
class TopicMessages:
    """Every message of one topic, in log-time order (see :meth:`Recording.by_topic`)."""

    topic: str
    #: MCAP log time of each message, ns
    log_time_ns: list[int]
    messages: list[Message]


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

    def by_topic(self, topics: Collection[str] | None = None) -> dict[str, TopicMessages]:
        """Every message of each topic (only ``topics``, if given) grouped by topic, each in log-time
        order; topics without messages are left out.

        The same messages as :meth:`messages`, read for column-wise use: each chunk is decompressed
        once and its messages are sliced out at the offsets of its message index (or, without an
        index, by walking its records), with no mcap record objects: whole-topic reads several
        times faster.
        """
        wanted = None if topics is None else set(topics)
        index = self._index
        if index is None:
            return self._grouped(wanted)
        channels = {
            channel_id: channel
            for channel_id, channel in index.channels.items()
            if (wanted is None or channel.topic in wanted) and channel.schema_id in index.schemas
        }
        #: channel id -> (log times, message bytes), in file order
        raw: dict[int, tuple[list[int], list[bytes]]] = {channel_id: ([], []) for channel_id in channels}
        with self._open() as f, _damage_is_corruption(self.path, "is damaged"):
            for chunk in sorted(index.chunk_indexes, key=lambda c: c.chunk_start_offset):
                if not any(channel_id in raw for channel_id in chunk.message_index_offsets):
                    continue
                f.seek(chunk.chunk_start_offset + _RECORD_HEAD_SIZE)
                data = chunk_data(f.read(chunk.chunk_length - _RECORD_HEAD_SIZE))
                if data is None or not (_split_by_index(f, chunk, data, raw) or split_messages(data, raw)):
                    raise CorruptRecording(
                        f"{self.path} has a damaged chunk at byte {chunk.chunk_start_offset}; try `bench recover`"
                    )
        counts = index.statistics.channel_message_counts if index.statistics is not None else {}
        if any(len(times) != counts.get(channel_id, len(times)) for channel_id, (times, _) in raw.items()):
            return self._grouped(wanted)  # some messages sit outside chunks (another writer): read them all
        out: dict[str, TopicMessages] = {}
        for channel_id, (times, payloads) in raw.items():
            if not times:
                continue
            topic = channels[channel_id].topic
            decode = self._decoder(index.schemas[channels[channel_id].schema_id])
            try:
                msgs = [decode(payload) for payload in payloads]
            except DecodeError as exc:
                raise CorruptRecording(f"{self.path}: a message on {topic} does not decode ({exc})") from exc
            previous = out.get(topic)  # two channels on one topic: one list
            if previous is not None:
                times, msgs = previous.log_time_ns + times, previous.messages + msgs
            out[topic] = _in_log_time_order(topic, times, msgs)
        return out

    def _grouped(self, wanted: set[str] | None) -> dict[str, TopicMessages]:
        """:meth:`by_topic` through :meth:`messages` (footer-less files, unchunked messages)."""
        grouped: dict[str, tuple[list[int], list[Message]]] = {}
        for topic, log_time_ns, msg in self.messages(wanted):
            times, msgs = grouped.setdefault(topic, ([], []))
            times.append(log_time_ns)
            msgs.append(msg)
        return {topic: TopicMessages(topic, times, msgs) for topic, (times, msgs) in grouped.items()}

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


def _split_by_index(
    f: io.BufferedReader, chunk: ChunkIndex, data: bytes, raw: dict[int, tuple[list[int], list[bytes]]]
) -> bool:
    """Append the log times and bytes of the messages in a chunk's decompressed ``data`` to the
    lists of their channel in ``raw``, found at the offsets the chunk's message index records give.

    False, with nothing appended, when the chunk has no message index or the index does not agree
    with the records it points at (the caller then walks the records).
    """
    wanted = [channel_id for channel_id in chunk.message_index_offsets if channel_id in raw]
    if not wanted:
        return True
    if chunk.message_index_length == 0:
        return False
    index_start = chunk.chunk_start_offset + chunk.chunk_length
    f.seek(index_start)
    block = f.read(chunk.message_index_length)
    records = np.frombuffer(data, dtype=np.uint8)
    found: dict[int, tuple[list[int], list[bytes]]] = {}
    for channel_id in wanted:
        at = chunk.message_index_offsets[channel_id] - index_start
        if not 0 <= at <= len(block) - _MESSAGE_INDEX_HEAD.size:
            return False
        opcode, _, index_channel, entries_length = _MESSAGE_INDEX_HEAD.unpack_from(block, at)
        start = at + _MESSAGE_INDEX_HEAD.size
        if opcode != Opcode.MESSAGE_INDEX or index_channel != channel_id or entries_length % 16:
            return False
        if start + entries_length > len(block):
            return False
        # (log time, offset in the chunk's records) per message, put in file order
        entries = np.frombuffer(block, dtype="<u8", count=entries_length // 8, offset=start).reshape(-1, 2)
        entries = entries[np.argsort(entries[:, 1], kind="stable")]
        offsets = entries[:, 1].astype(np.int64)
        if len(offsets) and int(offsets.max()) + _MESSAGE_HEAD_SIZE > len(data):
            return False
        heads = records[offsets[:, None] + np.arange(_MESSAGE_HEAD_SIZE)]  # opcode, length, channel, seq, times
        lengths = heads[:, 1:9].copy().view("<u8").ravel().astype(np.int64)
        ends = offsets + _RECORD_HEAD_SIZE + lengths
        if (
            (heads[:, 0] != Opcode.MESSAGE).any()
            or (heads[:, 9:11].copy().view("<u2").ravel() != channel_id).any()
            or (heads[:, 15:23].copy().view("<u8").ravel() != entries[:, 0]).any()
            or (lengths < _MESSAGE_HEAD_SIZE - _RECORD_HEAD_SIZE).any()
            or (ends > len(data)).any()
        ):
            return False
        starts = (offsets + _MESSAGE_HEAD_SIZE).tolist()
        found[channel_id] = (entries[:, 0].tolist(), [data[a:b] for a, b in zip(starts, ends.tolist(), strict=True)])
    for channel_id, (times, payloads) in found.items():
        raw[channel_id][0].extend(times)
        raw[channel_id][1].extend(payloads)
    return True


def _in_log_time_order(topic: str, times: list[int], msgs: list[Message]) -> TopicMessages:
    """The messages sorted by log time (stably: file order among equal times), if they are not already."""
    if any(later < earlier for earlier, later in itertools.pairwise(times)):
        order = sorted(range(len(times)), key=times.__getitem__)
        times, msgs = [times[i] for i in order], [msgs[i] for i in order]
    return TopicMessages(topic, times, msgs)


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
