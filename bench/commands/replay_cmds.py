"""CLI command of the dashboards area: ``bench replay`` (parse, call :mod:`bench.dashboards.convert`, present).

The dashboards are imported inside the command: Rerun's SDK takes ~1.4 s to import, which every
other ``bench`` command would otherwise pay at start-up.
"""

from __future__ import annotations

import contextlib
import time
from pathlib import Path
from typing import Annotated

import typer

from bench.checks import check_int
from bench.commands.ulog_cmds import PARTIAL_HELP, as_recording
from bench.dashboards.layout import DASHBOARDS
from bench.errors import UserError

#: the web viewer's port (Rerun's default); the data's gRPC server takes a free port
DEFAULT_WEB_PORT = 9090
#: where it listens: this machine only, unless --web-host says otherwise
DEFAULT_WEB_HOST = "127.0.0.1"


def register(app: typer.Typer) -> None:
    """Add ``replay`` to the app."""
    app.command("replay")(replay)


def replay(
    recordings: Annotated[
        list[Path], typer.Argument(help="One .mcap recording (or PX4 .ulg, imported first), or two to compare.")
    ],
    save: Annotated[
        Path | None, typer.Option("--save", help="Only write this .rrd file (headless: no viewer).")
    ] = None,
    web: Annotated[bool, typer.Option("--web", help="Serve the web viewer on localhost and print its URL.")] = False,
    web_port: Annotated[
        int, typer.Option("--web-port", help="Port of the web viewer (with --web).")
    ] = DEFAULT_WEB_PORT,
    web_host: Annotated[
        str,
        typer.Option(
            "--web-host", help="Address the web viewer listens on (with --web); 0.0.0.0 opens it to the network."
        ),
    ] = DEFAULT_WEB_HOST,
    blueprint: Annotated[
        str | None,
        typer.Option("--blueprint", help=f"Dashboard: {' or '.join(DASHBOARDS)} (default: from the topics)."),
    ] = None,
    align: Annotated[
        str | None,
        typer.Option(
            "--align",
            help="Event at sample time 0 of every run: start (default), takeoff, grab, drop, abort, mode:OFFBOARD ...",
        ),
    ] = None,
    partial: Annotated[bool, typer.Option("--partial", help=PARTIAL_HELP)] = False,
) -> None:
    """Replay recordings in Rerun: the vehicle in 3-D and the series that matter, or a stand sweep;
    two recordings side by side on one timeline."""
    if save is not None and web:
        raise UserError("--save writes a file without a viewer and --web serves one: give one of them", field="save")
    if web_host != DEFAULT_WEB_HOST and not web:
        raise UserError("--web-host goes with --web", field="web-host")
    check_int("--web-port", web_port, ge=1, le=65535)
    from bench.dashboards.convert import build_replay, save_rrd, serve_web, show_native

    started = time.perf_counter()
    with contextlib.ExitStack() as stack:
        paths = []
        for recording in recordings:
            path, report = stack.enter_context(as_recording(recording, partial))
            paths.append(path)
            for note in report.notes if report is not None else ():
                typer.echo(f"note: {recording}: {note}", err=True)
        result = build_replay(paths, dashboard=blueprint, align=align)
    for note in result.notes:
        typer.echo(f"note: {note}", err=True)
    rows = sum(item.rows for item in result.conversion.columns())
    entities = len({item.entity for item in result.conversion.items})
    what = f"{result.dashboard} dashboard of {', '.join(str(r) for r in recordings)}: {entities} entities, {rows} rows"
    if save is not None:
        save_rrd(result, save)
        typer.echo(f"wrote {save}: {what} in {time.perf_counter() - started:.2f} s")
    elif web:
        serve_web(
            result,
            web_port,
            on_ready=lambda url: typer.echo(f"serving {what} at {url} (Ctrl-C to stop)"),
            host=web_host,
        )
        typer.echo("stopped", err=True)
    else:
        show_native(result)
        typer.echo(f"opened the viewer on the {what}")
