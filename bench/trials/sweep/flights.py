"""One run of a sweep, in lockstep with the companion's decision object: the function a worker runs.

:func:`fly_hover` flies one :class:`~bench.trials.sweep.grid.RunKey`: the variant's vehicle
(:mod:`bench.trials.variants`) built with ``build_vehicle(SitlConfig(...))``, the payload attached
from the start and unknown to the firmware, a :class:`LockstepCompanion` polled every tick (it
estimates, and the adaptive one morphs and pushes), arm and take off at t = 0, hold; the hold is
sampled from the vehicle's truth over the last ``hold_s`` seconds into a :class:`HoldSamples` and
summarised by :func:`bench.trials.summary.hold_summary`. A crash is an outcome, not an error.

:func:`fly_grasp` flies the grasp figure's flight and returns its time series.

Both return plain JSON-able dicts and depend only on their arguments (the lockstep simulation is
deterministic: the same key and seed give the same numbers in any process, local or on Ray).
"""

from __future__ import annotations

import math
import time
from typing import Any

from bench.companion.decision import Companion, Step
from bench.companion.lockstep import LockstepCompanion
from bench.model.control import Quat, tilt_rad
from bench.model.vehicle import Payload
from bench.sim.lockstep import run_lockstep
from bench.sim.sitl import SitlConfig, build_vehicle
from bench.sim.vehicle.vehicle import SimVehicle
from bench.trials.summary import HoldSamples, hold_summary, settled_after_s
from bench.trials.sweep.grid import FlightSettings, GraspSettings, RunKey
from bench.trials.variants import variant
from bench.vehicles import load_vehicle

#: a grasp's estimate has settled when it stays within this fraction of the true mass


def tilt_deg(q_wxyz: Quat) -> float:
    """Angle between the body z axis and the vertical, deg."""
    return math.degrees(tilt_rad(q_wxyz))


class _Every:
    """True on every ``period_ticks``-th 1 ms tick from ``start_s`` on (sim time)."""

    def __init__(self, dt_s: float, rate_hz: float, start_s: float) -> None:
        self.dt_s = dt_s
        self.period = max(1, round(1.0 / (rate_hz * dt_s)))
        self.start_tick = round(start_s / dt_s)

    def __call__(self, t_s: float) -> bool:
        tick = round(t_s / self.dt_s)
        return tick >= self.start_tick and (tick - self.start_tick) % self.period == 0


def fly_hover(key: RunKey, flight: FlightSettings) -> dict[str, Any]:
    """Fly one run of the grid; the record ``runs/<run_id>.json`` holds (see the module docstring)."""
    v = variant(key.variant)
    spec = load_vehicle()
    vehicle, _table, _added = build_vehicle(
        SitlConfig(
            vehicle=v.airframe,
            controller=v.controller,
            payload_mass_kg=flight.payload_mass_kg,
            payload_at_m=key.payload_at_m,
            seed=key.seed,
        )
    )
    companion = Companion(spec, v.companion)
    moves: list[float] = []
    first_estimate_s: list[float] = []

    def on_step(step: Step) -> None:
        now = vehicle.time_s
        if step.move_rad is not None:
            moves.append(now)
        if step.estimate is not None and step.estimate.usable and not first_estimate_s:
            first_estimate_s.append(now)

    loop = LockstepCompanion(companion, on_step=on_step)
    hold = HoldSamples()
    tilts_deg: list[float] = []
    sample = _Every(vehicle.dt_s, flight.sample_hz, flight.duration_s - flight.hold_s)

    def script(t_s: float, veh: SimVehicle) -> None:
        loop.poll(veh)
        if t_s == 0.0:
            veh.arm()
            veh.takeoff(flight.takeoff_alt_m)
        elif sample(t_s):
            s = veh.state
            hold.add(s.true_pos_ned_m, s.setpoint_pos_ned_m, s.rotor_thrust_n, s.theta_meas_rad)
            tilts_deg.append(tilt_deg(s.true_q_wxyz))

    wall0 = time.perf_counter()
    result = run_lockstep(vehicle, flight.duration_s, script=script)
    wall_s = time.perf_counter() - wall0

    summary: dict[str, Any] | None = None
    if result.crashed is None and hold.true_pos_ned_m:
        state = vehicle.state
        hold.true_mass_kg = state.mass_kg
        hold.true_cog_xy_m = (state.cog_body_m[0], state.cog_body_m[1])
        if companion.last_good is not None:
            est = companion.last_good.estimate
            hold.est_mass_kg = float(est.mass_kg)
            hold.est_cog_xy_m = (float(est.cog_body_m[0]), float(est.cog_body_m[1]))
        summary = hold_summary(spec, hold)
        rms = summary["position_error_rms_m"]
        summary["position_error_rms_3d_m"] = math.sqrt(sum(rms[a] ** 2 for a in ("x", "y", "z")))
        summary["tilt_max_deg"] = max(tilts_deg)
    return {
        "kind": "hover",
        "run_id": key.run_id,
        "settings_hash": flight.digest(),
        "key": {
            "variant": key.variant,
            "direction": key.direction,
            "distance_m": key.distance_m,
            "seed": key.seed,
            "payload_mass_kg": flight.payload_mass_kg,
            "payload_at_m": list(key.payload_at_m),
        },
        "vehicle": {"airframe": v.airframe, "controller": v.controller, "companion": v.companion},
        "outcome": "crashed" if result.crashed is not None else ("ok" if summary is not None else "no-hold"),
        "crashed": result.crashed,
        "crashed_at_s": result.sim_time_s if result.crashed is not None else None,
        "sim_time_s": result.sim_time_s,
        "wall_time_s": wall_s,
        "hold": summary,
        "companion": {
            "first_estimate_s": first_estimate_s[0] if first_estimate_s else None,
            "arm_moves": len(moves),
            "last_move_s": moves[-1] if moves else None,
        },
    }


