"""``bench companion``: the paper's companion computer as a process of its own, as on the vehicle."""

from __future__ import annotations

import contextlib
import signal
from pathlib import Path
from typing import Annotated

import typer

from bench.commands.live_opt import DEFAULT_LIVE_PORT, LiveOpt, LivePortOpt, LiveSaveOpt, live_view
from bench.errors import UserError

PORTS_HELP = (
    "for example beside `bench sim --mavlink udpout://127.0.0.1:14540 --mavlink udpout://127.0.0.1:14541 "
    "--dxl-link /tmp/dxl`: the flight script on 14540, the companion on 14541"
)


def companion(
    vehicle: Annotated[
        str, typer.Option(help="MAVLink connection to the flight controller, e.g. udpin://127.0.0.1:14541")
    ] = "udpin://127.0.0.1:14541",
    arms: Annotated[
        str | None,
        typer.Option(help="the arm servos, e.g. serial:///tmp/dxl?baud=57600 (not with --mode fixed)"),
    ] = None,
    mode: Annotated[str, typer.Option(help="adaptive | morph | estimate-only | fixed")] = "adaptive",
    solver: Annotated[
        str, typer.Option(help="exact (the exact optimum) | paper (eq 10: a few gradient steps per estimate)")
    ] = "exact",
    record: Annotated[Path | None, typer.Option(help="record the companion's topics to this MCAP file")] = None,
    duration: Annotated[float | None, typer.Option(help="stop after this many seconds (default: Ctrl-C)")] = None,
    timeout: Annotated[float, typer.Option(help="seconds to wait for the flight controller")] = 15.0,
    push_geometry_on_land: Annotated[
        bool,
        typer.Option(
            "--push-geometry-on-land",
            help="stock PX4: once landed and disarmed, set CA_ROTORn_PX/PY to the arms as they are and the "
            "estimated CoG, so the next take-off's allocator flies them (PX4 takes them only while disarmed)",
        ),
    ] = False,
    live: LiveOpt = None,
    live_port: LivePortOpt = DEFAULT_LIVE_PORT,
    live_save: LiveSaveOpt = None,
) -> None:
    """Estimate mass and CoG in hover, choose the morphology, move the arms, update the flight controller.

    The firmware is read from the flight controller's parameter list: the modified one (every MQ_*
    name listed) takes the model in flight; stock PX4 gets no MQ_* push, and mode adaptive runs as
    morph (said in one line)."""
    import math

    from bench.companion.open import companion_recorder, open_companion

    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise UserError(f"--duration must be a positive number of seconds, got {duration:g}", field="duration")
    if not (math.isfinite(timeout) and 0 < timeout <= 600):
        raise UserError(f"--timeout must be in (0, 600] s, got {timeout:g}", field="timeout")
    if (live is not None or live_save is not None) and record is None:
        raise UserError("--live streams what the companion records: give --record FILE.mcap too", field="live")
    with contextlib.ExitStack() as stack:
        tap = stack.enter_context(live_view(live, live_port, live_save))
        rec = stack.enter_context(companion_recorder(record, mode, vehicle, arms, solver)) if record else None
        if rec is not None and tap is not None:
            tap(rec)
        shell = stack.enter_context(
            open_companion(
                vehicle,
                arms,
                mode,
                solver=solver,
                recorder=rec,
                timeout_s=timeout,
                echo=lambda t: typer.echo(t, err=True),
                push_geometry_on_land=push_geometry_on_land,
            )
        )
        previous = {s: signal.signal(s, lambda *_: shell.stop()) for s in (signal.SIGINT, signal.SIGTERM)}
        c = shell.companion
        typer.echo(
            f"companion ready: mode {c.mode}, solver {solver}, firmware {c.firmware}, vehicle {vehicle}, "
            f"arms {arms or 'none'}" + (", geometry pushed on landing" if c.push_geometry_on_land else "")
        )
        try:
            stats = shell.run(duration)
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)
    typer.echo(
        f"companion stopped: {stats.flight_samples} samples, {stats.estimates} estimates, {stats.decisions} "
        f"decisions, {stats.moves} moves, {stats.confirmed}/{stats.pushes} parameters confirmed"
        + (f"; recorded to {record}" if record else ""),
        err=True,
    )


companion.__doc__ = f"{companion.__doc__}\n\nRun it {PORTS_HELP}."


def register(app: typer.Typer) -> None:
    """Add ``companion`` to the app."""
    app.command("companion")(companion)
