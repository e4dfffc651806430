"""Scripted trials (``bench trial hover|grasp``): fly a :class:`~bench.trials.spec.TrialSpec`, record, summarise.

By default the trial runs on the built-in simulated bench: the simulated autopilot (in this
process, real time), its Dynamixel twin on a pty and the companion (:mod:`bench.companion`, on its
own MAVLink endpoint), flown through MAVSDK (:class:`~bench.devices.vehicle.hw.VehicleLink`). With
``connect`` it flies a real vehicle or an outside simulator instead (and starts the companion on
``arms`` if given; else a companion is expected to run on the vehicle).

A monitor samples the flight at :data:`MONITOR_HZ`: the hold's figures (:mod:`bench.trials.summary`,
from the simulator's truth; on a real vehicle the summary has none), progress lines,
and the abort conditions: a crash, a tilt beyond ``limits.max_tilt_deg``, a servo fault or a lost
link reported by the companion, a diverging estimate, the geofence (a setpoint beyond it is refused
by the vehicle link; a drift beyond it aborts), a lost MAVLink link, Ctrl-C. An abort lands the
vehicle (the link's flight guard; after a lost flight link nothing is commanded and the autopilot's
own failsafe acts), keeps the recording complete, and puts the reason in the summary's ``aborted``.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import signal
import tempfile
import threading
import time
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bench.companion.decision import Companion
from bench.companion.run import open_companion
from bench.companion.shell import CompanionShell
from bench.connect import open_vehicle, sim_link
from bench.devices.uri import free_udp_port
from bench.devices.vehicle.base import FlightLimits, Vehicle
from bench.errors import BenchError
from bench.model.control import tilt_rad
from bench.model.geometry import X_CONFIG_RAD
from bench.sim.attached import DxlBusDevice
from bench.sim.sitl import Sitl, SitlConfig
from bench.telemetry.recorder import Recorder
from bench.trials.recording import SnapshotDevice, flight_recorder
from bench.trials.spec import TrialSpec
from bench.trials.summary import HoldSamples, hold_summary, settled_after_s
from bench.vehicles import load_vehicle

MONITOR_HZ = 20.0
#: the companion's own MAVLink link when it runs here beside a real vehicle (``--arms``)
DEFAULT_COMPANION_LINK = "udpin://0.0.0.0:14541"
PROGRESS_PERIOD_S = 1.0
#: the Dynamixel twin's bus options in the simulated bench (packet timeout ~0.1 s, 5 retries)
TWIN_BUS_OPTIONS = "latency_ms=50&retries=5"
#: an abort lands within this (from 10 m at 0.7 m/s, and the disarm), else the motors are cut
LAND_TIMEOUT_S = 25.0
#: no telemetry on the flight link for this long: the link is lost
LINK_LOST_S = 3.0
#: grasp: the summary's hold is the carry's last seconds (at most half of it)
CARRY_HOLD_S = 4.0

Progress = Callable[[str], None]
#: the monitor's live view of the flight, each tick (see :func:`_live_sample`)
Live = Callable[[dict[str, Any]], None]


class TrialControl:
    """Stop a running trial from another thread (the service's cancel and e-stop).

    :meth:`abort` lands the vehicle like any safety abort; :meth:`estop` also freezes the arms
    where they are (the companion moves them no more). Both return at once: the flight's own loop
    carries them out. Asked before the flight has started, they take effect as soon as it does.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._abort: Callable[[str], None] | None = None
        self._shell: CompanionShell | None = None
        self._pending: tuple[str, bool] | None = None

    def abort(self, reason: str) -> None:
        """End the trial early: the vehicle lands (or its motors are cut); ``reason`` is the summary's ``aborted``."""
        self._stop(reason, freeze=False)

    def estop(self, reason: str = "e-stop") -> None:
        """:meth:`abort`, and the arms hold where they are."""
        self._stop(reason, freeze=True)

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
        self, loop: asyncio.AbstractEventLoop, abort: Callable[[str], None], shell: CompanionShell | None
    ) -> None:
        with self._lock:
            self._loop, self._abort, self._shell = loop, abort, shell
            pending, self._pending = self._pending, None
        if pending is not None:
            reason, freeze = pending
            self._stop(reason, freeze=freeze)

    def _detach(self) -> None:
        with self._lock:
            self._loop = self._abort = self._shell = None


