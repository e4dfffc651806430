"""Read an MCAP file front to back, record by record, surviving a damaged or missing end.

This is how footer-less files (a recorder killed mid-run) are read and how ``bench recover``
salvages them: each record is framed by its opcode and length, so the scan can stop cleanly
where the bytes end or stop making sense, and skip a chunk whose compressed data or CRC is bad
while keeping the chunks after it.
"""

from __future__ import annotations

import io
import os
import struct
import zlib
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import zstandard
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Chunk, Message, Metadata, Schema
from mcap.writer import MCAP0_MAGIC

from bench.errors import RecordingError

_RECORD_HEAD = struct.Struct("<BQ")
#: a message record's head: opcode, length, channel id, sequence, log time, publish time
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
#: how to parse the non-message records the scan yields, by opcode
_READERS: dict[int, Callable[[ReadDataStream], Schema | Channel | Metadata | Attachment]] = {
    Opcode.SCHEMA: Schema.read,
    Opcode.CHANNEL: Channel.read,
    Opcode.METADATA: Metadata.read,
    Opcode.ATTACHMENT: Attachment.read,
}
#: (opcode, length) of the records that end the data section: DataEnd, Footer
_END_OF_DATA = {(Opcode.DATA_END, 4), (Opcode.FOOTER, 20)}
#: records the scan yields; everything else (indexes, statistics, summary) is skipped
Record = Schema | Channel | Message | Metadata | Attachment


@dataclass
class ScanReport:
    """What a scan met besides the records it yielded."""

    #: the data section ended properly (a DataEnd or Footer record was reached)
    complete: bool = False
    #: why the scan stopped early, or None
    stopped: str | None = None
    #: chunks skipped because their data or CRC was bad
    bad_chunks: int = 0
    #: where each of them starts, bytes into the file
    bad_chunk_offsets: list[int] = field(default_factory=list)
    #: messages the scan yielded
    messages: int = 0
    #: messages dropped because their channel was never declared (damage before them)
    orphan_messages: int = 0


def check_magic(path: Path) -> None:
    """``RecordingError`` unless ``path`` exists and starts like an MCAP file."""
    try:
        with open(path, "rb") as f:
            head = f.read(len(MCAP0_MAGIC))
    except OSError as exc:
        raise RecordingError(f"cannot open recording {path}: {exc.strerror}") from exc
    if not head:
        raise RecordingError(f"{path} is empty, not an MCAP recording")
    if head != MCAP0_MAGIC[: len(head)] or len(head) < len(MCAP0_MAGIC):
        raise RecordingError(f"{path} is not an MCAP recording (bad magic bytes)")


def scan(path: Path, report: ScanReport) -> Iterator[Record]:
    """Yield the schema, channel, message, metadata and attachment records of ``path`` in
    file order, messages only on declared channels; fill ``report`` as it goes."""
    check_magic(path)
    channels: set[int] = set()
    with open(path, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        f.seek(len(MCAP0_MAGIC))
        while True:
            at = f.tell()
            head = f.read(_RECORD_HEAD.size)
            if len(head) < _RECORD_HEAD.size:
                report.stopped = "file ends inside a record header" if head else "file ends without a footer"
                return
            opcode, length = _RECORD_HEAD.unpack(head)
            if length > size - f.tell():
                report.stopped = f"record at byte {at} runs past the end of the file"
                return
            if (opcode, length) in _END_OF_DATA:
                report.complete = True
                return
            body = f.read(length)
            if opcode == Opcode.CHUNK:
                records = _chunk_records(body)
                if records is None:
                    report.bad_chunks += 1
                    report.bad_chunk_offsets.append(at)
                    continue
            elif opcode == Opcode.MESSAGE or opcode in _READERS:
                records = _parse(opcode, body)
                if records is None:
                    report.stopped = f"damaged record at byte {at}"
                    return
            else:  # header, indexes, statistics, unknown records
                continue
            for record in records:
                if isinstance(record, Channel):
                    channels.add(record.id)
                elif isinstance(record, Message):
                    if record.channel_id not in channels:
                        report.orphan_messages += 1
                        continue
                    report.messages += 1
                yield record


def _parse(opcode: int, body: bytes) -> list[Record] | None:
    """The record in ``body``, or None if it does not parse."""
    stream = ReadDataStream(io.BytesIO(body))
    try:
        if opcode == Opcode.MESSAGE:
            if len(body) < 22:
                return None
            return [Message.read(stream, len(body))]
        return [_READERS[opcode](stream)]
    except Exception:
        return None


def chunk_data(body: bytes) -> bytes | None:
    """The decompressed records of a chunk record's ``body``, or None if the chunk is damaged
    (it does not parse, its compression is unknown, or its size or CRC is wrong)."""
    try:
        chunk = Chunk.read(ReadDataStream(io.BytesIO(body)))
        if chunk.compression == "zstd":
            data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
        elif chunk.compression == "lz4":
            import lz4.frame

            data = lz4.frame.decompress(chunk.data)
        elif chunk.compression == "":
            data = chunk.data
        else:
            return None
        if len(data) != chunk.uncompressed_size or (
            chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc
        ):
            return None
    except Exception:
        return None
    return data


def split_messages(data: bytes, channels: Mapping[int, tuple[list[int], list[bytes]]]) -> bool:
    """Append the log time and bytes of each message record in a chunk's decompressed ``data`` to
    the lists of its channel in ``channels`` (messages on other channels are skipped), without
    building record objects. False if the records do not frame (the chunk is damaged)."""
    pos, end = 0, len(data)
    unpack_record, unpack_message = _RECORD_HEAD.unpack_from, _MESSAGE_HEAD.unpack_from
    while pos < end:
        if pos + _RECORD_HEAD.size > end:
            return False
        opcode, length = unpack_record(data, pos)
        record_end = pos + _RECORD_HEAD.size + length
        if record_end > end:
            return False
        if opcode == Opcode.MESSAGE:
            if record_end < pos + _MESSAGE_HEAD.size:
                return False
            _, _, channel_id, _, log_time, _ = unpack_message(data, pos)
            lists = channels.get(channel_id)
            if lists is not None:
                lists[0].append(log_time)
                lists[1].append(data[pos + _MESSAGE_HEAD.size : record_end])
        pos = record_end
    return True


def _chunk_records(body: bytes) -> list[Record] | None:
    """The records inside a chunk, or None if the chunk is damaged."""
    data = chunk_data(body)
    if data is None:
        return None
    records: list[Record] = []
    view = memoryview(data)
    pos = 0
    while pos < len(data):
        if pos + _RECORD_HEAD.size > len(data):
            return None
        opcode, length = _RECORD_HEAD.unpack_from(view, pos)
        pos += _RECORD_HEAD.size
        if length > len(data) - pos:
            return None
        if opcode == Opcode.MESSAGE or opcode in _READERS:
            parsed = _parse(opcode, bytes(view[pos : pos + length]))
            if parsed is None:
                return None
            records += parsed
        pos += length
    return records
