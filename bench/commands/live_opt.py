"""``--live [spawn|web]`` and ``--live-port``: the options of the commands that can stream their flight
to a Rerun viewer as they record it (``bench trial``, ``bench companion``), and the view's life around it.

``--live`` alone means ``spawn``: :func:`bench.cli.main` gives a bare ``--live`` its default value
(click has no option whose value may be left out), so ``--live``, ``--live spawn`` and ``--live web``
all work, wherever ``--live`` stands.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from bench.dashboards.layout import LIVE_MODES
from bench.errors import UserError

if TYPE_CHECKING:
    from bench.telemetry.recorder import Recorder

#: what a bare ``--live`` means
DEFAULT_LIVE = "spawn"
DEFAULT_LIVE_PORT = 9090

LiveOpt = Annotated[
    str | None,
    typer.Option(
        "--live",
        metavar="[spawn|web]",
        help="stream the flight to a Rerun viewer while it flies (the entities and layout of `bench replay`; "
        "the MCAP is still written): spawn the native viewer (--live alone), or web: serve the web viewer "
        "on localhost and print its URL",
    ),
]
LivePortOpt = Annotated[int, typer.Option("--live-port", help="with --live web: the web viewer's port")]
LiveSaveOpt = Annotated[
    Path | None,
    typer.Option("--live-save", help="also write the live stream to this .rrd as it goes (alone: no viewer, headless)"),
]


def with_bare_live(argv: list[str]) -> list[str]:
    """``argv`` with ``--live`` given its default value where it has none."""
    out: list[str] = []
    for i, arg in enumerate(argv):
        out.append(arg)
        if arg == "--live" and (i + 1 == len(argv) or argv[i + 1] not in LIVE_MODES):
            out.append(DEFAULT_LIVE)
    return out


@contextlib.contextmanager
def live_view(mode: str | None, port: int, save: Path | None = None) -> Iterator[Callable[[Recorder], None] | None]:
    """While the block runs: the viewer open (its URL printed), and what to tap the recorder with
    (None without ``--live`` or ``--live-save``); after it, one line of what was streamed."""
    if mode is None and save is None:
        yield None
        return
    if mode is not None and mode not in LIVE_MODES:
        raise UserError(f"--live {mode}: give one of {', '.join(LIVE_MODES)}", field="live")
    from bench.dashboards.live import LiveView

    view = LiveView(mode, web_port=port, save=save, echo=lambda line: typer.echo(line, err=True))
    try:
        url = view.open()
    except UserError:
        raise
    except Exception as exc:  # the viewer would not start: before the flight, so one line and exit 2
        raise UserError(f"--live {mode}: the viewer did not start ({exc})", field="live") from exc
    where = f"at {url}" if url else "in the spawned viewer" if mode == "spawn" else f"to {save}"
    typer.echo(f"live view {where}" + (f" (and {save})" if save is not None and mode is not None else ""), err=True)
    try:
        yield view.attach
    finally:
        typer.echo(view.close(), err=True)