class TrialAborted(BenchError):
    """The trial ended early for a safety reason (the vehicle was landed)."""


@dataclass
class _Flight:
    """What the monitor and the script share while flying."""

    spec: TrialSpec
    phase: str = "connecting"
    hold: HoldSamples = field(default_factory=HoldSamples)
    aborted: str | None = None
    events: list[dict[str, Any]] = field(default_factory=list)
    theta_log: list[tuple[float, tuple[float, ...]]] = field(default_factory=list)
    #: the flight link's telemetry stopped (set before the abort)
    link_lost: bool = False
    #: the simulator's last landed and armed state (None on a real vehicle)
    landed: bool | None = None
    armed: bool | None = None
    started_s: float = field(default_factory=time.monotonic)


# --- the flights ---------------------------------------------------------------------------
async def _hover(v: Vehicle, f: _Flight) -> None:
    spec = f.spec
    await v.wait_healthy()
    async with _guard(v, f):
        await _climb(v, f)
        f.phase = "hold (settling)"
        await v.sleep(spec.settle_hold_s)
        f.phase = "hold"
        await v.sleep(spec.hover_s - spec.settle_hold_s)
        f.phase = "landing"
        await v.stop_offboard()
        await v.land()
    f.phase = "landed"


async def _grasp(v: Vehicle, f: _Flight) -> None:
    spec = f.spec
    await v.wait_healthy()
    async with _guard(v, f):
        await _climb(v, f)
        f.phase = "hover before the grab"
        await v.sleep(spec.settle_s)
        f.events.append({"event": "grab", "t_s": time.monotonic() - f.started_s})
        await v.gripper(True)
        f.phase = "carry (settling)"  # the companion estimates and morphs (docs/companion.md: ~9 s)
        hold_s = min(CARRY_HOLD_S, spec.carry_s / 2)
        await v.sleep(spec.carry_s - hold_s)
        f.phase = "hold"  # the carry's last seconds: the summary's hold
        await v.sleep(hold_s)
        f.events.append({"event": "drop", "t_s": time.monotonic() - f.started_s})
        f.phase = "after the drop"
        await v.gripper(False)
        await v.sleep(spec.after_s)
        f.phase = "landing"
        await v.stop_offboard()
        await v.land()
    f.phase = "landed"


@contextlib.asynccontextmanager
async def _guard(v: Vehicle, f: _Flight) -> AsyncIterator[None]:
    """The vehicle link's flight guard (land on any error, else cut the motors), except after the
    flight link was lost: nothing can be commanded over it then (a command would only block on the
    dead link), and the autopilot's own failsafe (PX4's offboard and data-link loss) takes over."""
    try:
        yield
    except BaseException:
        if f.link_lost:
            raise
        async with v.flight_guard(land_timeout_s=LAND_TIMEOUT_S):
            raise


async def _climb(v: Vehicle, f: _Flight) -> None:
    spec = f.spec
    f.phase = "takeoff"
    await v.arm()
    await v.takeoff(spec.takeoff_alt_m)
    points = [*spec.waypoints_ned_m, spec.hover_ned_m]
    for i, point in enumerate(points):
        f.phase = "to the hover point" if i == len(points) - 1 else f"waypoint {i + 1}"
        await (v.start_offboard(point) if i == 0 else v.set_position(point))
        await v.wait_position(point, tolerance_m=0.2)


async def fly(vehicle: Vehicle, spec: TrialSpec) -> None:
    """Fly ``spec`` on any :class:`Vehicle` (a replay of its recording too), without monitor or summary."""
    await (_hover if spec.kind == "hover" else _grasp)(vehicle, _Flight(spec))


# --- the monitor ---------------------------------------------------------------------------
@dataclass
class Sources:
    sitl: Sitl | None
    shell: CompanionShell | None
    vehicle: Vehicle


