"""``bench replay``: recordings in, a Rerun recording with the bench's layout and blueprint out.

::

    replay = build_replay(["recordings/grasp_drop.mcap"])          # read, convert (no Rerun I/O)
    save_rrd(replay, "grasp.rrd")                                  # headless
    replay = build_replay(["fixed.mcap", "morphing.mcap"], align="takeoff")   # two runs, one timeline

The dashboard (flight or stand) follows from the topics unless named. With two recordings each
run's entities sit under its root (``a``, ``b``), its series names carry the file name, and the
sample times of both count from the ``align`` event (default: each run's start).
"""

from __future__ import annotations

import gc
import os
import signal
import socket
import sys
import threading
import urllib.parse
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import rerun as rr
import rerun.blueprint as rrb

from bench.dashboards import layout as L
from bench.dashboards.blueprints import BLUEPRINTS
from bench.dashboards.columns import Conversion, Static, log_rows, moved_under, send
from bench.dashboards.events import alignment_stamp_ns
from bench.dashboards.flight import TOPICS as FLIGHT_TOPICS
from bench.dashboards.flight import convert_flight
from bench.dashboards.run_loader import Run, load_run
from bench.dashboards.stand import TOPICS as STAND_TOPICS
from bench.dashboards.stand import convert_stand
from bench.dashboards.style import RunStyle
from bench.errors import UserError

Converter = Callable[[Run, RunStyle], Conversion]
#: dashboard -> (the topics it draws, its converter)
DASHBOARDS: dict[str, tuple[frozenset[str], Converter]] = {
    "flight": (FLIGHT_TOPICS, convert_flight),
    "stand": (STAND_TOPICS, convert_stand),
}
assert tuple(DASHBOARDS) == L.DASHBOARDS
MAX_RUNS = len(L.COMPARE_ROOTS)


@dataclass
class Replay:
    """What ``bench replay`` sends: the runs, the dashboard, the converted data and the notes."""

    runs: list[Run]
    dashboard: str
    conversion: Conversion
    blueprint: rrb.Blueprint
    #: the event each run's sample time counts from
    align: str

    @property
    def notes(self) -> list[str]:
        return self.conversion.notes


@contextmanager
def _without_cyclic_gc() -> Iterator[None]:
    """Pause Python's cycle collector. Converting makes millions of short-lived tuples and arrays,
    freed by reference counting; each collection they trigger would also traverse every decoded
    message still held, which is half the conversion time of a 60 s 1 kHz recording."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def build_replay(paths: Sequence[str | Path], *, dashboard: str | None = None, align: str | None = None) -> Replay:
    """Read and convert the recordings (``UserError`` for a bad file, name or event)."""
    with _without_cyclic_gc():
        return _build(paths, dashboard, align)


def _build(paths: Sequence[str | Path], dashboard: str | None, align: str | None) -> Replay:
    if not 1 <= len(paths) <= MAX_RUNS:
        raise UserError(f"give one recording, or two to compare, not {len(paths)}", field="recordings")
    if dashboard is not None and dashboard not in DASHBOARDS:
        raise UserError(
            f"unknown dashboard {dashboard!r}; the dashboards are {', '.join(DASHBOARDS)}", field="blueprint"
        )
    wanted = set().union(*(topics for topics, _ in DASHBOARDS.values()))
    compared = len(paths) > 1
    labels = _labels(paths)
    runs = [load_run(p, wanted, label) for p, label in zip(paths, labels, strict=True)]
    if compared and len({_dashboard_of(run) for run in runs}) > 1:
        raise UserError(
            "the recordings compared must be of one kind (two flights or two stand sweeps)", field="recordings"
        )
    name = dashboard or _dashboard_of(runs[0])
    topics, convert = DASHBOARDS[name]
    for run in runs:
        if not topics & set(run.topics):
            raise UserError(
                f"{run.path} has none of the topics the {name} dashboard shows ({', '.join(sorted(topics))})",
                field="recordings",
            )
    for run in runs:
        if align is not None and align != "start":
            run.shift_ns = run.sample_time_ns_of(alignment_stamp_ns(run, align))
    roots = list(L.COMPARE_ROOTS[: len(runs)]) if compared else [""]
    out = Conversion()
    for index, (run, root) in enumerate(zip(runs, roots, strict=True)):
        part = convert(run, RunStyle(run.label if compared else "", index))
        notes = run.notes + part.notes
        out.add(*(moved_under(item, root) for item in part.items))
        out.add(
            moved_under(
                Static(
                    L.RUN_NOTES,
                    rr.TextDocument(_notes_text(run, name, topics, notes, align), media_type="text/markdown"),
                ),
                root,
            )
        )
        prefix = f"{run.label}: " if compared else ""
        out.notes += [prefix + note for note in notes]
    out.add(Static("/", rr.ViewCoordinates.RIGHT_HAND_Z_DOWN))  # world NED: x north, y east, z down
    return Replay(runs, name, out, BLUEPRINTS[name](roots), align or "start")


def _labels(paths: Sequence[str | Path]) -> list[str]:
    """Each run's tag: its file name without .mcap, made unique when two are the same."""
    stems = [Path(p).stem for p in paths]
    if len(set(stems)) == len(stems):
        return stems
    return [f"{stem} ({root})" for stem, root in zip(stems, L.COMPARE_ROOTS, strict=False)]


def _dashboard_of(run: Run) -> str:
    """stand if the run has stand topics, else flight."""
    return "stand" if STAND_TOPICS & set(run.topics) else "flight"


