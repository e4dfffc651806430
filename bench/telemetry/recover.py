"""Rewrite a damaged or footer-less recording as a complete, indexed MCAP file.

Everything the front-to-back scan (:mod:`bench.telemetry.scan`) can read is kept: schemas,
channels, messages, metadata and attachments. The output is written by mcap-python's own
``Writer`` (chunk and message indexes, statistics, summary), so it opens in any MCAP tool.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path

from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.writer import Writer

import bench
from bench.errors import RecordingError
from bench.files import atomic_output
from bench.telemetry.scan import ScanReport, scan


@dataclass(frozen=True)
class RecoveryResult:
    """What :func:`recover` salvaged."""

    messages: int
    channels: int
    metadata: int
    attachments: int
    #: the source ended properly (it was not damaged at the end)
    source_complete: bool
    #: why reading the source stopped early, or None
    stopped: str | None
    bad_chunks: int
    orphan_messages: int


def recover(source: str | Path, target: str | Path) -> RecoveryResult:
    """Copy every readable record of ``source`` into a new complete file ``target``."""
    source, target = Path(source), Path(target)
    if target.resolve() == source.resolve():
        raise RecordingError(f"refusing to overwrite {source} with its own recovery; choose another -o")
    report = ScanReport()
    records = scan(source, report)  # checks the source before the target is created
    first = next(records, None)
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    counts = {"messages": 0, "metadata": 0, "attachments": 0}
    with atomic_output(target, RecordingError, "the recovered recording") as out:  # whole, or not at all
        writer = Writer(out)
        writer.start(library=f"bench/{bench.__version__} recover")
        for record in itertools.chain([first] if first is not None else [], records):
            if isinstance(record, Message):
                writer.add_message(
                    channel_ids[record.channel_id], record.log_time, record.data, record.publish_time, record.sequence
                )
                counts["messages"] += 1
            elif isinstance(record, Schema) and record.id not in schema_ids:  # writers may repeat them
                schema_ids[record.id] = writer.register_schema(record.name, record.encoding, record.data)
            elif isinstance(record, Channel) and record.id not in channel_ids:
                channel_ids[record.id] = writer.register_channel(
                    record.topic, record.message_encoding, schema_ids.get(record.schema_id, 0), record.metadata
                )
            elif isinstance(record, Metadata):
                writer.add_metadata(record.name, record.metadata)
                counts["metadata"] += 1
            elif isinstance(record, Attachment):
                writer.add_attachment(record.create_time, record.log_time, record.name, record.media_type, record.data)
                counts["attachments"] += 1
        writer.finish()  # type: ignore[no-untyped-call]  # mcap-python leaves finish() unannotated
    return RecoveryResult(
        messages=counts["messages"],
        channels=len(channel_ids),
        metadata=counts["metadata"],
        attachments=counts["attachments"],
        source_complete=report.complete,
        stopped=report.stopped,
        bad_chunks=report.bad_chunks,
        orphan_messages=report.orphan_messages,
    )
