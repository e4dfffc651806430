"""Scripted trials (``bench trial hover|grasp``): fly a :class:`~bench.trials.spec.TrialSpec`, record, summarise.

By default the trial runs on the built-in simulated bench: the simulated autopilot (in this
process, real time), its Dynamixel twin on a pty and the companion (:mod:`bench.companion`, on its
own MAVLink endpoint), flown through MAVSDK (:class:`~bench.devices.vehicle.hw.VehicleLink`). With
``connect`` it flies a real vehicle or an outside simulator instead (and starts the companion on
``arms`` if given; else a companion is expected to run on the vehicle).

The flight is the one script of :mod:`bench.trials.script` (the lockstep runner and the sweep fly
it too), watched by the one :class:`~bench.trials.monitor.Monitor`, sampled here on the wall clock
at :data:`~bench.trials.monitor.MONITOR_HZ`, and summarised by
:func:`bench.trials.summary.trial_summary`. This runner adds what only a live flight has: a watch
on the flight link (no telemetry for :data:`LINK_LOST_S` aborts), Ctrl-C, and the
:class:`TrialControl` another thread stops it with. An abort lands the vehicle (the link's flight
guard; after a lost flight link nothing is commanded and the autopilot's own failsafe acts), keeps
the recording complete, and puts the reason in the summary's ``aborted``.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import signal
import tempfile
import threading
import time
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bench.companion.decision import Companion
from bench.companion.open import open_companion
from bench.companion.shell import CompanionShell
from bench.connect import open_vehicle, sim_link
from bench.devices.uri import free_udp_port
from bench.devices.vehicle.base import FlightLimits, Vehicle
from bench.errors import BenchError
from bench.sim.attached import DxlBusDevice
from bench.sim.sitl import Sitl
from bench.telemetry.recorder import Recorder
from bench.trials.monitor import MONITOR_HZ, Live, Monitor, Progress
from bench.trials.recording import SnapshotDevice, flight_recorder, record_moments
from bench.trials.script import LANDING_PHASES, Flight, fly
from bench.trials.spec import TrialSpec, sim_spec_for
from bench.trials.summary import trial_summary
from bench.vehicles import load_vehicle

log = logging.getLogger(__name__)

#: the companion's own MAVLink link when it runs here beside a real vehicle (``--arms``)
DEFAULT_COMPANION_LINK = "udpin://0.0.0.0:14541"
#: the Dynamixel twin's bus options in the simulated bench (packet timeout ~0.1 s, 5 retries; the
#: twin mounts its servos by the reference calibration, whatever the project folder holds)
TWIN_BUS_OPTIONS = "latency_ms=50&retries=5&calibration=reference"
#: no telemetry on the flight link for this long: the link is lost
LINK_LOST_S = 3.0


class TrialControl:
    """Stop a running trial from another thread (the service's cancel and e-stop).

    :meth:`abort` lands the vehicle like any safety abort; :meth:`estop` also freezes the arms
    where they are (the companion moves them no more), and asked a second time it terminates the
    flight (:meth:`~bench.devices.vehicle.base.Vehicle.terminate`: MAV_CMD_DO_FLIGHTTERMINATION, the
    motors stop in the air too). All return at once: the flight's own loop carries them out. Asked
    before the flight has started, they take effect as soon as it does.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._abort: Callable[[str], None] | None = None
        self._shell: CompanionShell | None = None
        self._vehicle: Vehicle | None = None
        self._pending: tuple[str, bool] | None = None
        self._estops = 0
        self._terminate_pending = False
        #: the termination task, kept so it is not collected before it ran
        self._terminating: asyncio.Task[None] | None = None

    def abort(self, reason: str) -> None:
        """End the trial early: the vehicle lands (or its motors are cut); ``reason`` is the summary's ``aborted``."""
        self._stop(reason, freeze=False)

    def estop(self, reason: str = "e-stop") -> None:
        """:meth:`abort`, and the arms hold where they are; the second time, the flight is terminated."""
        with self._lock:
            self._estops += 1
            second = self._estops >= 2
        self._stop(reason, freeze=True)
        if second:
            self._terminate()

    @property
    def terminated(self) -> bool:
        """Whether the flight termination was asked (the e-stop's second time)."""
        return self._estops >= 2

    def _terminate(self) -> None:
        with self._lock:
            if self._loop is None or self._vehicle is None:
                self._terminate_pending = True
                return
            loop = self._loop
        with contextlib.suppress(RuntimeError):  # the loop has closed: the trial is over already
            loop.call_soon_threadsafe(self._start_termination)

    def _start_termination(self) -> None:
        """On the flight's loop: MAV_CMD_DO_FLIGHTTERMINATION, beside whatever the flight guard does."""
        vehicle = self._vehicle
        if vehicle is not None and self._terminating is None:
            self._terminating = asyncio.ensure_future(vehicle.terminate())
            self._terminating.add_done_callback(_log_failure)

    def _stop(self, reason: str, *, freeze: bool) -> None:
        with self._lock:
            if self._loop is None or self._abort is None:
                if self._pending is None or freeze:
                    self._pending = (reason, freeze)
                return
            loop, abort, shell = self._loop, self._abort, self._shell
        if freeze and shell is not None:
            shell.freeze(reason)
        with contextlib.suppress(RuntimeError):  # the loop has closed: the trial is over already
            loop.call_soon_threadsafe(abort, reason)

    def _attach(
        self,
        loop: asyncio.AbstractEventLoop,
        abort: Callable[[str], None],
        shell: CompanionShell | None,
        vehicle: Vehicle | None = None,
    ) -> None:
        with self._lock:
            self._loop, self._abort, self._shell, self._vehicle = loop, abort, shell, vehicle
            pending, self._pending = self._pending, None
            terminate, self._terminate_pending = self._terminate_pending, False
        if pending is not None:
            reason, freeze = pending
            self._stop(reason, freeze=freeze)
        if terminate:
            self._terminate()

    def _detach(self) -> None:
        with self._lock:
            self._loop = self._abort = self._shell = self._vehicle = None


def _log_failure(task: asyncio.Task[None]) -> None:
    if not task.cancelled() and task.exception() is not None:
        log.warning("flight termination failed: %s", task.exception())


@dataclass
class Sources:
    """What a live trial flies with: the simulator (None on a real vehicle), the companion shell (None
    when the companion runs elsewhere), the vehicle link."""

    sitl: Sitl | None
    shell: CompanionShell | None
    vehicle: Vehicle


async def _monitor(monitor: Monitor, src: Sources) -> None:
    """The monitor on the wall clock: a sample every 1 / MONITOR_HZ s, on a fixed schedule (a late
    wake-up does not push every later sample back; fallen a whole period behind, it starts afresh
    rather than sampling in a burst)."""
    loop = asyncio.get_running_loop()
    period_s = 1.0 / MONITOR_HZ
    due_s = loop.time()
    while True:
        due_s += period_s
        now_s = loop.time()
        if now_s - due_s > period_s:
            due_s = now_s
        await asyncio.sleep(max(0.0, due_s - now_s))
        state = src.sitl.vehicle.state if src.sitl is not None else None
        monitor.sample(state)
        if state is None and monitor.f.phase == "hold":  # a real vehicle: its own position estimate
            with contextlib.suppress(BenchError):
                monitor.hold_from_vehicle(await src.vehicle.position(timeout_s=0.5))


async def _watch_link(f: Flight, vehicle: Vehicle, abort: Callable[[str], None]) -> None:
    """Abort when the flight link's telemetry stops (the vehicle's own failsafe then acts)."""
    while f.phase not in LANDING_PHASES:
        try:
            await vehicle.position(timeout_s=LINK_LOST_S)
        except BenchError:
            if f.phase not in ("connecting", *LANDING_PHASES):
                f.link_lost = True
                abort(f"MAVLink link lost: no telemetry for {LINK_LOST_S:g} s")
                return
        await asyncio.sleep(0.5)


# --- running -------------------------------------------------------------------------------
def run_trial(
    spec: TrialSpec,
    record: Path,
    *,
    connect: str | None = None,
    arms: str | None = None,
    progress: Progress | None = None,
    on_phase: Callable[[str, Sources], None] | None = None,
    companion_link: str | None = None,
    control: TrialControl | None = None,
    live: Live | None = None,
    sim_params: Path | None = None,
    on_recorder: Callable[[Recorder], None] | None = None,
) -> dict[str, Any]:
    """Fly ``spec``, record to ``record``; the summary (``aborted`` set if it ended early).

    With ``connect`` and ``arms`` the companion runs in this process on ``companion_link`` (its own
    MAVLink connection to the vehicle, default :data:`DEFAULT_COMPANION_LINK`) and the arm servos.

    ``on_phase(phase, sources)`` is called by the monitor when the phase changes (tests use it to
    make a device fail mid-flight through the simulator's own fault hooks). ``control`` stops the
    trial from another thread; ``live(sample)`` gets the monitor's view of the flight each tick
    (:data:`MONITOR_HZ`), on the trial's own thread: it must return at once. ``sim_params`` is a
    ``.params`` file the simulated autopilot starts with (its parameter memory) instead of the firmware's.
    ``on_recorder(rec)`` is called with the flight's recorder before anything is recorded (``--live``
    taps it there: :class:`bench.dashboards.live.LiveView`).
    """
    started_s, started_ns = time.monotonic(), time.time_ns()
    f = Flight(spec, clock=lambda: time.monotonic() - started_s)
    companions: list[Companion] = []
    with flight_recorder(record, {"trial": spec.kind, **spec.to_dict()}) as rec:
        if on_recorder is not None:
            on_recorder(rec)
        where = _Bench(connect, arms, companion_link or DEFAULT_COMPANION_LINK, sim_params)
        asyncio.run(_run(f, rec, where, progress, companions, on_phase, control, live))
        summary = trial_summary(load_vehicle(), f, companions[0] if companions else None, companion_t0_s=started_s)
        record_moments(rec, summary["moments"], started_ns)  # the recording's wall clock at the flight's t = 0
    summary["recording"] = str(record)
    return summary


@dataclass(frozen=True)
class _Bench:
    """Where a trial flies: ``connect`` None is the simulated bench (its autopilot starting from ``sim_params``)."""

    connect: str | None = None
    arms: str | None = None
    companion_link: str = DEFAULT_COMPANION_LINK
    sim_params: Path | None = None


async def _run(
    f: Flight,
    rec: Recorder,
    where: _Bench,
    progress: Progress | None,
    companions: list[Companion],
    on_phase: Callable[[str, Sources], None] | None = None,
    control: TrialControl | None = None,
    live: Live | None = None,
) -> None:
    script = asyncio.current_task()
    assert script is not None
    loop = asyncio.get_running_loop()

    def abort(reason: str) -> None:
        if f.aborted is None:
            f.aborted = reason
            if progress is not None:
                progress(f"aborting: {reason}; landing")
            flight.cancel(reason)

    async with _bench(f, rec, where) as src:
        shell = src.shell
        if shell is not None:
            companions.append(shell.companion)
        monitor = Monitor(
            f,
            abort,
            companion=shell.companion if shell is not None else None,
            log_lines=shell.stats.log if shell is not None else None,
            progress=progress,
            live=live,
            on_phase=(lambda phase: on_phase(phase, src)) if on_phase is not None else None,
        )
        flight = asyncio.create_task(fly(src.vehicle, f))
        sampler = asyncio.create_task(_monitor(monitor, src))
        watch = asyncio.create_task(_watch_link(f, src.vehicle, abort))
        if control is not None:
            control._attach(loop, abort, src.shell, src.vehicle)
        elif threading.current_thread() is threading.main_thread():
            with contextlib.suppress(NotImplementedError, RuntimeError):
                loop.add_signal_handler(signal.SIGINT, abort, "Ctrl-C")
        try:
            await flight
        except asyncio.CancelledError:
            if f.aborted is None:
                raise
        except BenchError as exc:
            f.aborted = f.aborted or str(exc)
        finally:
            if control is not None:
                control._detach()
            else:
                with contextlib.suppress(NotImplementedError, RuntimeError):
                    loop.remove_signal_handler(signal.SIGINT)
            for task in (sampler, watch):
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await task


@contextlib.asynccontextmanager
async def _bench(f: Flight, rec: Recorder, where: _Bench) -> AsyncIterator[Sources]:
    spec = f.spec
    connect, arms, companion_link = where.connect, where.arms, where.companion_link
    limits = FlightLimits(max_altitude_m=spec.max_altitude_m, max_horizontal_m=spec.geofence_m)
    if connect is not None:
        async with open_vehicle(connect, recorder=rec, limits=limits) as vehicle:
            if arms is None:  # a companion runs on the vehicle (bench companion), or none
                yield Sources(None, None, vehicle)
                return
            async with running_companion(companion_link, arms, spec.variant.companion, rec, spec.solver) as shell:
                yield Sources(None, shell, vehicle)
            return
    v = spec.variant
    with tempfile.TemporaryDirectory(prefix="bench-dxl-") as tmp:
        devices: list[Any] = [SnapshotDevice(rec)]
        dxl = DxlBusDevice(Path(tmp) / "dxl") if v.airframe == "morphing" else None
        if dxl is not None:
            devices.insert(0, dxl)
        port = free_udp_port()
        # the twin's bus thread shares this process (and its GIL) with the simulated autopilot:
        # allow it the latency of a loaded USB adapter rather than a quiet one
        arms_url = f"serial://{dxl.link_path}?{TWIN_BUS_OPTIONS}" if dxl is not None else None
        async with (
            sim_link(
                sim_spec_for(spec, params=where.sim_params),
                devices=devices,
                frames=rec,
                recorder=rec,
                limits=limits,
                extra_links=(f"udpout://127.0.0.1:{port}",),
            ) as (link, sitl),
            running_companion(f"udpin://127.0.0.1:{port}", arms_url, v.companion, rec, spec.solver) as shell,
        ):
            yield Sources(sitl, shell, link)


@contextlib.asynccontextmanager
async def running_companion(
    vehicle_url: str, arms_url: str | None, mode: str, rec: Recorder, solver: str = "exact"
) -> AsyncIterator[CompanionShell]:
    """The companion's loop on a thread of this process while the block runs (it records into ``rec``)."""
    with open_companion(vehicle_url, arms_url, mode, solver=solver, recorder=rec) as shell:
        thread = threading.Thread(target=shell.run, name="companion", daemon=True)
        thread.start()
        try:
            yield shell
        finally:
            shell.stop()
            await asyncio.to_thread(thread.join, 5.0)
