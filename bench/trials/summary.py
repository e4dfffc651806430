"""What a trial measured, from samples of the truth over the hold: one definition for every runner.

Every runner of the flight scripts (:mod:`bench.trials.script`): the MAVSDK trial (``bench trial``),
the lockstep flight (``bench sim --lockstep``) and the sweep (``bench sweep``), fills a
:class:`HoldSamples` through the monitor and ends with :func:`trial_summary`, which calls
:func:`hold_summary`, so a figure means the same in all three:

* ``position_error_rms_m`` / ``position_error_max_m``: per axis (x, y, z NED), true position minus
  the setpoint, over the hold (on a real vehicle: its own position estimate);
* (the thrust figures are None where the thrusts are not known)
* ``thrust_spread``: max / min of the four mean rotor thrusts over the hold (1 = equal thrusts);
* ``mean_power_w``: rotor electrical power P = gamma f^1.5 per rotor (eq 3), summed, averaged
  over the hold (the instantaneous thrusts, so manoeuvring costs what it costs);
* ``flight_time_min``: the usable battery energy (85 % of the 6S 4200 mAh) over that power plus
  the avionics (:func:`bench.model.metrics.flight_time_min`);
* ``theta_deg``: the mean measured arm angles over the hold;
* ``position_error_rms_3d_m``: the RMS of the 3-D distance from the setpoint over the hold;
* ``tilt_max_deg``: the largest true tilt over the hold (None where the attitude is not known);
* ``mass_error_rel``, ``cog_error_m``: the companion's last confident estimate in the hold against
  the truth (None where either is unknown).

The hold is the script's ``hold`` phase from the moment the arms are at rest at their last goal:
when the companion moved them inside the window, the figures start after the move
(:mod:`bench.trials.phases`), and ``phases["hold"]`` says where they start and how long they cover
(``duration_s`` of the ``window_s`` flown).

:func:`trial_summary` adds the flight in phases (``phases``: ``takeoff``, ``morph``, ``hold``; and
``moments``, their times), the trial's outcome (``outcome``: ok / aborted / crashed, ``crash``: its
time from the take-off command and its phase, ``aborted``, ``landed``, ``armed``), the companion's
figures (``companion``: its first usable estimate, its arm moves) and, for a grasp, each gripper
event with the estimate and the arms before and after it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from bench.model.metrics import flight_time_min
from bench.model.vehicle import VehicleSpec
from bench.trials import phases

if TYPE_CHECKING:
    from bench.companion.decision import Companion
    from bench.trials.script import Flight

AXES = ("x", "y", "z")
#: an estimate within this fraction of its target counts as settled
SETTLED_REL = 0.03


@dataclass
class HoldSamples:
    """Samples over the hold, appended as the trial flies (any rate; the same instants for every list)."""

    #: the flight time of each instant (s; empty where the caller gave none)
    t_s: list[float] = field(default_factory=list)
    true_pos_ned_m: list[tuple[float, float, float]] = field(default_factory=list)
    setpoint_ned_m: list[tuple[float, float, float]] = field(default_factory=list)
    rotor_thrust_n: list[tuple[float, ...]] = field(default_factory=list)
    theta_rad: list[tuple[float, ...]] = field(default_factory=list)
    #: the true tilt at each instant, where known (rad)
    tilt_rad: list[float] = field(default_factory=list)
    #: the truth's mass (kg) and CoG (x, y, m) at the end of the hold, when known
    true_mass_kg: float | None = None
    true_cog_xy_m: tuple[float, float] | None = None
    #: the companion's last confident estimate in the hold, when there is one
    est_mass_kg: float | None = None
    est_cog_xy_m: tuple[float, float] | None = None

    def since(self, t0_s: float) -> HoldSamples:
        """The samples at or after ``t0_s`` (all of them when they carry no times), the rest kept.

        A list with fewer entries than instants (the thrusts before a real vehicle's first) keeps
        its latest entries, as many as instants are kept at most: they were appended in time order.
        """
        if len(self.t_s) != len(self.true_pos_ned_m):
            return self
        keep = [i for i, t in enumerate(self.t_s) if t >= t0_s]

        def pick(values: list[Any]) -> list[Any]:
            if len(values) == len(self.t_s):
                return [values[i] for i in keep]
            return list(values[len(values) - min(len(keep), len(values)) :])

        return dataclasses.replace(
            self,
            t_s=pick(self.t_s),
            true_pos_ned_m=pick(self.true_pos_ned_m),
            setpoint_ned_m=pick(self.setpoint_ned_m),
            rotor_thrust_n=pick(self.rotor_thrust_n),
            theta_rad=pick(self.theta_rad),
            tilt_rad=pick(self.tilt_rad),
        )

    def add(
        self,
        true_pos_ned_m: Any,
        setpoint_ned_m: Any,
        rotor_thrust_n: Any | None,
        theta_rad: Any,
        *,
        tilt_rad: float | None = None,
        t_s: float | None = None,
    ) -> None:
        """One instant; ``rotor_thrust_n`` (``tilt_rad``) None where the thrusts (the attitude) are not known."""
        if t_s is not None:
            self.t_s.append(float(t_s))
        self.true_pos_ned_m.append(_vec3(true_pos_ned_m))
        self.setpoint_ned_m.append(_vec3(setpoint_ned_m))
        if rotor_thrust_n is not None:
            self.rotor_thrust_n.append(tuple(float(v) for v in rotor_thrust_n))
        self.theta_rad.append(tuple(float(v) for v in theta_rad))
        if tilt_rad is not None:
            self.tilt_rad.append(float(tilt_rad))


def settled_after_s(
    samples: Sequence[tuple[float, float]], t0_s: float, target: float, rel: float = SETTLED_REL
) -> float | None:
    """Seconds from ``t0_s`` to the first of ``samples`` ((time s, value), in order) within ``rel`` of
    ``target`` that every later sample stays within too; None if there is none."""
    for i, (t, _value) in enumerate(samples):
        if all(abs(v - target) <= rel * abs(target) for _t, v in samples[i:]):
            return t - t0_s
    return None


def _vec3(v: Any) -> tuple[float, float, float]:
    x, y, z = (float(c) for c in v)
    return (x, y, z)


def _axes(values: np.ndarray) -> dict[str, float]:
    return {a: float(v) for a, v in zip(AXES, values, strict=True)}


def hold_summary(spec: VehicleSpec, s: HoldSamples) -> dict[str, Any]:
    """The summary of one hold (see the module docstring); ValueError without samples."""
    if not s.true_pos_ned_m:
        raise ValueError("no samples over the hold")
    err = np.asarray(s.true_pos_ned_m) - np.asarray(s.setpoint_ned_m)
    out: dict[str, Any] = {
        "samples": len(s.true_pos_ned_m),
        "position_error_rms_m": _axes(np.sqrt((err**2).mean(axis=0))),
        "position_error_max_m": _axes(np.abs(err).max(axis=0)),
        "position_error_rms_3d_m": float(np.sqrt((err**2).sum(axis=1).mean())),
        "tilt_max_deg": math.degrees(max(s.tilt_rad)) if s.tilt_rad else None,
        "thrust_n": None,
        "thrust_spread": None,
        "mean_power_w": None,
        "flight_time_min": None,
        "theta_deg": [math.degrees(float(v)) for v in np.asarray(s.theta_rad).mean(axis=0)],
        "mass_error_rel": None,
        "cog_error_m": None,
    }
    if s.rotor_thrust_n:
        f = np.asarray(s.rotor_thrust_n)
        mean_f = f.mean(axis=0)
        mean_power = float(spec.rotor.power_w(f).sum(axis=1).mean())  # eq (3) per rotor (the spec's law), summed
        out["thrust_n"] = [float(v) for v in mean_f]
        out["thrust_spread"] = float(mean_f.max() / mean_f.min()) if mean_f.min() > 0 else math.inf
        out["mean_power_w"] = mean_power
        out["flight_time_min"] = float(flight_time_min(spec, mean_power))
    if s.true_mass_kg is not None and s.est_mass_kg is not None:
        out["mass_error_rel"] = (s.est_mass_kg - s.true_mass_kg) / s.true_mass_kg
    if s.true_cog_xy_m is not None and s.est_cog_xy_m is not None:
        out["cog_error_m"] = math.dist(s.est_cog_xy_m, s.true_cog_xy_m)
    return out


#: the keys :func:`trial_summary` adds beside the hold's figures (everything else is :func:`hold_summary`'s)
TRIAL_KEYS = (
    "kind",
    "vehicle",
    "seed",
    "hold",
    "phases",
    "moments",
    "companion",
    "events",
    "outcome",
    "crash",
    "aborted",
    "landed",
    "armed",
    "recording",
)


def hold_figures(summary: dict[str, Any]) -> dict[str, Any] | None:
    """The hold's figures of a :func:`trial_summary` (None if the trial ended before the hold)."""
    if "hold" in summary:  # "no samples: ..."
        return None
    return {k: v for k, v in summary.items() if k not in TRIAL_KEYS}


def trial_summary(
    spec: VehicleSpec, f: Flight, companion: Companion | None, *, companion_t0_s: float = 0.0
) -> dict[str, Any]:
    """The summary of one flight of the scripts, whichever runner flew it (see the module docstring).

    ``companion_t0_s`` is the companion's clock at the flight's t = 0 (its estimates are stamped on it).
    """
    out: dict[str, Any] = {"kind": f.spec.kind, "vehicle": f.spec.vehicle, "seed": f.spec.seed}
    w = phases.windows(f, companion, companion_t0_s)
    hold = f.hold.since(w.hold_start_s) if w.hold_start_s is not None else HoldSamples()
    hold_phase: dict[str, Any] = phases.hold_window(w, len(hold.true_pos_ned_m))
    try:
        figures = hold_summary(spec, hold)
    except ValueError:
        why = "the arms still moved at the hold's end" if f.hold.true_pos_ned_m else "the trial ended before the hold"
        out["hold"] = f"no samples: {why}"
    else:
        out.update(figures)
        hold_phase.update(figures)
    crash = phases.crash_outcome(f, w)
    out["phases"] = {
        "takeoff": phases.takeoff_figures(f, w),
        "morph": phases.morph_figures(w),
        "hold": hold_phase,
    }
    out["moments"] = phases.moments(f, w, crash)
    out["companion"] = companion_figures(companion, companion_t0_s)
    if f.spec.kind == "grasp":
        out["events"] = gripper_events(f, companion, companion_t0_s)
    out["outcome"] = "crashed" if crash is not None else "aborted" if f.aborted else "ok"
    out["crash"] = crash
    out["aborted"] = f.aborted
    out["landed"] = f.landed
    out["armed"] = f.armed
    return out


def companion_figures(companion: Companion | None, t0_s: float = 0.0) -> dict[str, Any] | None:
    """When the companion first had a usable estimate and how often it moved the arms (flight time, s)."""
    if companion is None:
        return None
    moves = [d.time_s - t0_s for d in companion.decisions if d.move]
    history = companion.history
    return {
        "mode": companion.mode,
        "solver": companion.solver,
        "estimates": len(history),
        "first_estimate_s": history[0].time_s - t0_s if history else None,
        "arm_moves": len(moves),
        "last_move_s": moves[-1] if moves else None,
    }


def gripper_events(f: Flight, companion: Companion | None, t0_s: float = 0.0) -> list[dict[str, Any]]:
    """Each gripper event with the estimate and the arms before and after it and the settling time."""
    history = [(e.time_s - t0_s, e) for e in companion.history] if companion is not None else []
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
        item["theta_after_deg"] = _theta_near(f, min(end, f.truth[-1]["t_s"]) if f.truth else t0)
        out.append(item)
    return out


def _theta_near(f: Flight, t: float) -> list[float] | None:
    """Mean measured arm angles over the second before ``t`` (deg)."""
    near = [s["theta_rad"] for s in f.truth if t - 1.0 <= s["t_s"] < t]
    if not near:
        return None
    return [math.degrees(sum(col) / len(col)) for col in zip(*near, strict=True)]
