"""CLI commands of the telemetry area: ``bench info`` and ``bench recover``."""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from bench.commands.ulog_cmds import PARTIAL_HELP, as_recording
from bench.errors import CorruptRecording, TruncatedRecording

if TYPE_CHECKING:
    from bench.telemetry.reader import RecordingSummary, TopicSummary

_METADATA_VALUE_WIDTH = 60


def register(app: typer.Typer) -> None:
    """Add ``info`` and ``recover`` to the app."""
    app.command("info")(info)
    app.command("recover")(recover_cmd)


def info(
    recording: Annotated[Path, typer.Argument(help="An .mcap recording, or a PX4 .ulg (imported first).")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
    verify: Annotated[
        bool, typer.Option("--verify/--no-verify", help="Check every chunk's CRC (reads the whole file).")
    ] = True,
    partial: Annotated[bool, typer.Option("--partial", help=PARTIAL_HELP)] = False,
) -> None:
    """Show a recording's topics, message types, counts, rates, duration and metadata.

    Every chunk's CRC is checked first (``--no-verify`` skips it, and says so): a damaged chunk
    is an error naming where it is (exit status 2), with the fix, `bench recover`. A ``.ulg`` is
    imported into a temporary MCAP first (``bench import``) and that is summarised.
    """
    with as_recording(recording, partial) as (path, report):
        if report is not None:
            for note in report.notes:
                typer.echo(f"note: {note}", err=True)
        _info(path, as_json, verify, str(recording))


def _info(recording: Path, as_json: bool, verify: bool, shown: str) -> None:
    from bench.telemetry.reader import open_recording

    rec = open_recording(recording)
    summary = rec.summary()
    if rec.truncated:
        raise TruncatedRecording(
            f"{recording} is truncated (no valid footer and summary; {summary.message_count} messages "
            f"readable): run `bench recover {recording} -o FIXED.mcap`"
        )
    if verify:
        report = rec.verify()
        if report.bad_chunks or report.stopped or report.messages != summary.message_count:
            where = ", ".join(f"byte {at}" for at in report.bad_chunk_offsets[:5])
            damage = f"{report.bad_chunks} damaged chunk(s) at {where}" if report.bad_chunks else "damaged records"
            lost = summary.message_count - report.messages
            raise CorruptRecording(
                f"{recording}: {damage} ({lost} of {summary.message_count} messages unreadable"
                + (f"; {report.stopped}" if report.stopped else "")
                + f"): run `bench recover {recording} -o FIXED.mcap`"
            )
    summary = dataclasses.replace(summary, path=shown)
    if as_json:
        doc = summary_as_json(summary)
        doc["verified"] = verify
        typer.echo(json.dumps(doc, indent=2))
    else:
        _print_summary(summary)
        if not verify:
            typer.echo("chunks not verified (--no-verify): damage inside a chunk would not show")


def recover_cmd(
    broken: Annotated[Path, typer.Argument(help="A damaged or footer-less .mcap recording.")],
    output: Annotated[Path, typer.Option("-o", "--output", help="Where to write the recovered file.")],
) -> None:
    """Rewrite a damaged recording as a complete, indexed file with every readable message."""
    from rich.console import Console

    from bench.telemetry.recover import recover

    with Console(stderr=True).status(f"recovering {broken} ..."):
        result = recover(broken, output)
    notes = []
    if result.stopped:
        notes.append(f"source damaged at the end: {result.stopped}")
    if result.bad_chunks:
        notes.append(f"{result.bad_chunks} damaged chunks skipped")
    if result.orphan_messages:
        notes.append(f"{result.orphan_messages} messages without a channel dropped")
    typer.echo(
        f"recovered {result.messages} messages on {result.channels} topics, {result.metadata} metadata, "
        f"{result.attachments} attachments -> {output}" + (f" ({'; '.join(notes)})" if notes else "")
    )


def summary_as_json(summary: RecordingSummary) -> dict[str, Any]:
    """The ``bench info --json`` document."""
    return {
        "path": summary.path,
        "truncated": summary.truncated,
        "message_count": summary.message_count,
        "start_ns": summary.start_ns,
        "end_ns": summary.end_ns,
        "duration_s": summary.duration_s,
        "topics": {
            t.topic: {
                "message_type": t.message_type,
                "count": t.count,
                "rate_hz": t.rate_hz,
                "first_ns": t.first_ns,
                "last_ns": t.last_ns,
            }
            for t in summary.topics.values()
        },
        "metadata": summary.metadata,
        "attachments": {
            name: {"media_type": media, "size_bytes": size} for name, (media, size) in summary.attachments.items()
        },
    }


def _utc(t_ns: int) -> str:
    return _dt.datetime.fromtimestamp(t_ns * 1e-9, _dt.UTC).isoformat(timespec="milliseconds")


#: a topic whose messages all fall within this share of the recording came in a burst (a parameter
#: list read at connect, say): a mean rate over it would read as a stream
BURST_SHARE = 0.25


def _rate_cell(t: TopicSummary, duration_s: float) -> str:
    """The topic's mean rate, or for a burst what it was: its count over its own span, not a rate."""
    span_s = (t.last_ns - t.first_ns) * 1e-9
    if t.count > 1 and duration_s > 0 and span_s < BURST_SHARE * duration_s:
        return f"- ({t.count} within {span_s:.2g} s)"
    return f"{t.rate_hz:.1f}"


def _print_summary(summary: RecordingSummary) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console()
    console.print(summary.path, style="bold", markup=False, highlight=False)
    span = f" ({_utc(summary.start_ns)} .. {_utc(summary.end_ns)})" if summary.message_count else ""
    console.print(f"  {summary.message_count} messages, {summary.duration_s:.3f} s{span}", soft_wrap=True)
    topics = Table("topic", "message type", "count", "rate (Hz)", box=None, pad_edge=False)
    for t in summary.topics.values():
        topics.add_row(t.topic, t.message_type, str(t.count), _rate_cell(t, summary.duration_s))
    console.print(topics)
    for name, values in summary.metadata.items():
        console.print(f"metadata {name}", style="bold", markup=False, highlight=False)
        for key, value in values.items():
            flat = value.replace("\n", " ")
            if len(flat) > _METADATA_VALUE_WIDTH:
                flat = flat[: _METADATA_VALUE_WIDTH - 3] + "..."
            console.print(f"  {key} = {flat}", markup=False, highlight=False)
    for name, (media_type, size) in summary.attachments.items():
        console.print(f"attachment {name} ({media_type}, {size} bytes)", markup=False, highlight=False)
