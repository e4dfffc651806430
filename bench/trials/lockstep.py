"""The lockstep runner: the trial scripts on the simulated vehicle without the wall clock or MAVLink.

::

    flown = fly_lockstep(spec, record=Path("hover.mcap"))     # spec: a TrialSpec, hover or grasp
    print(flown.summary["position_error_rms_3d_m"], flown.run.real_time_factor)

The same script (:mod:`bench.trials.script`), the same monitor (:mod:`bench.trials.monitor`) and the
same summary (:func:`bench.trials.summary.trial_summary`) as a live trial (:mod:`bench.trials.trial`);
what differs is the clock and the link. The link is a :class:`~bench.sim.lockstep_link.LockstepVehicle`,
whose waits step the simulator; the companion's decision object runs beside it as a
:class:`~bench.companion.lockstep.LockstepCompanion` (it reads what MAVLink would carry and applies
its decisions directly), polled before every tick; the monitor samples at :data:`MONITOR_HZ` of
simulated time. ``bench sim --lockstep`` and every run of ``bench sweep`` fly this way. A crash is
an outcome (``aborted`` says so, ``run.crashed`` names it), not an error.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bench.companion.decision import Companion, Step, resolve_mode
from bench.companion.estimator import WindowEstimate
from bench.companion.lockstep import LockstepCompanion
from bench.devices.vehicle.base import FlightLimits
from bench.devices.vehicle.firmware import firmware_of
from bench.errors import BenchError
from bench.sim.build import build_sim
from bench.sim.lockstep_link import LockstepVehicle
from bench.sim.vehicle.vehicle import SimVehicle
from bench.telemetry.recorder import Recorder
from bench.trials.monitor import MONITOR_HZ, Monitor, Progress
from bench.trials.recording import flight_recorder, record_moments
from bench.trials.script import Flight, fly
from bench.trials.spec import TrialSpec, sim_spec_for
from bench.trials.summary import trial_summary
from bench.vehicles import load_vehicle

#: a recording gets a snapshot of every simulator topic every this many 1 ms ticks (100 Hz)
RECORD_EVERY = 10
#: with a prior estimate, the arms have this long (simulated) on the ground to reach its morphology
PRIME_TIMEOUT_S = 10.0


@dataclass(frozen=True)
class LockstepRun:
    """How the simulation went and how fast."""

    ticks: int
    sim_time_s: float
    wall_time_s: float
    #: the simulator's crash reason, None if it did not crash
    crashed: str | None

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else float("inf")


@dataclass
class LockstepFlight:
    """A flown trial: the summary (as a live trial's), the flight's samples, the companion, the run."""

    summary: dict[str, Any]
    flight: Flight
    companion: Companion
    vehicle: SimVehicle
    run: LockstepRun


def fly_lockstep(
    spec: TrialSpec,
    *,
    record: Path | None = None,
    params: Path | None = None,
    noise: bool = True,
    plant: Path | None = None,
    progress: Progress | None = None,
    on_step: Callable[[Step], None] | None = None,
    prior: WindowEstimate | None = None,
    on_recorder: Callable[[Recorder], None] | None = None,
) -> LockstepFlight:
    """Fly ``spec`` in lockstep on the simulated bench of :func:`~bench.trials.spec.sim_spec_for`.

    ``record`` gets every simulator topic at 100 Hz, the commands, the companion's estimates and
    decisions and the trial's moments; ``params`` is the autopilot's parameter memory; ``on_step``
    sees each companion step. ``plant`` is the vehicle file of the simulated physics (None: the
    paper's): the companion keeps the paper's model, and the summary (its truth, its power by the
    rotors' own law) is the plant's. ``prior`` is an estimate carried over from an earlier flight
    (:meth:`Companion.prime`): the arms go to its morphology and the model is pushed on the ground,
    before the script arms (at most :data:`PRIME_TIMEOUT_S` of simulated time). ``on_recorder(rec)``
    gets the recorder (with ``record``) before anything is recorded, as in :func:`bench.trials.trial.run_trial`.
    """
    sim = build_sim(sim_spec_for(spec, params=params, noise=noise, links=(), plant=plant))
    vehicle = sim.vehicle
    companion, note = lockstep_companion(spec, vehicle)
    if note is not None and progress is not None:
        progress(note)
    f = Flight(spec, clock=lambda: vehicle.time_s)
    t0_ns = time.time_ns()
    with _recorder(record, {"trial": spec.kind, "runner": "lockstep", **spec.to_dict()}) as rec:
        if rec is not None and on_recorder is not None:
            on_recorder(rec)
        loop = LockstepCompanion(companion, on_step=on_step, recorder=rec, t0_ns=t0_ns)
        task: list[asyncio.Task[Any]] = []

        def abort(reason: str) -> None:
            if f.aborted is None:
                f.aborted = reason
                if progress is not None:
                    progress(f"aborting: {reason}; landing")
                task[0].cancel(reason)

        monitor = Monitor(f, abort, companion=companion, progress=progress)

        def sample(v: SimVehicle) -> None:
            monitor.sample(v.state)

        link = LockstepVehicle(
            vehicle,
            limits=FlightLimits(max_altitude_m=spec.max_altitude_m, max_horizontal_m=spec.geofence_m),
            hooks=[(_ticks(vehicle, loop.rate_hz), loop.poll), (_ticks(vehicle, MONITOR_HZ), sample)],
            recorder=rec,
            record_every=RECORD_EVERY,
            t0_ns=t0_ns,
        )
        ticks0, wall0 = round(vehicle.time_s / vehicle.dt_s), time.perf_counter()
        if prior is not None:
            _prime(vehicle, loop, prior)
        asyncio.run(_fly(f, link, task))
        wall_s = time.perf_counter() - wall0
        summary = trial_summary(vehicle.plant, f, companion)
        if rec is not None:
            record_moments(rec, summary["moments"], t0_ns)
    ticks = round(vehicle.time_s / vehicle.dt_s) - ticks0
    run = LockstepRun(ticks, ticks * vehicle.dt_s, wall_s, vehicle.crashed)
    return LockstepFlight(summary, f, companion, vehicle, run)


def lockstep_companion(
    spec: TrialSpec, vehicle: SimVehicle, *, push_geometry_on_land: bool = False
) -> tuple[Companion, str | None]:
    """The companion ``spec`` asks for, in the mode the vehicle's firmware allows (read from its
    parameter names, as the real link reads the list), and the note when that is not the mode asked."""
    firmware = firmware_of(vehicle.params)
    mode, note = resolve_mode(spec.variant.companion, firmware)
    companion = Companion(
        load_vehicle(),
        mode,
        solver=spec.solver,  # type: ignore[arg-type]  # checked by check_spec
        estimator=spec.estimator,  # type: ignore[arg-type]
        firmware=firmware,
        push_geometry_on_land=push_geometry_on_land,
    )
    return companion, note


def _prime(vehicle: SimVehicle, loop: LockstepCompanion, prior: WindowEstimate) -> None:
    """Move the arms to the prior's morphology and let the companion push the model, on the ground."""
    step = loop.companion.prime(prior, vehicle.time_s)
    if step.move_rad is not None:
        vehicle.command_arms(step.move_rad)
    every = _ticks(vehicle, loop.rate_hz)
    end_s = vehicle.time_s + PRIME_TIMEOUT_S
    while loop.companion.settling and vehicle.time_s < end_s:
        vehicle.step(every)
        loop.poll(vehicle)


def _ticks(vehicle: SimVehicle, rate_hz: float) -> int:
    """How many 1 ms ticks apart a hook at ``rate_hz`` of simulated time runs."""
    return max(1, round(1.0 / (rate_hz * vehicle.dt_s)))


async def _fly(f: Flight, link: LockstepVehicle, task: list[asyncio.Task[Any]]) -> None:
    """The script as this task; an abort cancels it (the script's guard lands first)."""
    current = asyncio.current_task()
    assert current is not None
    task.append(current)
    try:
        async with link:
            await fly(link, f)
    except asyncio.CancelledError:
        if f.aborted is None:
            raise
        current.uncancel()
    except BenchError as exc:
        f.aborted = f.aborted or str(exc)


@contextlib.contextmanager
def _recorder(path: Path | None, spec: dict[str, Any]) -> Iterator[Recorder | None]:
    """The flight recorder of :mod:`bench.trials.recording`, or None."""
    if path is None:
        yield None
        return
    with flight_recorder(path, spec) as rec:
        yield rec
