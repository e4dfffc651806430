"""In-flight estimation of mass, CoG and inertia: eq (11)-(14) over a gated window of hover samples.

Eq (11)-(14) hold in a steady hover only (the thrusts carry the weight and no moment about the
CoG), so a sample enters the window only when the vehicle is near hover (:class:`Gates`): in the
air, small tilt, small body rates, small vertical speed and acceleration, slow horizontally, and
the arms at rest for a while. The estimate uses the window's mean thrusts and arm angles
(:func:`bench.model.estimation.estimate_from_thrusts`).

A grab or a drop changes the total thrust (and the moment of the thrusts) in steps: when the
mean of the latest samples differs from the window's by more than :attr:`Gates.step_force_n` or
:attr:`Gates.step_moment_n_m`, the window restarts. An estimate outside physical bounds (mass
outside 0.5-2.5x the bare vehicle, CoG outside the rotor polygon) is flagged and not used.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from bench.companion.samples import ArmsSample
from bench.devices.vehicle.flight_sample import FlightSample
from bench.model.estimation import Estimate, estimate_from_thrusts
from bench.model.geometry import rotor_positions_body_m
from bench.model.mass import drone_only
from bench.model.vehicle import VehicleSpec


@dataclass(frozen=True)
class Gates:
    """When a sample counts as hover, and how the window behaves (see ``docs/companion.md``)."""

    tilt_max_rad: float = math.radians(5.0)
    rate_max_rad_s: float = 0.2
    vz_max_m_s: float = 0.15
    vxy_max_m_s: float = 0.3
    #: vertical acceleration, from the velocity over :attr:`acc_baseline_s`
    acc_max_m_s2: float = 0.5
    acc_baseline_s: float = 0.2
    #: the arms must have been still this long
    arms_rest_s: float = 0.5
    #: the window: at most this long, and an estimate is confident from this many samples
    window_s: float = 2.0
    min_samples: int = 75
    #: a step between the recent samples and the window restarts it
    recent_s: float = 0.3
    step_force_n: float = 1.5
    step_moment_n_m: float = 0.08
    #: physical bounds (multiples of the bare vehicle's mass)
    mass_min_ratio: float = 0.5
    mass_max_ratio: float = 2.5
    #: samples are correlated (the rate loop's noise): n / this is the effective count
    correlation_samples: float = 5.0


@dataclass(frozen=True)
class WindowEstimate:
    """One estimate and what stands behind it."""

    time_s: float
    estimate: Estimate
    #: mean arm angles of the window, rad
    theta_rad: tuple[float, ...]
    #: mean rotor thrusts of the window, N
    thrust_n: tuple[float, ...]
    samples: int
    #: one-sigma noise of the mass (kg) and CoG (m) of the window mean
    mass_sigma_kg: float
    cog_sigma_m: float
    #: within physical bounds
    valid: bool
    #: enough samples
    confident: bool
    note: str

    @property
    def usable(self) -> bool:
        return self.valid and self.confident


def bounds_notes(
    spec: VehicleSpec,
    est: Estimate,
    theta_rad: np.ndarray,
    bare_mass_kg: float,
    mass_min_ratio: float,
    mass_max_ratio: float,
) -> list[str]:
    """Why ``est`` is outside the physical bounds (empty: within them): its mass outside
    ``mass_min_ratio``-``mass_max_ratio`` x the bare vehicle's, its CoG outside the rotor polygon."""
    notes = []
    if not (mass_min_ratio * bare_mass_kg <= est.mass_kg <= mass_max_ratio * bare_mass_kg):
        notes.append(
            f"mass {est.mass_kg:.2f} kg outside {mass_min_ratio:g}-{mass_max_ratio:g}x the bare {bare_mass_kg:.2f} kg"
        )
    rotors = rotor_positions_body_m(theta_rad, spec.body.width_m, spec.arm.length_m)[:, :2]
    if not inside_polygon(np.asarray(est.cog_body_m[:2]), rotors):
        notes.append("CoG outside the rotor polygon")
    return notes


def inside_polygon(point_xy: np.ndarray, vertices_xy: np.ndarray) -> bool:
    """Whether a point is strictly inside the convex polygon of the rotors (any vertex order)."""
    centre = vertices_xy.mean(axis=0)
    angles = np.arctan2(vertices_xy[:, 1] - centre[1], vertices_xy[:, 0] - centre[0])
    v = vertices_xy[np.argsort(angles)]
    edges = np.roll(v, -1, axis=0) - v
    rel = point_xy - v
    cross = edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0]
    return bool(np.all(cross > 0.0))


