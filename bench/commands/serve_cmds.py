"""``bench serve``: the bench as a web service (FastAPI on uvicorn), see :mod:`bench.service`."""

from __future__ import annotations

import signal
import sys
from pathlib import Path
from typing import Annotated

import typer

from bench.checks import check_int
from bench.errors import UserError


def serve(
    host: Annotated[str, typer.Option(help="address to listen on (beyond loopback needs --token)")] = "127.0.0.1",
    port: Annotated[int, typer.Option(help="TCP port")] = 8000,
    token: Annotated[
        str | None,
        typer.Option(
            envvar="BENCH_TOKEN", help="bearer token for moving, pushing, deleting [default: generated, printed once]"
        ),
    ] = None,
    backend: Annotated[str, typer.Option(help="sim (the built-in simulated hardware) | hw | replay")] = "sim",
    data: Annotated[
        Path | None,
        typer.Option(
            help="the service's folder: job history, recordings, job outputs "
            "(default: bench-data in the project folder)"
        ),
    ] = None,
    stand: Annotated[str | None, typer.Option(help="hw: the stand, e.g. serial:///dev/ttyACM0")] = None,
    vehicle: Annotated[str | None, typer.Option(help="hw: the vehicle's MAVLink, e.g. udpin://0.0.0.0:14540")] = None,
    arms: Annotated[str | None, typer.Option(help="hw: the arm servos (the companion runs here)")] = None,
    recording: Annotated[
        Path | None,
        typer.Option(
            help="replay: the stand sweep to replay (default: recordings/stand_sweep.mcap in the project folder)"
        ),
    ] = None,
    live_jobs: Annotated[
        int,
        typer.Option(
            "--live-jobs",
            help='trial jobs streamed to Rerun at once ("live": true; each a Rerun server on 127.0.0.1); 0: none',
        ),
    ] = 1,
    new_history: Annotated[
        bool,
        typer.Option(
            "--new-history",
            help="a damaged job history (DATA/jobs.sqlite) is kept aside as jobs.sqlite.damaged-TIME "
            "and a new one begins (without it, a damaged history is refused)",
        ),
    ] = False,
) -> None:
    """Serve the bench over HTTP: jobs (calibrations, trials, sweeps), recordings, live telemetry, e-stop,
    and the operator page at /. Loopback and the simulated hardware by default.

    The data folder belongs to one service at a time (DATA/service.lock): a second one is refused,
    naming the first, before it touches anything."""
    check_int("--port", port, ge=1, le=65535)
    check_int("--live-jobs", live_jobs, ge=0, le=16)
    from bench import project
    from bench.service.config import BACKENDS, ServiceConfig, resolve_token
    from bench.service.devices import default_stand_recording
    from bench.service.lock import data_lock

    if backend not in BACKENDS:
        raise UserError(f"--backend must be one of {', '.join(BACKENDS)}, got {backend!r}", field="backend")
    hw_only = {"--stand": stand, "--vehicle": vehicle, "--arms": arms}
    given = [name for name, value in hw_only.items() if value is not None]
    if given and backend != "hw":
        raise UserError(f"{given[0]} goes with --backend hw", field=given[0].lstrip("-"))
    if recording is not None and backend != "replay":
        raise UserError("--recording goes with --backend replay", field="recording")
    if recording is not None and not recording.is_file():
        raise UserError(f"--recording {recording}: no such file", field="recording")
    if backend == "replay" and recording is None:
        recording = default_stand_recording()
        if not recording.is_file():
            raise UserError(
                f"--backend replay needs --recording REC.mcap: there is no {recording} ({project.current().where})",
                field="recording",
            )
    data = data or project.current().output("bench-data")
    if data.exists() and not data.is_dir():
        raise UserError(f"--data {data}: exists and is not a folder", field="data")
    the_token, generated = resolve_token(host, token)
    config = ServiceConfig(
        data=data,
        host=host,
        port=port,
        token=the_token,
        backend=backend,
        stand_url=stand,
        vehicle_url=vehicle,
        arms_url=arms,
        replay_recording=recording,
        live_jobs=live_jobs,
    )
    import uvicorn  # the service itself (FastAPI, the jobs, the rig; ~1 s): once the options are checked

    from bench.service.api import create_app
    from bench.service.history import set_aside
    from bench.service.live import UVICORN_WS

    try:
        data.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--data {data}: cannot create it ({exc.strerror or exc})", field="data") from None
    with data_lock(data, host=host, port=port) as stale:  # before anything in the folder is touched
        if stale is not None:
            typer.echo(f"the data folder's lock was left by a service that is gone ({stale}): taken over", err=True)
        if new_history and (kept := set_aside(config)) is not None:
            typer.echo(f"the job history was damaged: kept as {kept.name}, a new history begins", err=True)
        app = create_app(config)
        shown = f"[{host}]" if ":" in host else host
        typer.echo(f"bench service on http://{shown}:{port}/ (backend {backend}, data {data})", err=True)
        if generated:
            typer.echo(f"token (shown once): {the_token}", err=True)
        if app.state.store.interrupted_at_start:
            ids = ", ".join(str(i) for i in app.state.store.interrupted_at_start)
            typer.echo(f"jobs cut short by the last stop, marked interrupted: {ids}", err=True)
        for note in app.state.history_notes:
            typer.echo(note, err=True)
        # uvicorn stops on SIGTERM and then raises it again: end as an exit, so the lock is released in order
        signal.signal(signal.SIGTERM, lambda _sig, _frame: sys.exit(128 + signal.SIGTERM))
        uvicorn.run(app, host=host, port=port, log_level="warning", **UVICORN_WS)


def register(app: typer.Typer) -> None:
    """Add ``serve`` to the app."""
    app.command("serve")(serve)
