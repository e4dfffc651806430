"""``bench trial --live``: a flight streamed to a Rerun viewer while it is recorded, by the replay's converter.

::

    live = LiveView("web")                    # or "spawn" (the native viewer); save= also writes an .rrd
    url = live.open()                         # the page's URL (web), None (spawn)
    with flight_recorder(...) as rec:
        live.attach(rec)                      # every message the recorder writes is tapped
        ...                                   # fly
    live.close()                              # the rest sent; one line of what was sent and dropped

The recorder hands each message it writes to :meth:`LiveView._offer`, which puts it on a bounded
queue and returns (a full queue drops it and counts it: the recorder's writers never wait). A
thread of the view takes what has come every :data:`BATCH_S`, decodes it into a
:class:`~bench.dashboards.run_loader.Run` of that batch (the recording's vehicle, calibration and
params, its zero kept from the first batch) and sends it through the replay's own
:func:`~bench.dashboards.flight.convert_flight` and :func:`~bench.dashboards.columns.send`: the same
entities, timelines and blueprint as ``bench replay`` of the finished MCAP. The blueprint and the
static items go once; the trajectory (a static line of the whole path) is re-sent with the path so
far. Anything that goes wrong on the view's side stops the view with one line; the flight and the
recording go on.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import importlib.util
import itertools
import os
import queue
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.parse
from collections.abc import Callable
from pathlib import Path

import numpy as np
import rerun as rr
from google.protobuf.message import Message

from bench.dashboards import layout as L
from bench.dashboards import style
from bench.dashboards.blueprints import BLUEPRINTS
from bench.dashboards.columns import Columns, Conversion, Item, Static, send
from bench.dashboards.convert import DISCONNECT_TIMEOUT_S, free_tcp_port, new_stream
from bench.dashboards.flight import TOPICS, convert_flight
from bench.dashboards.layout import LIVE_MODES
from bench.dashboards.run_loader import Run, live_run
from bench.dashboards.style import RunStyle
from bench.errors import UserError
from bench.telemetry import messages as m
from bench.telemetry.reader import TopicMessages
from bench.telemetry.recorder import Recorder

#: the view sends what has come every this many seconds
BATCH_S = 1.0
#: messages waiting for the view at most; more are dropped (and counted)
QUEUE_MAX = 200_000
#: state lanes the converter draws as changes only (a batch's first row may repeat the last one sent)
CHANGES_ONLY = frozenset({L.PAYLOAD_STATE})
#: the web viewer's port by default (Rerun's)
DEFAULT_WEB_PORT = 9090

#: how long Rerun's web server may take to listen, s
SERVER_START_S = 20.0
#: what the web server keeps for a page that opens late (it drops the oldest beyond)
SERVER_MEMORY_LIMIT = "1GiB"

Echo = Callable[[str], None]


def _rerun_executable() -> str | None:
    """Rerun's own binary (the one its ``rerun`` launcher on the PATH would start as a child), else the PATH's."""
    spec = importlib.util.find_spec("rerun_cli")
    folders = (spec.submodule_search_locations or []) if spec is not None else []
    for folder in folders:
        binary = Path(folder) / "rerun"
        if binary.is_file() and os.access(binary, os.X_OK):
            return str(binary)
    return shutil.which("rerun", path=os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")]))


def _ends_with_parent() -> Callable[[], None] | None:
    """On Linux, what makes a child get SIGTERM when this process dies however it dies (a flight
    killed with its viewer's server still running would leave that listening); None elsewhere.
    The signal follows the *thread* that started the child: :meth:`LiveView.open` runs on the
    command's main thread."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl  # looked up here, not in the forked child
    except (OSError, AttributeError):
        return None
    pr_set_pdeathsig = 1

    def set_death_signal() -> None:
        prctl(pr_set_pdeathsig, signal.SIGTERM)

    return set_death_signal


def _end_session(process: subprocess.Popen[bytes]) -> None:
    """SIGTERM to the process's session (its process group: it was started with a session of its
    own), then SIGKILL to what is still there after :data:`DISCONNECT_TIMEOUT_S`."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(process.pid, sig)
        deadline = time.monotonic() + DISCONNECT_TIMEOUT_S
        while time.monotonic() < deadline:
            with contextlib.suppress(ChildProcessError):
                process.poll()
            try:
                os.killpg(process.pid, 0)  # anyone of the group left?
            except (ProcessLookupError, PermissionError):
                return
            time.sleep(0.05)


def _listening(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.2)
        return s.connect_ex(("127.0.0.1", port)) == 0


class LiveView:
    """One flight's live stream to a Rerun viewer (and, with ``save``, to an .rrd file as it goes)."""

    def __init__(
        self,
        mode: str | None = "spawn",
        *,
        web_port: int = DEFAULT_WEB_PORT,
        save: Path | None = None,
        batch_s: float = BATCH_S,
        queue_max: int = QUEUE_MAX,
        echo: Echo | None = None,
    ) -> None:
        if mode is not None and mode not in LIVE_MODES:
            raise UserError(f"--live {mode}: give one of {', '.join(LIVE_MODES)}", field="live")
        if not 0 < web_port < 65536:
            raise UserError(f"--live-port {web_port}: not a port", field="live")
        if save is not None and not save.parent.is_dir():
            raise UserError(f"cannot write {save}: no folder {save.parent}", field="live")
        self.mode, self.web_port, self.save, self.batch_s = mode, web_port, save, batch_s
        self._echo = echo or (lambda line: print(line, file=sys.stderr))
        self._queue: queue.Queue[tuple[str, type[Message], bytes, int]] = queue.Queue(queue_max)
        self._stream = new_stream()
        self._recorder: Recorder | None = None
        self._template: Run | None = None
        self._zero_ns: int | None = None
        self._sent_statics: set[tuple[str, str]] = set()
        self._path_ned_m: list[tuple[float, float, float]] = []
        self._last_state: dict[str, str] = {}
        self._seen: set[str] = set()
        self._lock = threading.Lock()  # one batch at a time (the thread's, or flush()'s)
        self._drop_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._failed: str | None = None
        self._server: subprocess.Popen[bytes] | None = None
        #: messages sent to the viewer, dropped (queue full), and batches sent
        self.sent = 0
        self.dropped = 0
        self.batches = 0
        #: how far behind the recording the view has been at most, once a batch was sent (s, wall clock)
        self.behind_s = 0.0
        #: the web page's URL once open (mode web), and the data's (the gRPC server the page reads)
        self.url: str | None = None
        self.grpc_url: str | None = None

    # --- the viewer -------------------------------------------------------------------------
    def open(self) -> str | None:
        """Start the viewer (``UserError`` when it cannot be: no display for spawn, the port taken); the
        web page's URL (mode web). Every server listens on 127.0.0.1 only."""
        blueprint = BLUEPRINTS["flight"]([""])
        files = [rr.FileSink(self.save)] if self.save is not None else []
        if self.mode == "spawn":
            if sys.platform.startswith("linux") and not (
                os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
            ):
                raise UserError("no display for the native viewer here: use --live web (a browser)", field="live")
            port = free_tcp_port()  # the native viewer, left open after the flight; its server on loopback
            self._start_rerun(["--bind", "127.0.0.1", "--port", str(port), "--hide-welcome-screen"], [port], keep=True)
            grpc_url = f"rerun+http://127.0.0.1:{port}/proxy"
            self._stream.set_sinks(rr.GrpcSink(grpc_url), *files, default_blueprint=blueprint)
        elif self.mode == "web":
            grpc_url = self.grpc_url = self._serve_web()
            self._stream.set_sinks(rr.GrpcSink(grpc_url), *files, default_blueprint=blueprint)
            self.url = f"http://127.0.0.1:{self.web_port}/?url={urllib.parse.quote(grpc_url, safe='')}"
        else:
            self._stream.set_sinks(*files, default_blueprint=blueprint)
        return self.url

    def _serve_web(self) -> str:
        """Rerun's own server (``rerun --serve-web``: the data's gRPC server and the page) as a process
        of ours, both bound to 127.0.0.1 (the SDK's ``serve_web_viewer`` listens on every interface);
        the data's URL. The server gets SIGTERM when the thread that opened the view ends (Linux): the
        command's main thread, or a service job's own thread."""
        with socket.socket() as probe:
            try:
                probe.bind(("127.0.0.1", self.web_port))
            except OSError as exc:
                raise UserError(
                    f"cannot serve the web viewer on port {self.web_port}: {exc.strerror}", field="live"
                ) from exc
        grpc_port = free_tcp_port()
        args = ["--serve-web", "--bind", "127.0.0.1", "--port", str(grpc_port), "--web-viewer-port", str(self.web_port)]
        self._start_rerun([*args, "--server-memory-limit", SERVER_MEMORY_LIMIT], [grpc_port, self.web_port])
        return f"rerun+http://127.0.0.1:{grpc_port}/proxy"

    def _start_rerun(self, args: list[str], ports: list[int], *, keep: bool = False) -> None:
        """``rerun ARGS`` in a session of its own (a Ctrl-C of the flight lands the vehicle with the
        viewer still there), until it listens on ``ports``; stopped by :meth:`close` unless ``keep``."""
        exe = _rerun_executable()
        if exe is None:
            raise UserError("--live needs Rerun's viewer (`rerun`, from rerun-sdk) on the PATH", field="live")
        server = subprocess.Popen(
            [exe, *args],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
            preexec_fn=None if keep else _ends_with_parent(),
        )
        if not keep:
            self._server = server
        deadline = time.monotonic() + SERVER_START_S
        for port in ports:
            while not _listening(port):
                if server.poll() is not None or time.monotonic() > deadline:
                    _end_session(server)
                    raise UserError(f"Rerun's viewer did not start (rerun {' '.join(args)})", field="live")
                time.sleep(0.05)

    def _stop_server(self) -> None:
        """Stop the web server's whole session: ``rerun`` on the PATH is a Python launcher whose
        child is the server itself, and a signal to the launcher alone would leave that running."""
        if self._server is not None:
            _end_session(self._server)

    def attach(self, recorder: Recorder) -> None:
        """Tap ``recorder`` and start sending."""
        self._recorder = recorder
        recorder.tap(self._offer)
        self._thread = threading.Thread(target=self._loop, name="live-view", daemon=True)
        self._thread.start()

    def flush(self) -> None:
        """Send what has come so far and hand it to the sinks (tests use it to look mid-flight)."""
        with self._lock:
            self._send_batch()
        self._stream.flush()

    def close(self) -> str:
        """Stop tapping, send the rest, close the stream; one line of what was sent."""
        if self._recorder is not None:
            self._recorder.tap(None)
        self._stop.set()
        if self._thread is not None:
            self._thread.join(DISCONNECT_TIMEOUT_S)
        with self._lock:
            self._send_batch()
        closing = threading.Thread(target=self._close_stream, daemon=True)
        closing.start()
        closing.join(DISCONNECT_TIMEOUT_S)  # a viewer that never reads must not keep the command running
        self._stop_server()  # a page open keeps what it received
        line = f"live view: {self.sent} messages sent in {self.batches} batches, at most {self.behind_s:.2f} s behind"
        if self.dropped:
            line += f", {self.dropped} dropped (the view fell behind)"
        if self._failed is not None:
            line += f"; stopped early: {self._failed}"
        return line

    def _close_stream(self) -> None:
        with contextlib.suppress(Exception):
            self._stream.flush()
            self._stream.disconnect()

    # --- the tap and the batches -----------------------------------------------------------
    def _offer(self, topic: str, message_type: type[Message], data: bytes, log_time_ns: int) -> None:
        """The recorder's tap: queue the message, never wait."""
        if topic not in TOPICS:
            return
        try:
            self._queue.put_nowait((topic, message_type, data, log_time_ns))
        except queue.Full:
            with self._drop_lock:  # the recorder's writers are several threads
                self.dropped += 1

    def _loop(self) -> None:
        while not self._stop.wait(self.batch_s):
            with self._lock:
                self._send_batch()

    def _send_batch(self) -> None:
        """Convert and send what is on the queue; a failure stops the view with one line."""
        if self._failed is not None:
            self._drain()
            return
        try:
            batch = self._drain()
            if batch:
                send(self._items(self._run_of(batch)), self._stream)
                self.sent += sum(len(t.messages) for t in batch.values())
                self.batches += 1
                newest_ns = max(t.log_time_ns[-1] for t in batch.values())
                self.behind_s = max(self.behind_s, (time.time_ns() - newest_ns) / 1e9)
        except Exception as exc:
            self._failed = f"{type(exc).__name__}: {exc}"
            if self._recorder is not None:
                self._recorder.tap(None)
            self._echo(f"live view stopped ({self._failed}); the flight and its recording go on")

    def _drain(self) -> dict[str, TopicMessages]:
        by_topic: dict[str, TopicMessages] = {}
        while True:
            try:
                topic, message_type, data, log_time_ns = self._queue.get_nowait()
            except queue.Empty:
                return by_topic
            found = by_topic.setdefault(topic, TopicMessages(topic, [], []))
            found.log_time_ns.append(log_time_ns)
            found.messages.append(message_type.FromString(data))

    def _run_of(self, topics: dict[str, TopicMessages]) -> Run:
        """The batch as a run of the recording: its vehicle and params, the zero of its first batch."""
        if self._template is None:
            assert self._recorder is not None
            self._template = live_run(self._recorder.path, self._recorder.metadata, self._recorder.attachments)
        for topic in topics.values():  # the recorder's writers are several threads: log-time order
            if any(b < a for a, b in itertools.pairwise(topic.log_time_ns)):
                order = sorted(range(len(topic.log_time_ns)), key=topic.log_time_ns.__getitem__)
                topic.log_time_ns[:] = [topic.log_time_ns[k] for k in order]
                topic.messages[:] = [topic.messages[k] for k in order]
        self._seen |= set(topics)
        run = dataclasses.replace(
            self._template,
            topics=topics,
            notes=[],
            seen_topics=frozenset(self._seen),
            _stamps={},
            _zero_ns=self._zero_ns,
        )
        if self._zero_ns is None and run.zero_ns:
            self._zero_ns = run.zero_ns
        return run

    def _items(self, run: Run) -> list[Item]:
        """The batch's conversion: every column; each static once, but the trajectory with the path so far."""
        conversion: Conversion = convert_flight(run, RunStyle())
        first = not self._sent_statics
        items: list[Item] = []
        if first:
            items += [
                Static("/", rr.ViewCoordinates.RIGHT_HAND_Z_DOWN),
                Static(L.RUN_NOTES, rr.TextDocument(self._notes_text(run), media_type="text/markdown")),
            ]
        for item in conversion.items:
            if isinstance(item, Columns) and item.entity in CHANGES_ONLY:
                items.append(self._changes_only(item))
            elif not isinstance(item, Static):
                items.append(item)
            elif item.entity == L.TRAJECTORY:
                states = run.messages("/vehicle/state", m.VehicleState)
                self._path_ned_m += [(s.pos_ned_m.x, s.pos_ned_m.y, s.pos_ned_m.z) for s in states]
                path = np.array(self._path_ned_m, dtype=np.float64)
                color = RunStyle().color(style.TRAJECTORY)
                items.append(Static(L.TRAJECTORY, rr.LineStrips3D([path], colors=[color], radii=[0.002])))
            elif (key := (item.entity, type(item.value).__name__)) not in self._sent_statics:
                self._sent_statics.add(key)
                items.append(item)
        self._sent_statics.add(("/", "sent"))
        return items

    def _changes_only(self, item: Columns) -> Columns:
        """A lane of changes without its first row when that is the state the lane is in already
        (each batch starts with the state it finds)."""
        states = list(item.fields["state"])
        if states and self._last_state.get(item.entity) == states[0]:
            keep = np.arange(1, len(states))
            item = dataclasses.replace(item, times=item.times.take(keep), fields={"state": states[1:]})
        if states:
            self._last_state[item.entity] = states[-1]
        return item

    def _notes_text(self, run: Run) -> str:
        return (
            f"### {run.label} (live)\n\n`{run.path}`, flight dashboard, streamed while it is recorded; "
            f"sample time 0 = start.\n\n`bench replay {run.path.name}` shows the finished recording the same way.\n"
        )
