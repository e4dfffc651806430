"""Jobs: long work (a stand sweep, a trial, a hover grid) on a thread of its own, one per device.

The hardware is single: a second job for a device that is in use is refused (:class:`Busy`,
409 naming the running job), and so is a job for a device a request holds (a parameter push:
:meth:`JobManager.reserve`); the check and the reservation are one step under one lock. A job runs
outside the request that started it, so a client that disconnects does not stop it;
:meth:`JobManager.cancel` and :meth:`JobManager.estop` do, through the stop hooks the job
registered (a trial's :class:`~bench.trials.trial.TrialControl`, the stand's e-stop).

Every state change is written to the history (:mod:`.store`) before it is acted on: a job is
created ``queued`` before its thread starts, marked ``running`` before its work begins (a job whose
start cannot be written does not run), progress at most every :data:`PROGRESS_WRITE_S` (a progress
write that fails is skipped, the work goes on). What a job holds beside its device (a live view's
slot, :mod:`.rerun_live`) is given back by its ``on_end``, however it ended, started or not. When
the final write fails (a full disk), the job keeps its device - nothing new may start on a device
whose history is wrong - and shows ``failed`` with why (:meth:`JobManager.get`,
:meth:`JobManager.history`) while its thread retries the write every :data:`RETRY_WRITE_S`; once
written, the device is free. The live stream gets every progress line.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bench.errors import BenchError, UserError
from bench.service.live import LiveHub
from bench.service.store import HistoryError, JobStore, now_utc

log = logging.getLogger(__name__)

#: a job's progress goes to the database at most this often (the live stream gets all of it)
PROGRESS_WRITE_S = 1.0
#: how often a job whose final state could not be written tries again, s
RETRY_WRITE_S = 2.0


def recording_name(job_id: int, what: str) -> str:
    """The name of job ``job_id``'s recording in the recordings folder: ``job-ID-WHAT``."""
    return f"job-{job_id}-{what}"


def job_of_recording(name: str) -> int | None:
    """The job that made the recording ``name`` (see :func:`recording_name`), None for any other file."""
    if not name.startswith("job-"):
        return None
    try:
        return int(name.split("-")[1])
    except ValueError:
        return None


class Busy(UserError):
    """The device already runs a job (``job``), or a request holds it (``job`` None, ``holder`` says what)."""

    def __init__(self, device: str, job: dict[str, Any] | None, holder: str = "") -> None:
        if job is None:
            text = f"the {device} is busy: {holder} is in progress; try again when it is done"
        elif job.get("unsaved"):
            text = (
                f"the {device} is held by job {job['id']} ({job['kind']}), which ended but could not be "
                f"written to the history ({job['unsaved']}); it is freed once the write succeeds"
            )
        else:
            text = (
                f"the {device} is busy: job {job['id']} ({job['kind']}) is {job['status']}; "
                f"cancel it (POST /api/jobs/{job['id']}/cancel) or wait"
            )
        super().__init__(text, field="device")
        self.job = job


class JobStopped(BenchError):
    """Raised inside a job's own callbacks when it was asked to stop (cancel or e-stop)."""


@dataclass
class JobContext:
    """What a job's work function gets: progress, live state, stop hooks and the stop request."""

    job_id: int
    device: str
    store: JobStore
    hub: LiveHub
    #: set once by cancel or e-stop: ``("cancelled" | "stopped", reason)``
    stop: tuple[str, str] | None = None
    _hooks: list[Callable[[str, bool], None]] = field(default_factory=list)
    _last_write: float = 0.0
    _lock: threading.Lock = field(default_factory=threading.Lock)
    progress_value: float = 0.0
    message: str = ""
    #: the job's Rerun live view while it is open (:class:`~bench.service.models.LiveOut`'s fields)
    live_view: dict[str, Any] | None = None
    #: called once when the job has ended, before its end is written
    on_end: Callable[[], None] | None = None

    def progress(self, fraction: float | None, message: str) -> None:
        """:meth:`report`, then :class:`JobStopped` if the job was asked to stop (for work that stops
        by an exception out of its progress callback: the stand sweep, the hover grid)."""
        self.report(fraction, message)
        if self.stop is not None:
            raise JobStopped(self.stop[1])

    def report(self, fraction: float | None, message: str) -> None:
        """Progress (``fraction`` in 0..1, None: unchanged) to the live stream, and now and then to the history."""
        if fraction is not None:
            self.progress_value = min(1.0, max(0.0, float(fraction)))
        self.message = message
        self.hub.job(self.device, self.live())
        now = time.monotonic()
        if now - self._last_write >= PROGRESS_WRITE_S:
            self._last_write = now
            try:
                self.store.update(self.job_id, progress=self.progress_value, message=message)
            except HistoryError as exc:  # progress is not a state change: the work goes on, the end is retried
                log.warning("job %s: progress not written: %s", self.job_id, exc)

    def live(self) -> dict[str, Any]:
        out = {"id": self.job_id, "progress": self.progress_value, "message": self.message}
        if self.live_view is not None:
            out["live_url"] = self.live_view["url"]
        return out

    def show_live_view(self, shown: dict[str, Any] | None) -> None:
        """The job's Rerun live view (None: closed), in the job as the API shows it and on the live stream."""
        self.live_view = shown
        self.hub.job(self.device, self.live())

    def end(self) -> None:
        """Run :attr:`on_end` (once; a failure is logged, never the job's)."""
        on_end, self.on_end = self.on_end, None
        if on_end is not None:
            try:
                on_end()
            except Exception:
                log.exception("job %s: what it held was not given back", self.job_id)

    def on_stop(self, hook: Callable[[str, bool], None]) -> None:
        """``hook(reason, estop)`` is called (from the requesting thread) when the job is stopped."""
        with self._lock:
            stop = self.stop
            self._hooks.append(hook)
        if stop is not None:
            hook(stop[1], stop[0] == "stopped")

    def request_stop(self, status: str, reason: str) -> None:
        with self._lock:
            if self.stop is None or (status == "stopped" and self.stop[0] != "stopped"):
                self.stop = (status, reason)
            hooks = list(self._hooks)
        for hook in hooks:
            try:
                hook(reason, status == "stopped")
            except Exception:  # a stop hook must never keep the others from running
                log.exception("stop hook of job %s failed", self.job_id)


