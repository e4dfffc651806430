"""The lockstep hover: arm, take off to ``MIS_TAKEOFF_ALT`` and hold, as fast as the machine goes.

No wall clock and no MAVLink: the script drives :class:`~bench.sim.vehicle.SimVehicle` directly
through :func:`bench.sim.lockstep.run_lockstep` (``bench sim --lockstep SECONDS``). The companion's
decision object runs beside it (:class:`bench.companion.lockstep.LockstepCompanion`): adaptive when
the firmware's controller is (``MQ_CTRL_MODE`` 1), estimate-only otherwise, nothing on the fixed
vehicle. The hold error is measured over the second half.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bench.companion.decision import Companion, Mode
from bench.companion.lockstep import LockstepCompanion
from bench.errors import UserError
from bench.sim.lockstep import LockstepResult, run_lockstep
from bench.sim.sitl import SitlConfig, build_vehicle
from bench.sim.vehicle.vehicle import SimVehicle
from bench.telemetry.recorder import Recorder
from bench.trials.recording import flight_recorder
from bench.vehicles import load_vehicle

MAX_DURATION_S = 3600.0


@dataclass(frozen=True)
class LockstepHover:
    """What a lockstep hover measured."""

    run: LockstepResult
    #: RMS distance from the hold point over the second half (NaN if that half is empty), m
    hold_error_rms_m: float


def run_lockstep_hover(config: SitlConfig, duration_s: float, record: Path | None = None) -> LockstepHover:
    """Fly ``duration_s`` of simulated hover (UserError outside (0, 3600] s), optionally recorded."""
    if not (math.isfinite(duration_s) and 0.0 < duration_s <= MAX_DURATION_S):
        raise UserError(
            f"--lockstep must be a number of seconds in (0, {MAX_DURATION_S:g}], got {duration_s:g}", field="lockstep"
        )
    vehicle, _table, _added = build_vehicle(config)
    mode: Mode = "adaptive" if vehicle.get_param("MQ_CTRL_MODE") == 1 else "estimate-only"
    companion = Companion(load_vehicle(), "fixed" if config.vehicle == "fixed" else mode)
    t0_ns = time.time_ns()
    alt_m = float(vehicle.get_param("MIS_TAKEOFF_ALT") or 2.5)
    hold_ned_m = np.asarray(vehicle.state.home_pos_ned_m) + np.array([0.0, 0.0, -alt_m])
    errors_m: list[float] = []

    def script(t_s: float, v: SimVehicle) -> None:
        loop.poll(v)
        if t_s == 0.0:
            v.arm()
            v.takeoff(alt_m)
        elif t_s >= duration_s / 2 and round(t_s * 1000) % 10 == 0:  # the hold's error at 100 Hz
            errors_m.append(float(np.linalg.norm(np.asarray(v.state.true_pos_ned_m) - hold_ned_m)))

    spec = {
        "trial": "lockstep_hover",
        "duration_s": duration_s,
        "seed": config.seed,
        "vehicle": config.vehicle,
        "controller": config.controller or "MQ_CTRL_MODE",
        "payload_mass_kg": config.payload_mass_kg,
        "payload_at_m": list(config.payload_at_m),
    }
    with _recorder(record, spec) as rec:
        loop = LockstepCompanion(companion, recorder=rec, t0_ns=t0_ns)
        result = run_lockstep(vehicle, duration_s, recorder=rec, record_every=10, script=script, start_time_ns=t0_ns)
    rms_m = math.sqrt(sum(e * e for e in errors_m) / len(errors_m)) if errors_m else math.nan
    return LockstepHover(result, rms_m)


@contextmanager
def _recorder(path: Path | None, spec: dict[str, Any]) -> Iterator[Recorder | None]:
    """The flight recorder of :mod:`bench.trials.recording`, or None."""
    if path is None:
        yield None
        return
    with flight_recorder(path, spec) as rec:
        yield rec