class HoverEstimator:
    """Feeds on samples; :meth:`estimate` gives the window's estimate (None while it is empty)."""

    def __init__(self, spec: VehicleSpec, gates: Gates = Gates()) -> None:
        self.spec = spec
        self.gates = gates
        self._bare_mass_kg = float(drone_only(spec, np.zeros(4)).mass_kg)
        self._window: deque[tuple[float, np.ndarray, np.ndarray]] = deque()
        self._vz: deque[tuple[float, float]] = deque()
        self._arms: ArmsSample | None = None
        self._arms_still_since_s: float | None = None
        #: how many times a step restarted the window, and how many samples were ever taken
        self.restarts = 0
        self.accepted = 0
        #: why the last sample was left out ("" if it was taken)
        self.last_rejection = ""

    # --- inputs --------------------------------------------------------------------------------
    def on_arms(self, sample: ArmsSample) -> None:
        if (
            sample.moving
            or self._arms is None
            or not np.allclose(sample.theta_meas_rad, self._arms.theta_meas_rad, atol=math.radians(0.3))
        ):
            self._arms_still_since_s = None if sample.moving else sample.time_s
        elif self._arms_still_since_s is None:
            self._arms_still_since_s = sample.time_s
        self._arms = sample

    def on_flight(self, sample: FlightSample) -> bool:
        """Take the sample if it passes the gates (True); a step restarts the window."""
        g = self.gates
        t = sample.time_s
        self._vz.append((t, sample.vel_ned_m_s[2]))
        while self._vz and self._vz[0][0] < t - g.acc_baseline_s:
            self._vz.popleft()
        reason = self._rejection(sample)
        self.last_rejection = reason
        if reason:
            return False
        assert self._arms is not None  # _rejection checked it
        f = np.asarray(sample.rotor_thrust_n, dtype=float)
        theta = np.asarray(self._arms.theta_meas_rad, dtype=float)
        self._window.append((t, f, theta))
        self.accepted += 1
        while self._window and self._window[0][0] < t - g.window_s:
            self._window.popleft()
        self._check_step(t)
        return True

    def reset(self) -> None:
        """Forget the window (e.g. the arms were commanded to move)."""
        self._window.clear()

    def _rejection(self, s: FlightSample) -> str:
        g = self.gates
        if not s.airborne:
            return "not in the air"
        if self._arms is None or self._arms_still_since_s is None:
            return "arms moving"
        if s.time_s - self._arms_still_since_s < g.arms_rest_s:
            return "arms settling"
        if s.tilt_rad > g.tilt_max_rad:
            return "tilted"
        if max(abs(w) for w in s.rates_body_rad_s) > g.rate_max_rad_s:
            return "rotating"
        if abs(s.vel_ned_m_s[2]) > g.vz_max_m_s:
            return "climbing or sinking"
        if math.hypot(s.vel_ned_m_s[0], s.vel_ned_m_s[1]) > g.vxy_max_m_s:
            return "moving horizontally"
        if len(self._vz) >= 2:
            (t0, v0), (t1, v1) = self._vz[0], self._vz[-1]
            if t1 - t0 >= 0.5 * g.acc_baseline_s and abs(v1 - v0) / (t1 - t0) > g.acc_max_m_s2:
                return "accelerating"
        if not all(math.isfinite(f) and f >= 0.0 for f in s.rotor_thrust_n):
            return "bad thrust"
        return ""

    def _moment(self, f: np.ndarray, theta: np.ndarray) -> np.ndarray:
        r = rotor_positions_body_m(theta, self.spec.body.width_m, self.spec.arm.length_m)
        return np.asarray(f @ r[:, :2])

    def _check_step(self, t: float) -> None:
        g = self.gates
        recent = [w for w in self._window if w[0] >= t - g.recent_s]
        older = [w for w in self._window if w[0] < t - g.recent_s]
        if len(recent) < 3 or len(older) < 3:
            return
        f_new = np.mean([w[1] for w in recent], axis=0)
        f_old = np.mean([w[1] for w in older], axis=0)
        th_new = np.mean([w[2] for w in recent], axis=0)
        th_old = np.mean([w[2] for w in older], axis=0)
        d_force = abs(f_new.sum() - f_old.sum())
        d_moment = float(np.linalg.norm(self._moment(f_new, th_new) - self._moment(f_old, th_old)))
        if d_force > g.step_force_n or d_moment > g.step_moment_n_m:
            self.restarts += 1
            for w in older:
                self._window.remove(w)

    # --- output --------------------------------------------------------------------------------
    @property
    def samples(self) -> int:
        return len(self._window)

    def estimate(self, now_s: float) -> WindowEstimate | None:
        """Eq (11)-(14) on the window's means, with its noise, bounds and confidence."""
        if not self._window:
            return None
        g = self.gates
        f_all = np.array([w[1] for w in self._window])
        th_all = np.array([w[2] for w in self._window])
        f, theta = f_all.mean(axis=0), th_all.mean(axis=0)
        est = estimate_from_thrusts(self.spec, theta, f)  # eq (11)-(14)
        n = len(self._window)
        n_eff = max(1.0, n / g.correlation_samples)
        grav = self.spec.gravity_m_s2
        total = f_all.sum(axis=1)
        mass_sigma = float(np.std(total) / grav / math.sqrt(n_eff)) if n > 1 else math.inf
        moments = np.array([self._moment(fi, ti) for fi, ti in zip(f_all, th_all, strict=True)])
        cog_sigma = (
            float(np.linalg.norm(np.std(moments, axis=0)) / max(f.sum(), 1e-9) / math.sqrt(n_eff))
            if n > 1
            else math.inf
        )
        notes = bounds_notes(self.spec, est, theta, self._bare_mass_kg, g.mass_min_ratio, g.mass_max_ratio)
        valid = not notes
        confident = n >= g.min_samples
        if not confident:
            notes.append(f"{n} of {g.min_samples} samples")
        return WindowEstimate(
            time_s=now_s,
            estimate=est,
            theta_rad=tuple(float(v) for v in theta),
            thrust_n=tuple(float(v) for v in f),
            samples=n,
            mass_sigma_kg=mass_sigma,
            cog_sigma_m=cog_sigma,
            valid=valid,
            confident=confident,
            note="; ".join(notes),
        )