async def _monitor(
    f: _Flight,
    src: Sources,
    abort: Callable[[str], None],
    progress: Progress | None,
    on_phase: Callable[[str, Sources], None] | None = None,
    live: Live | None = None,
) -> None:
    spec = f.spec
    next_progress = 0.0
    phase = ""
    tilt_max = math.radians(spec.max_tilt_deg)
    companion = src.shell.companion if src.shell is not None else None
    while True:
        await asyncio.sleep(1.0 / MONITOR_HZ)
        if f.phase != phase:
            phase = f.phase
            if on_phase is not None:
                on_phase(phase, src)
        state = src.sitl.vehicle.state if src.sitl is not None else None
        now = time.monotonic() - f.started_s
        if state is not None:
            f.landed, f.armed = bool(state.landed), bool(state.armed)
            f.theta_log.append((now, tuple(state.theta_meas_rad)))
            if state.crashed is not None:
                abort(f"crashed: {state.crashed}")
            home = state.home_pos_ned_m
            if math.hypot(state.pos_ned_m[0] - home[0], state.pos_ned_m[1] - home[1]) > spec.geofence_m:
                abort(f"outside the geofence: more than limits.geofence_m {spec.geofence_m:g} m from home")
            if tilt_rad(state.q_wxyz) > tilt_max and f.phase != "landed":
                abort(f"tilt beyond limits.max_tilt_deg {spec.max_tilt_deg:g} deg")
            if f.phase == "hold":
                f.hold.add(state.true_pos_ned_m, spec.hover_ned_m, state.rotor_thrust_n, state.theta_meas_rad)
                f.hold.true_mass_kg = state.mass_kg
                f.hold.true_cog_xy_m = (state.cog_body_m[0], state.cog_body_m[1])
        elif f.phase == "hold":  # a real vehicle: its own position estimate; thrusts from the companion
            with contextlib.suppress(BenchError):
                sample = await src.vehicle.position(timeout_s=0.5)
                flight = companion.last_flight if companion is not None else None
                theta = companion.theta_meas_rad if companion is not None else X_CONFIG_RAD
                f.hold.add(sample.pos_ned_m, spec.hover_ned_m, flight.rotor_thrust_n if flight else None, theta)
        if companion is not None:
            if companion.faulted_arms and spec.variant.companion == "adaptive":
                abort(f"servo fault on arm {', '.join(str(a) for a in companion.faulted_arms)}")
            if not companion.link_ok and f.phase not in ("connecting", "landed", "landing"):
                abort("the companion lost its MAVLink link")
            if src.shell is not None and any("diverged" in line for line in src.shell.stats.log):
                abort("the estimate diverged")
            if f.phase == "hold" and companion.last_good is not None:
                e = companion.last_good.estimate
                f.hold.est_mass_kg = e.mass_kg
                f.hold.est_cog_xy_m = (float(e.cog_body_m[0]), float(e.cog_body_m[1]))
        if live is not None:
            live(_live_sample(f, state, companion, now))
        if progress is not None and now >= next_progress:
            next_progress = now + PROGRESS_PERIOD_S
            progress(_progress_line(f, state, now))


def _live_sample(f: _Flight, state: Any, companion: Companion | None, now: float) -> dict[str, Any]:
    """What the flight looks like now: the simulator's truth when there is one, else the companion's view."""
    out: dict[str, Any] = {
        "t_s": round(now, 3),
        "phase": f.phase,
        "aborted": f.aborted,
        "landed": f.landed,
        "armed": f.armed,
    }
    flight = companion.last_flight if companion is not None else None
    if state is not None:
        out["pos_ned_m"] = [float(v) for v in state.true_pos_ned_m]
        out["rotor_thrust_n"] = [float(v) for v in state.rotor_thrust_n]
        theta = state.theta_meas_rad
    else:
        out["pos_ned_m"] = None
        out["rotor_thrust_n"] = [float(v) for v in flight.rotor_thrust_n] if flight is not None else None
        theta = companion.theta_meas_rad if companion is not None else None
    out["theta_deg"] = [math.degrees(t) for t in theta] if theta is not None else None
    out["faulted_arms"] = list(companion.faulted_arms) if companion is not None else []
    good = companion.last_good if companion is not None else None
    out["estimate"] = (
        {"mass_kg": good.estimate.mass_kg, "cog_xy_m": [float(v) for v in good.estimate.cog_body_m[:2]]}
        if good is not None
        else None
    )
    return out


