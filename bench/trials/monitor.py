"""The trial's monitor: what every flight samples, and when it must stop, whatever its clock.

:meth:`Monitor.sample` is called about :data:`MONITOR_HZ` times a second of the flight's clock: by
a task on the wall clock during a live trial, by a hook of the lockstep link during a batch flight.
From the simulator's truth (when there is one) it fills the hold's samples (the ``hold`` phase
only, each with its time) and the truth series (mass, CoG, arm angles, position, tilt: the
summary's take-off and morph come from it), notes a crash (:attr:`Flight.crash`, with its time and
phase), and checks the abort conditions: a crash, the
geofence (a drift beyond ``limits.geofence_m``), a tilt beyond ``limits.max_tilt_deg``. From the
companion (when one runs here) it takes the last confident estimate in the hold and checks a servo
fault, a lost companion link and a diverging estimate. An abort calls ``abort(reason)`` (the
runner's: it stops the script, which lands). It also feeds the live view and the progress lines.

On a real vehicle there is no truth: the live runner adds the hold's samples from the vehicle's own
position estimate and the companion's thrusts (:meth:`Monitor.hold_from_vehicle`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from bench.companion.decision import MORPHING_MODES
from bench.model.control import tilt_rad
from bench.model.geometry import X_CONFIG_RAD
from bench.trials.script import LANDING_PHASES, Flight

if TYPE_CHECKING:
    from bench.companion.decision import Companion
    from bench.devices.vehicle.base import PositionSample
    from bench.sim.vehicle.snapshot import VehicleSnapshot

MONITOR_HZ = 20.0
PROGRESS_PERIOD_S = 1.0

Progress = Callable[[str], None]
#: the monitor's live view of the flight, each sample (see :meth:`Monitor.live_sample`)
Live = Callable[[dict[str, Any]], None]
Abort = Callable[[str], None]


class Monitor:
    """Samples one flight (see the module docstring).

    :param companion: the companion running beside the flight, if any (its estimates, its faults)
    :param log_lines: the companion shell's log, if any (a "diverged" line aborts)
    :param on_phase: called as ``on_phase(phase)`` when the phase changes
    """

    def __init__(
        self,
        f: Flight,
        abort: Abort,
        *,
        companion: Companion | None = None,
        log_lines: list[str] | None = None,
        progress: Progress | None = None,
        live: Live | None = None,
        on_phase: Callable[[str], None] | None = None,
    ) -> None:
        self.f = f
        self.abort = abort
        self.companion = companion
        self.log_lines = log_lines
        self.progress = progress
        self.live = live
        self.on_phase = on_phase
        self._phase = ""
        self._next_progress_s = 0.0
        self._tilt_max_rad = math.radians(f.spec.max_tilt_deg)

    def sample(self, state: VehicleSnapshot | None) -> None:
        """One sample of the flight: ``state`` is the simulator's snapshot (None on a real vehicle)."""
        f = self.f
        if f.phase != self._phase:
            self._phase = f.phase
            if self.on_phase is not None:
                self.on_phase(f.phase)
        now = f.clock()
        if state is not None:
            self._truth(state, now)
        if self.companion is not None:
            self._companion(self.companion)
        if self.live is not None:
            self.live(self.live_sample(state, now))
        if self.progress is not None and now >= self._next_progress_s:
            self._next_progress_s = now + PROGRESS_PERIOD_S
            self.progress(self.progress_line(state, now))

    def _truth(self, s: VehicleSnapshot, now: float) -> None:
        f, spec = self.f, self.f.spec
        f.landed, f.armed = bool(s.landed), bool(s.armed)
        theta = tuple(s.theta_meas_rad)
        true_tilt_rad = tilt_rad(s.true_q_wxyz)
        f.truth.append(
            {
                "t_s": now,
                "mass_kg": s.mass_kg,
                "cog_xy_m": [s.cog_body_m[0], s.cog_body_m[1]],
                "theta_rad": list(theta),
                "pos_ned_m": [float(v) for v in s.true_pos_ned_m],
                "tilt_rad": true_tilt_rad,
            }
        )
        if s.crashed is not None:
            if f.crash is None:
                f.crash = {"t_s": now, "phase": f.phase, "reason": str(s.crashed)}
            self.abort(f"crashed: {s.crashed}")
        home = s.home_pos_ned_m
        if math.hypot(s.pos_ned_m[0] - home[0], s.pos_ned_m[1] - home[1]) > spec.geofence_m:
            self.abort(f"outside the geofence: more than limits.geofence_m {spec.geofence_m:g} m from home")
        if tilt_rad(s.q_wxyz) > self._tilt_max_rad and f.phase != "landed":  # what the autopilot estimates
            self.abort(f"tilt beyond limits.max_tilt_deg {spec.max_tilt_deg:g} deg")
        if f.phase == "hold":
            f.hold.add(s.true_pos_ned_m, spec.hover_ned_m, s.rotor_thrust_n, theta, tilt_rad=true_tilt_rad, t_s=now)
            f.hold.true_mass_kg = s.mass_kg
            f.hold.true_cog_xy_m = (s.cog_body_m[0], s.cog_body_m[1])

    def hold_from_vehicle(self, sample: PositionSample) -> None:
        """A real vehicle's hold sample: its own position estimate, the companion's thrusts and arms."""
        if self.f.phase != "hold":
            return
        c = self.companion
        flight = c.last_flight if c is not None else None
        theta = c.theta_meas_rad if c is not None else X_CONFIG_RAD
        thrust = flight.rotor_thrust_n if flight else None
        self.f.hold.add(sample.pos_ned_m, self.f.spec.hover_ned_m, thrust, theta, t_s=self.f.clock())

    def _companion(self, c: Companion) -> None:
        f = self.f
        if c.faulted_arms and f.spec.variant.companion in MORPHING_MODES:
            self.abort(f"servo fault on arm {', '.join(str(a) for a in c.faulted_arms)}")
        if not c.link_ok and f.phase not in ("connecting", *LANDING_PHASES):
            self.abort("the companion lost its MAVLink link")
        if self.log_lines is not None and any("diverged" in line for line in self.log_lines):
            self.abort("the estimate diverged")
        if f.phase == "hold" and c.last_good is not None:
            e = c.last_good.estimate
            f.hold.est_mass_kg = e.mass_kg
            f.hold.est_cog_xy_m = (float(e.cog_body_m[0]), float(e.cog_body_m[1]))

    def live_sample(self, state: VehicleSnapshot | None, now: float) -> dict[str, Any]:
        """What the flight looks like now: the simulator's truth when there is one, else the companion's view."""
        f, c = self.f, self.companion
        out: dict[str, Any] = {
            "t_s": round(now, 3),
            "phase": f.phase,
            "aborted": f.aborted,
            "landed": f.landed,
            "armed": f.armed,
        }
        flight = c.last_flight if c is not None else None
        theta: Any
        if state is not None:
            out["pos_ned_m"] = [float(v) for v in state.true_pos_ned_m]
            out["rotor_thrust_n"] = [float(v) for v in state.rotor_thrust_n]
            theta = state.theta_meas_rad
        else:
            out["pos_ned_m"] = None
            out["rotor_thrust_n"] = [float(v) for v in flight.rotor_thrust_n] if flight is not None else None
            theta = c.theta_meas_rad if c is not None else None
        out["theta_deg"] = [math.degrees(t) for t in theta] if theta is not None else None
        out["faulted_arms"] = list(c.faulted_arms) if c is not None else []
        good = c.last_good if c is not None else None
        out["estimate"] = (
            {"mass_kg": good.estimate.mass_kg, "cog_xy_m": [float(v) for v in good.estimate.cog_body_m[:2]]}
            if good is not None
            else None
        )
        return out

    def progress_line(self, state: VehicleSnapshot | None, now: float) -> str:
        phase = self.f.phase
        if self.f.aborted is not None and phase != "landed":  # the script is stopped: what flies now is the landing
            phase = "ABORTED, landing"
        text = f"{now:6.1f} s  {phase:24s}"
        if state is not None:
            err = math.dist(state.true_pos_ned_m, self.f.spec.hover_ned_m)
            arms = "/".join(f"{math.degrees(t):.0f}" for t in state.theta_meas_rad)
            text += f"  error {100 * err:5.1f} cm  arms {arms} deg"
        return text