def _notes_text(run: Run, dashboard: str, topics: frozenset[str], notes: list[str], align: str | None) -> str:
    shown = sorted(topics & set(run.topics))
    absent = sorted(topics - set(run.topics))
    lines = [
        f"### {run.label}",
        "",
        f"`{run.path}`, {dashboard} dashboard; sample time 0 = {align or 'start'}.",
        "",
        f"**Shown:** {', '.join(f'`{t}`' for t in shown) or 'nothing'}.",
        "",
        f"**Not in the recording:** {', '.join(f'`{t}`' for t in absent) or 'nothing'}.",
    ]
    if notes:
        lines += ["", "**Notes:**", ""] + [f"- {note}" for note in notes]
    return "\n".join(lines) + "\n"


def new_stream(recording_id: str | None = None) -> rr.RecordingStream:
    """A recording stream of the bench's application id, not the process-global one."""
    return rr.RecordingStream(L.APP_ID, recording_id=recording_id)


def write(replay: Replay, stream: rr.RecordingStream, *, row_by_row: bool = False) -> None:
    """Send the converted data to ``stream``: by columns, or one ``rr.log`` per row (the baseline)."""
    (log_rows if row_by_row else send)(replay.conversion.items, stream)


def save_rrd(replay: Replay, path: str | Path, *, row_by_row: bool = False) -> Path:
    """Write ``replay`` with its blueprint to an .rrd file (``UserError`` if the folder is missing)."""
    path = Path(path)
    if not path.parent.is_dir():
        raise UserError(f"cannot write {path}: no folder {path.parent}", field="save")
    stream = new_stream()
    stream.save(path, default_blueprint=replay.blueprint)
    write(replay, stream, row_by_row=row_by_row)
    stream.flush()
    stream.disconnect()
    return path


def show_native(replay: Replay) -> None:
    """Open the native viewer on the data (the viewer runs on after we exit); ``UserError`` on a
    Linux machine without a display, where the viewer could not open its window."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise UserError("no display for the native viewer here: use --web (a browser) or --save OUT.rrd")
    stream = new_stream()
    stream.spawn(default_blueprint=replay.blueprint)
    write(replay, stream)
    stream.flush()
    stream.disconnect()


#: how long stopping the web viewer waits for its server to close, and for it to start, s
DISCONNECT_TIMEOUT_S = 5.0
START_TIMEOUT_S = 60.0
#: where the web viewer listens by default: this machine only (the README's "on localhost")
WEB_HOST = "127.0.0.1"


def serve_web(
    replay: Replay, web_port: int, on_ready: Callable[[str], None] | None = None, *, host: str = WEB_HOST
) -> None:
    """Serve the web viewer (on ``web_port``) and the data (gRPC, on a free port) on ``host`` until
    Ctrl-C; ``on_ready(url)`` once both are up, with the page's URL (the data's address in it).

    The SDK's ``serve_grpc`` and ``serve_web_viewer`` listen on every interface (0.0.0.0), with no
    way to say otherwise; Rerun's own server (``rerun --serve-web --bind HOST``) takes an address, so
    the replay is saved to a temporary ``.rrd`` and that server serves it, in its own session (a
    Ctrl-C is ours to handle, and we stop it).
    """
    import subprocess
    import tempfile
    import time

    with tempfile.TemporaryDirectory(prefix="bench-web-") as tmp:
        rrd = save_rrd(replay, Path(tmp) / "replay.rrd")
        grpc_port = free_tcp_port()
        log = Path(tmp) / "rerun.log"
        cmd = [sys.executable, "-m", "rerun", "--serve-web", "--bind", host, "--port", str(grpc_port)]
        cmd += ["--web-viewer-port", str(web_port), str(rrd)]
        with open(log, "w") as out:
            proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
        stop = threading.Event()
        main = threading.current_thread() is threading.main_thread()
        previous = signal.signal(signal.SIGINT, lambda *_: stop.set()) if main else None
        try:
            reach = "127.0.0.1" if host in ("0.0.0.0", "::", "") else host
            deadline = time.monotonic() + START_TIMEOUT_S
            while not all(_listening(reach, port) for port in (web_port, grpc_port)):
                if proc.poll() is not None or time.monotonic() > deadline or stop.is_set():
                    if stop.is_set():
                        return
                    last = (log.read_text(errors="replace").strip().splitlines() or ["no output"])[-1]
                    raise UserError(
                        f"the web viewer did not start on {host}:{web_port}: {last[-200:]}", field="web-port"
                    )
                time.sleep(0.1)
            shown = "localhost" if reach == "127.0.0.1" else reach
            grpc_url = f"rerun+http://{shown}:{grpc_port}/proxy"
            if on_ready is not None:
                on_ready(f"http://{shown}:{web_port}/?url={urllib.parse.quote(grpc_url, safe='')}")
            while not stop.wait(0.5):  # until Ctrl-C
                if proc.poll() is not None:
                    raise UserError(f"the web viewer stopped by itself (exit {proc.returncode})", field="web")
        finally:
            if main:
                signal.signal(signal.SIGINT, previous)
            _stop_group(proc, signal.SIGTERM)  # ``python -m rerun`` runs the viewer's binary as its child
            try:
                proc.wait(DISCONNECT_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                _stop_group(proc, signal.SIGKILL)
                proc.wait(DISCONNECT_TIMEOUT_S)


def _stop_group(proc: Any, sig: int) -> None:
    """Signal the session ``proc`` leads (it and the children it started), if it is still there."""
    with suppress(ProcessLookupError):
        os.killpg(proc.pid, sig)


def _listening(host: str, port: int) -> bool:
    try:
        with socket.create_connection((host, port), timeout=0.2):
            return True
    except OSError:
        return False


def free_tcp_port() -> int:
    """A TCP port free on localhost now (the OS's pick)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])