async def _watch_link(f: _Flight, vehicle: Vehicle, abort: Callable[[str], None]) -> None:
    """Abort when the flight link's telemetry stops (the vehicle's own failsafe then acts)."""
    while f.phase not in ("landing", "landed"):
        try:
            await vehicle.position(timeout_s=LINK_LOST_S)
        except BenchError:
            if f.phase not in ("connecting", "landing", "landed"):
                f.link_lost = True
                abort(f"MAVLink link lost: no telemetry for {LINK_LOST_S:g} s")
                return
        await asyncio.sleep(0.5)


def _progress_line(f: _Flight, state: Any, now: float) -> str:
    text = f"{now:6.1f} s  {f.phase:24s}"
    if state is not None:
        err = math.dist(state.true_pos_ned_m, f.spec.hover_ned_m)
        arms = "/".join(f"{math.degrees(t):.0f}" for t in state.theta_meas_rad)
        text += f"  error {100 * err:5.1f} cm  arms {arms} deg"
    return text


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
) -> dict[str, Any]:
    """Fly ``spec``, record to ``record``; the summary (``aborted`` set if it ended early).

    With ``connect`` and ``arms`` the companion runs in this process on ``companion_link`` (its own
    MAVLink connection to the vehicle, default :data:`DEFAULT_COMPANION_LINK`) and the arm servos.

    ``on_phase(phase, sources)`` is called by the monitor when the phase changes (tests use it to
    make a device fail mid-flight through the simulator's own fault hooks). ``control`` stops the
    trial from another thread; ``live(sample)`` gets the monitor's view of the flight each tick
    (:data:`MONITOR_HZ`), on the trial's own thread: it must return at once. ``sim_params`` is a
    ``.params`` file the simulated autopilot starts with (its parameter memory) instead of the firmware's.
    """
    f = _Flight(spec)
    companions: list[Companion] = []
    with flight_recorder(record, {"trial": spec.kind, **spec.to_dict()}) as rec:
        where = _Bench(connect, arms, companion_link or DEFAULT_COMPANION_LINK, sim_params)
        asyncio.run(_run(f, rec, where, progress, companions, on_phase, control, live))
    return _summary(f, record, companions[0] if companions else None)


@dataclass(frozen=True)
class _Bench:
    """Where a trial flies: ``connect`` None is the simulated bench (its autopilot starting from ``sim_params``)."""

    connect: str | None = None
    arms: str | None = None
    companion_link: str = DEFAULT_COMPANION_LINK
    sim_params: Path | None = None