def fly_grasp(grasp: GraspSettings) -> dict[str, Any]:
    """The grasp figure's flight: the adaptive vehicle grabs ``grasp.mass_kg`` in hover and lets it go.

    Returns the time series (truth, the companion's usable estimates, the arm angles) and how long
    the estimate took to settle within 3 % of the true mass after the grab and after the release.
    """
    v = variant("morphing")
    spec = load_vehicle()
    vehicle, _table, _added = build_vehicle(SitlConfig(vehicle=v.airframe, controller=v.controller, seed=grasp.seed))
    estimates: list[dict[str, Any]] = []

    def on_step(step: Step) -> None:
        est = step.estimate
        if est is not None and est.usable:
            e = est.estimate
            estimates.append(
                {
                    "t_s": vehicle.time_s,
                    "mass_kg": float(e.mass_kg),
                    "cog_xy_m": [float(e.cog_body_m[0]), float(e.cog_body_m[1])],
                    "payload_mass_kg": float(e.payload_mass_kg),
                }
            )

    loop = LockstepCompanion(Companion(spec, v.companion), on_step=on_step)
    series: dict[str, list[Any]] = {"t_s": [], "true_mass_kg": [], "true_cog_xy_m": [], "theta_deg": []}
    sample = _Every(vehicle.dt_s, grasp.sample_hz, 0.0)
    grab_tick, release_tick = round(grasp.grab_s / vehicle.dt_s), round(grasp.release_s / vehicle.dt_s)

    def script(t_s: float, veh: SimVehicle) -> None:
        loop.poll(veh)
        tick = round(t_s / veh.dt_s)
        if tick == 0:
            veh.arm()
            veh.takeoff(grasp.takeoff_alt_m)
        elif tick == grab_tick:
            veh.set_pickup(Payload(grasp.mass_kg, grasp.at_m))
            veh.gripper(True)
        elif tick == release_tick:
            veh.gripper(False)
        if sample(t_s):
            s = veh.state
            series["t_s"].append(t_s)
            series["true_mass_kg"].append(s.mass_kg)
            series["true_cog_xy_m"].append([s.cog_body_m[0], s.cog_body_m[1]])
            series["theta_deg"].append([math.degrees(t) for t in s.theta_meas_rad])

    wall0 = time.perf_counter()
    result = run_lockstep(vehicle, grasp.duration_s, script=script)
    wall_s = time.perf_counter() - wall0
    bare_kg = spec.total_mass_kg
    return {
        "kind": "grasp",
        "run_id": "grasp",
        "settings_hash": grasp.digest(),
        "settings": {"mass_kg": grasp.mass_kg, "at_m": list(grasp.at_m), "seed": grasp.seed},
        "grab_s": grasp.grab_s,
        "release_s": grasp.release_s,
        "crashed": result.crashed,
        "sim_time_s": result.sim_time_s,
        "wall_time_s": wall_s,
        "settled_after_grab_s": _settled_after(estimates, grasp.grab_s, grasp.release_s, bare_kg + grasp.mass_kg),
        "settled_after_release_s": _settled_after(estimates, grasp.release_s, grasp.duration_s, bare_kg),
        "estimates": estimates,
        "series": series,
    }


def _settled_after(estimates: list[dict[str, Any]], after_s: float, until_s: float, mass_kg: float) -> float | None:
    """Seconds from ``after_s`` to the first estimate within 3 % of ``mass_kg`` that stays so until ``until_s``."""
    window = [(e["t_s"], e["mass_kg"]) for e in estimates if after_s < e["t_s"] <= until_s]
    return settled_after_s(window, after_s, mass_kg)
