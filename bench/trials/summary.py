"""What a hover trial measured, from samples of the truth over the hold: one definition for every runner.

The MAVSDK trials (``bench trial``) and the lockstep sweep (``bench sweep``) both fill a
:class:`HoldSamples` and call :func:`hold_summary`, so a figure means the same in both:

* ``position_error_rms_m`` / ``position_error_max_m``: per axis (x, y, z NED), true position minus
  the setpoint, over the hold (on a real vehicle: its own position estimate);
* (the thrust figures are None where the thrusts are not known)
* ``thrust_spread``: max / min of the four mean rotor thrusts over the hold (1 = equal thrusts);
* ``mean_power_w``: rotor electrical power P = gamma f^1.5 per rotor (eq 3), summed, averaged
  over the hold (the instantaneous thrusts, so manoeuvring costs what it costs);
* ``flight_time_min``: the usable battery energy (85 % of the 6S 4200 mAh) over that power plus
  the avionics (:func:`bench.model.metrics.flight_time_min`);
* ``theta_deg``: the mean measured arm angles over the hold;
* ``mass_error_rel``, ``cog_error_m``: the companion's last confident estimate in the hold against
  the truth (None where either is unknown).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bench.model.metrics import flight_time_min
from bench.model.rotor import power_w
from bench.model.vehicle import VehicleSpec

AXES = ("x", "y", "z")
#: an estimate within this fraction of its target counts as settled
SETTLED_REL = 0.03


@dataclass
class HoldSamples:
    """Samples over the hold, appended as the trial flies (any rate; the same instants for every list)."""

    true_pos_ned_m: list[tuple[float, float, float]] = field(default_factory=list)
    setpoint_ned_m: list[tuple[float, float, float]] = field(default_factory=list)
    rotor_thrust_n: list[tuple[float, ...]] = field(default_factory=list)
    theta_rad: list[tuple[float, ...]] = field(default_factory=list)
    #: the truth's mass (kg) and CoG (x, y, m) at the end of the hold, when known
    true_mass_kg: float | None = None
    true_cog_xy_m: tuple[float, float] | None = None
    #: the companion's last confident estimate in the hold, when there is one
    est_mass_kg: float | None = None
    est_cog_xy_m: tuple[float, float] | None = None

    def add(
        self,
        true_pos_ned_m: Any,
        setpoint_ned_m: Any,
        rotor_thrust_n: Any | None,
        theta_rad: Any,
    ) -> None:
        """One instant; ``rotor_thrust_n`` None where the thrusts are not known (no thrust figures then)."""
        self.true_pos_ned_m.append(_vec3(true_pos_ned_m))
        self.setpoint_ned_m.append(_vec3(setpoint_ned_m))
        if rotor_thrust_n is not None:
            self.rotor_thrust_n.append(tuple(float(v) for v in rotor_thrust_n))
        self.theta_rad.append(tuple(float(v) for v in theta_rad))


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
        mean_power = float(power_w(f, spec.rotor.gamma_w_per_n1_5).sum(axis=1).mean())  # eq (3) per rotor, summed
        out["thrust_n"] = [float(v) for v in mean_f]
        out["thrust_spread"] = float(mean_f.max() / mean_f.min()) if mean_f.min() > 0 else math.inf
        out["mean_power_w"] = mean_power
        out["flight_time_min"] = float(flight_time_min(spec, mean_power))
    if s.true_mass_kg is not None and s.est_mass_kg is not None:
        out["mass_error_rel"] = (s.est_mass_kg - s.true_mass_kg) / s.true_mass_kg
    if s.true_cog_xy_m is not None and s.est_cog_xy_m is not None:
        out["cog_error_m"] = math.dist(s.est_cog_xy_m, s.true_cog_xy_m)
    return out