async def _run(
    f: _Flight,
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
        if src.shell is not None:
            companions.append(src.shell.companion)
        fly = _hover if f.spec.kind == "hover" else _grasp
        flight = asyncio.create_task(fly(src.vehicle, f))
        monitor = asyncio.create_task(_monitor(f, src, abort, progress, on_phase, live))
        watch = asyncio.create_task(_watch_link(f, src.vehicle, abort))
        if control is not None:
            control._attach(loop, abort, src.shell)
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
            for task in (monitor, watch):
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await task


@contextlib.asynccontextmanager
async def _bench(f: _Flight, rec: Recorder, where: _Bench) -> AsyncIterator[Sources]:
    spec = f.spec
    connect, arms, companion_link = where.connect, where.arms, where.companion_link
    limits = FlightLimits(max_altitude_m=spec.max_altitude_m, max_horizontal_m=spec.geofence_m)
    if connect is not None:
        async with open_vehicle(connect, recorder=rec, limits=limits) as vehicle:
            if arms is None:  # a companion runs on the vehicle (bench companion), or none
                yield Sources(None, None, vehicle)
                return
            async with running_companion(companion_link, arms, spec.variant.companion, rec) as shell:
                yield Sources(None, shell, vehicle)
            return
    v = spec.variant
    with tempfile.TemporaryDirectory(prefix="bench-dxl-") as tmp:
        devices: list[Any] = [SnapshotDevice(rec)]
        dxl = DxlBusDevice(Path(tmp) / "dxl") if v.airframe == "morphing" else None
        if dxl is not None:
            devices.insert(0, dxl)
        config = SitlConfig(
            vehicle=v.airframe,
            controller=v.controller,
            payload_mass_kg=spec.payload_mass_kg,
            payload_at_m=spec.payload_at_m,
            pickup_mass_kg=spec.pickup_mass_kg if spec.kind == "grasp" else 0.0,
            pickup_at_m=spec.pickup_at_m,
            seed=spec.seed,
            recorder=rec,
            devices=tuple(devices),
            params_file=where.sim_params,
        )
        port = free_udp_port()
        # the twin's bus thread shares this process (and its GIL) with the simulated autopilot:
        # allow it the latency of a loaded USB adapter rather than a quiet one
        arms_url = f"serial://{dxl.link_path}?{TWIN_BUS_OPTIONS}" if dxl is not None else None
        async with (
            sim_link(config, recorder=rec, limits=limits, extra_mavlink=(f"udpout://127.0.0.1:{port}",)) as (
                link,
                sitl,
            ),
            running_companion(f"udpin://127.0.0.1:{port}", arms_url, v.companion, rec) as shell,
        ):
            yield Sources(sitl, shell, link)


@contextlib.asynccontextmanager
async def running_companion(
    vehicle_url: str, arms_url: str | None, mode: str, rec: Recorder
) -> AsyncIterator[CompanionShell]:
    """The companion's loop on a thread of this process while the block runs (it records into ``rec``)."""
    with open_companion(vehicle_url, arms_url, mode, recorder=rec) as shell:
        thread = threading.Thread(target=shell.run, name="companion", daemon=True)
        thread.start()
        try:
            yield shell
        finally:
            shell.stop()
            await asyncio.to_thread(thread.join, 5.0)


def _summary(f: _Flight, record: Path, companion: Companion | None) -> dict[str, Any]:
    spec = load_vehicle()
    out: dict[str, Any] = {"kind": f.spec.kind, "vehicle": f.spec.vehicle, "seed": f.spec.seed}
    try:
        out.update(hold_summary(spec, f.hold))
    except ValueError:
        out["hold"] = "no samples: the trial ended before the hold"
    if f.spec.kind == "grasp":
        out["events"] = _events(f, companion)
    out["aborted"] = f.aborted
    out["landed"] = f.landed
    out["armed"] = f.armed
    out["recording"] = str(record)
    return out


def _events(f: _Flight, companion: Companion | None) -> list[dict[str, Any]]:
    """Each gripper event with the estimate and the arms before and after it and the settling time."""
    history = [(e.time_s - f.started_s, e) for e in companion.history] if companion is not None else []
    ends = [e["t_s"] for e in f.events[1:]] + [math.inf]
    out = []
    for event, end in zip(f.events, ends, strict=True):
        t0 = event["t_s"]
        before = [e for t, e in history if t < t0]
        during = [(t, e) for t, e in history if t0 < t < end]
        item: dict[str, Any] = dict(event)
        item["mass_before_kg"] = before[-1].estimate.mass_kg if before else None
        item["mass_after_kg"] = during[-1][1].estimate.mass_kg if during else None
        masses = [(t, e.estimate.mass_kg) for t, e in during]
        item["estimate_settled_s"] = settled_after_s(masses, t0, masses[-1][1]) if masses else None
        item["theta_before_deg"] = _theta_near(f, t0)
        item["theta_after_deg"] = _theta_near(f, min(end, f.theta_log[-1][0]) if f.theta_log else t0)
        out.append(item)
    return out


def _theta_near(f: _Flight, t: float) -> list[float] | None:
    """Mean measured arm angles over the second before ``t`` (deg)."""
    near = [th for ts, th in f.theta_log if t - 1.0 <= ts < t]
    if not near:
        return None
    return [math.degrees(sum(col) / len(col)) for col in zip(*near, strict=True)]