#: what a job does: returns its result (a dict) and the status it ended with
Work = Callable[[JobContext], tuple[str, dict[str, Any]]]


@dataclass
class _Running:
    job: dict[str, Any]
    ctx: JobContext
    thread: threading.Thread
    #: the job's final values while the history cannot take them, and why
    unsaved: dict[str, Any] | None = None
    unsaved_because: str = ""


class JobManager:
    def __init__(self, store: JobStore, hub: LiveHub) -> None:
        self.store = store
        self.hub = hub
        self._lock = threading.Lock()
        self._running: dict[str, _Running] = {}
        #: devices a request holds (not a job): device -> what holds it
        self._held: dict[str, str] = {}
        self._closing = threading.Event()

    def start(
        self,
        kind: str,
        device: str,
        request: dict[str, Any],
        work: Work,
        *,
        on_end: Callable[[], None] | None = None,
    ) -> dict[str, Any]:
        """Create the job and start it; :class:`Busy` when ``device`` already runs one or a request holds it,
        :class:`~bench.service.store.HistoryError` (and no job) when the history cannot take it. ``on_end``
        is called when the job has ended (started or not: not when this raises)."""
        with self._lock:
            self._check_free(device)
            job = self.store.create(kind, device, request)
            ctx = JobContext(job["id"], device, self.store, self.hub, on_end=on_end)
            thread = threading.Thread(target=self._run, args=(job, ctx, work), name=f"job-{job['id']}", daemon=True)
            self._running[device] = _Running(job, ctx, thread)
        thread.start()
        return self.get(job["id"]) or job

    @contextlib.contextmanager
    def reserve(self, device: str, holder: str) -> Iterator[None]:
        """Hold ``device`` for a request (``holder``: what it does, for the 409 of anyone else) while the
        block runs: :class:`Busy` when a job or another request holds it; checked and taken at once."""
        with self._lock:
            self._check_free(device)
            self._held[device] = holder
        try:
            yield
        finally:
            with self._lock:
                self._held.pop(device, None)

    def _run(self, job: dict[str, Any], ctx: JobContext, work: Work) -> None:
        try:
            self.store.update(job["id"], status="running", started_utc=now_utc())
        except HistoryError as exc:  # a job whose start is not in the history does not run
            ctx.end()
            self._finish(ctx, {"status": "failed", "error": f"not started: {exc}", "finished_utc": now_utc()})
            return
        self.hub.job(ctx.device, ctx.live())
        values: dict[str, Any]
        try:
            status, result = work(ctx)
            values = {
                "status": status,
                "result": result,
                "progress": 1.0 if status == "succeeded" else ctx.progress_value,
            }
            if status != "succeeded":
                values["error"] = result.get("error") or result.get("aborted") or status
        except JobStopped as exc:
            values = {"status": ctx.stop[0] if ctx.stop else "cancelled", "error": str(exc)}
        except BenchError as exc:
            values = {"status": "failed", "error": str(exc)}
        except OSError as exc:  # the machine refused (a full disk, a device gone): said, not a bug's traceback
            log.error("job %s (%s) failed: %s", job["id"], job["kind"], exc)
            values = {
                "status": "failed",
                "error": f"{exc.strerror or exc}" + (f": {Path(exc.filename).name}" if exc.filename else ""),
            }
        except Exception as exc:  # the service outlives a bug in a job: it is logged and the job says so
            log.exception("job %s (%s) failed", job["id"], job["kind"])
            values = {"status": "failed", "error": f"internal error: {type(exc).__name__}: {exc}"}
        if ctx.stop is not None and values["status"] in ("succeeded", "aborted", "failed"):
            values["status"] = ctx.stop[0]  # the operator's stop is why it ended, whatever the work made of it
            values["error"] = ctx.stop[1]
        values.update(finished_utc=now_utc(), message=ctx.message)
        ctx.end()
        self._finish(ctx, values)

    def _finish(self, ctx: JobContext, values: dict[str, Any]) -> None:
        """Write the job's end, then free its device; while the write fails, the job keeps the device and
        shows ``failed``, and the write is tried again every :data:`RETRY_WRITE_S`."""
        with self._lock:
            entry = self._running.get(ctx.device)
        while True:
            try:
                self.store.update(ctx.job_id, **values)
                break
            except Exception as exc:  # a full disk (HistoryError), or anything else the end could not be written for
                log.error("job %s: its end is not in the history yet: %s", ctx.job_id, exc)
                if entry is not None:
                    with self._lock:
                        entry.unsaved, entry.unsaved_because = dict(values), str(exc)
                if self._closing.wait(RETRY_WRITE_S):
                    return  # the service is going away: the next start marks the job interrupted
        with self._lock:
            self._running.pop(ctx.device, None)
        self.hub.job(ctx.device, None)

    def check_free(self, device: str) -> None:
        """:class:`Busy` when a job or a request holds ``device``."""
        with self._lock:
            self._check_free(device)

    def _check_free(self, device: str) -> None:
        running = self._running.get(device)
        if running is not None:
            raise Busy(device, self._shown(running))
        if device in self._held:
            raise Busy(device, None, self._held[device])

    def _shown(self, r: _Running) -> dict[str, Any]:
        """Job ``r`` as the history would show it, with what could not be written over it."""
        try:
            job = self.store.get(r.job["id"]) or dict(r.job)
        except HistoryError:
            job = dict(r.job)
        if r.unsaved is not None:
            job = {**job, **_shown_end(r.unsaved, r.unsaved_because)}
        return job

    def get(self, job_id: int) -> dict[str, Any] | None:
        """Job ``job_id`` as the history holds it, or, while its end cannot be written, as it is."""
        job = self.store.get(job_id)
        return self._overlaid([job])[0] if job is not None else None

    def history(self, **query: Any) -> list[dict[str, Any]]:
        """:meth:`JobStore.list` with the ends not yet written shown as they are."""
        return self._overlaid(self.store.list(**query))

    def _overlaid(self, jobs: list[dict[str, Any]]) -> list[dict[str, Any]]:
        """The jobs with what only the running ones know over them: an end not yet written, a live view."""
        with self._lock:
            unsaved = {r.job["id"]: r for r in self._running.values() if r.unsaved is not None}
            views = {r.job["id"]: r.ctx.live_view for r in self._running.values() if r.ctx.live_view is not None}
        out = []
        for job in jobs:
            if job["id"] in unsaved:
                job = {**job, **_shown_end(unsaved[job["id"]].unsaved or {}, unsaved[job["id"]].unsaved_because)}
            view = views.get(job["id"])
            out.append({**job, "live_url": view["url"], "live": view} if view is not None else job)
        return out

    def running(self) -> dict[str, int]:
        """Device -> the id of the job that holds it."""
        with self._lock:
            return {device: r.job["id"] for device, r in self._running.items()}

    def writing(self, recording: str) -> tuple[str, int] | None:
        """(device, job id) of the running job that writes the recording named ``recording``, or None."""
        for device, job_id in self.running().items():
            job = self.store.get(job_id)
            if job and job.get("recording") == recording:
                return device, job_id
        return None

    def cancel(self, job_id: int, reason: str = "cancelled by the operator") -> bool:
        """Ask job ``job_id`` to stop (False when it is not running: it ended, even if its end is not
        written yet)."""
        with self._lock:
            found = next((r for r in self._running.values() if r.job["id"] == job_id and r.unsaved is None), None)
        if found is None:
            return False
        found.ctx.request_stop("cancelled", reason)
        return True

    def estop(self, reason: str = "e-stop") -> list[int]:
        """Stop every running job as ``stopped`` (its hooks e-stop its devices); returns their ids (a job
        that has ended, its end not yet written, is not running: it is left alone)."""
        with self._lock:
            running = [r for r in self._running.values() if r.unsaved is None]
        for r in running:
            r.ctx.request_stop("stopped", reason)
        return [r.job["id"] for r in running]

    def join(self, timeout_s: float) -> None:
        """Wait for the running jobs to end (at shutdown, after they were asked to stop); a job whose end
        cannot be written stops retrying (the next start marks it interrupted)."""
        deadline = time.monotonic() + timeout_s
        self._closing.set()
        with self._lock:
            threads = [r.thread for r in self._running.values()]
        for t in threads:
            t.join(max(0.0, deadline - time.monotonic()))


def _shown_end(values: dict[str, Any], because: str) -> dict[str, Any]:
    """A job's end that the history could not take, as the API shows it: ``failed``, and why."""
    ended = values.get("status", "failed")
    return {
        "status": "failed",
        "finished_utc": values.get("finished_utc"),
        "error": (
            f"the history could not be written ({because}); the job ended {ended}"
            + (f" ({values['error']})" if values.get("error") else "")
            + "; its device stays reserved until the write succeeds"
        ),
        "unsaved": because,
    }
