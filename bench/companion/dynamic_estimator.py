"""In-flight estimation of mass, CoG and inertia without a steady hover: the whole rigid-body balance.

:class:`HoverEstimator` needs a still vehicle because eq (11)-(12) drop the accelerations. Here they
are kept (:mod:`bench.model.dynamic_estimation`: eq (11)+ along the vertical, eq (12)+ about the
CoG with J alpha + w x J w), so every sample in the air counts, climbing, rocking or morphing.

Signals. The thrusts a :class:`FlightSample` carries are the commanded ones; they first pass the
motor's first-order lag (``spec.rotor.time_constant_s``) to become the thrusts the rotors make. Then
every signal of the balance (T n_z, T, sum r_i f_i at the measured arms of that sample, the
vertical velocity, the body rates) goes through the same low-pass, two equal first-order stages
H(s) = 1 / (tau s + 1)^2 with tau = 1 / (2 pi f_c), so the signals stay aligned. The accelerations
are the filtered derivatives: for y1' = (x - y1) / tau, y2' = (y1 - y2) / tau the derivative of the
output is y2' = (y1 - y2) / tau = s H(s) x exactly, no differencing of noisy samples.

Window. A sliding window of :attr:`DynamicGates.window_s` of filtered samples, solved by least
squares each :meth:`DynamicEstimator.estimate` (``fit_balance``): one fixed-point step, J and c
taken from the previous estimate's payload (eq 13), then the new estimate (eq 11-1, 13, 14).

Sigma. From the residuals r of each row: sigma_m = std(r_force) / sqrt(sum s^2) * sqrt(n / n_eff)
and sigma_c = |std(r_moment)| / sqrt(sum u^2) / m * sqrt(n / n_eff), n_eff = the window's span over
:attr:`DynamicGates.correlation_s` (the filter makes neighbouring samples alike). ``confident``
needs :attr:`~DynamicGates.min_samples`, :attr:`~DynamicGates.min_span_s` of span and both sigmas
under their limits; ``valid`` the physical bounds of :class:`HoverEstimator`.

Gates. A sample is left out on the ground (not airborne: the feet carry load), with a rotor at 0 or
at full thrust (the command is then not the thrust), with a nonfinite value, without arm angles, or
after a gap in the stream; after any of these the filters restart and the next
:attr:`~DynamicGates.settle_s` are left out too (the filter's memory of the bad stretch).

Steps. A grab or drop makes the balance's innovations (the residual of a new sample against the
window's solution) jump: :attr:`~DynamicGates.step_count` samples in a row beyond
:attr:`~DynamicGates.step_sigmas` x the window's residual std (and a floor) restart the window
from the first of them, after the filter has settled on the new mass.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from bench.companion.estimator import WindowEstimate, bounds_notes
from bench.companion.samples import ArmsSample
from bench.devices.vehicle.flight_sample import FlightSample
from bench.model.control import Mat3, rate_control_torque_n_m
from bench.model.dynamic_estimation import (
    BalanceFit,
    BalanceSamples,
    down_row,
    estimate_from_balance,
    fit_balance,
    mass_at_samples,
    payload_of,
)
from bench.model.estimation import Estimate
from bench.model.geometry import rotor_positions_body_m
from bench.model.mass import drone_only
from bench.model.vehicle import Payload, VehicleSpec


@dataclass(frozen=True)
class DynamicGates:
    """Filter, window, confidence and step bounds of :class:`DynamicEstimator`."""

    #: cutoff of the common low-pass (two first-order stages), Hz
    cutoff_hz: float = 2.0
    #: after a restart of the filters (take-off, a gap, a bad sample) samples are left out this long
    settle_s: float = 0.4
    #: a gap between samples longer than this restarts the filters
    max_gap_s: float = 0.2
    #: a rotor below this fraction of full thrust, or above 1 - it, is saturated
    saturation_fraction: float = 0.01
    window_s: float = 2.0
    #: confident from this many samples spanning this long, with both sigmas below their limits
    min_samples: int = 25
    min_span_s: float = 0.5
    mass_sigma_max_kg: float = 0.06
    cog_sigma_max_m: float = 0.0035
    #: residuals are correlated over about this long: n_eff = span / this
    correlation_s: float = 0.25
    #: a step: this many samples in a row beyond step_sigmas x the residual std and the floor
    step_sigmas: float = 6.0
    step_count: int = 4
    step_force_n: float = 1.0
    step_moment_n_m: float = 0.05
    #: linear vertical drag of the airframe, N per m/s (0: neglected, as eq 11 does)
    drag_n_s_m: float = 0.0
    #: physical bounds (multiples of the bare vehicle's mass), as :class:`~.estimator.Gates`
    mass_min_ratio: float = 0.5
    mass_max_ratio: float = 2.5


class _Row(NamedTuple):
    """One filtered sample of the window."""

    time_s: float
    thrust_n: float
    vertical_thrust_n: float
    moment_n_m: tuple[float, float]
    acc_down_m_s2: float
    vel_down_m_s: float
    down_row: tuple[float, float, float]
    rates: tuple[float, float, float]
    ang_acc: tuple[float, float, float]
    theta_rad: tuple[float, ...]


class _RowMasses(NamedTuple):
    """Eq (13) at one row's arms with the prior payload, as floats."""

    cog_body_m: tuple[float, float, float]
    inertia_kg_m2: Mat3
    #: m c_d(theta) x and y of the drone alone, times the whole vehicle's mass, kg m
    own_moment_kg_m: tuple[float, float]


class _LowPass2:
    """Two equal first-order stages over a vector; :meth:`rate` is the output's exact derivative.

    Plain floats (50 samples a second of eight signals: numpy's per-call cost is most of the work).
    """

    def __init__(self, tau_s: float, x: list[float]) -> None:
        self.tau_s = tau_s
        self.y1 = list(x)
        self.y2 = list(x)

    def update(self, x: list[float], dt_s: float) -> list[float]:
        k = 1.0 - math.exp(-dt_s / self.tau_s)
        y1 = self.y1 = [a + (b - a) * k for a, b in zip(self.y1, x, strict=True)]
        self.y2 = [a + (b - a) * k for a, b in zip(self.y2, y1, strict=True)]
        return self.y2

    def rate(self) -> list[float]:
        tau = self.tau_s
        return [(a - b) / tau for a, b in zip(self.y1, self.y2, strict=True)]


def _finite(sample: FlightSample) -> bool:
    values = (
        sample.time_s,
        *sample.rotor_thrust_n,
        sample.roll_rad,
        sample.pitch_rad,
        *sample.rates_body_rad_s,
        *sample.vel_ned_m_s,
    )
    return all(math.isfinite(v) for v in values)


class DynamicEstimator:
    """Feeds on samples in flight; :meth:`estimate` gives the window's estimate (None while empty).

    The same interface as :class:`~bench.companion.estimator.HoverEstimator`.
    """

    def __init__(self, spec: VehicleSpec, gates: DynamicGates = DynamicGates()) -> None:
        self.spec = spec
        self.gates = gates
        self._bare_mass_kg = float(drone_only(spec, np.zeros(4)).mass_kg)
        self._reach_m = spec.body.width_m / 2.0 + spec.arm.length_m
        self._window: deque[_Row] = deque()
        self._arms: ArmsSample | None = None
        # filter state: None until the first good sample after a restart
        self._filter: _LowPass2 | None = None
        self._motor_n: list[float] | None = None
        self._rotors_key: tuple[float, ...] | None = None
        self._rotors: tuple[tuple[float, ...], tuple[float, ...]] = ((), ())
        # eq (13) at one row's arms with the prior (the innovations'), kept while both stay the same
        self._masses_key: tuple[tuple[float, ...], Payload | None] | None = None
        self._masses: _RowMasses | None = None
        # the residual scales of the current fit (the innovations' yardstick)
        self._fit_std: tuple[float, float] = (0.0, 0.0)
        self._last_t: float | None = None
        self._clean_since_s = -math.inf
        # the latest solution: J and c of the next fixed-point step, and the innovations' scale
        self._prior: Payload | None = None
        self._fit: BalanceFit | None = None
        self._fit_theta: np.ndarray | None = None
        self._outliers: list[float] = []
        #: how many times a step restarted the window, and how many samples were ever taken
        self.restarts = 0
        self.accepted = 0
        #: why the last sample was left out ("" if it was taken)
        self.last_rejection = ""

    # --- inputs --------------------------------------------------------------------------------
    def on_arms(self, sample: ArmsSample) -> None:
        """The measured arm angles (moving or not: the rotor positions follow them)."""
        self._arms = sample

    def on_flight(self, sample: FlightSample) -> bool:
        """Filter the sample and take it into the window if it passes the gates (True)."""
        reason = self._bad(sample)
        if reason:
            self._restart_filters()
            self.last_rejection = reason
            return False
        assert self._arms is not None  # _bad checked it
        t = sample.time_s
        if self._last_t is not None and not 0.0 < t - self._last_t <= self.gates.max_gap_s:
            self._restart_filters()
        row = self._filtered(sample, tuple(float(v) for v in self._arms.theta_meas_rad))
        if t - self._clean_since_s < self.gates.settle_s:
            self.last_rejection = "filters settling"
            return False
        self.last_rejection = ""
        self._window.append(row)
        self.accepted += 1
        while self._window and self._window[0].time_s < t - self.gates.window_s:
            self._window.popleft()
        self._check_step(row)
        return True

    def reset(self) -> None:
        """Forget the window (the filters and the prior for J and c stay)."""
        self._window.clear()
        self._fit = None
        self._outliers.clear()

    # --- gates and filters -----------------------------------------------------------------------
    def _bad(self, s: FlightSample) -> str:
        if not _finite(s):
            return "nonfinite value"
        if not s.airborne:
            return "not in the air"
        if self._arms is None:
            return "no arm angles"
        if not all(math.isfinite(v) for v in self._arms.theta_meas_rad):
            return "nonfinite arm angle"
        fmax = self.spec.rotor.max_thrust_n
        lo, hi = self.gates.saturation_fraction * fmax, (1.0 - self.gates.saturation_fraction) * fmax
        if not all(lo < f < hi for f in s.rotor_thrust_n):
            return "rotor saturated"
        return ""

    def _restart_filters(self) -> None:
        self._filter = None
        self._motor_n = None
        self._last_t = None
        self._outliers.clear()

    def _rotors_xy(self, theta: tuple[float, ...]) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Eq (1) at ``theta``: the rotors' x and y (m), kept while the arms stay where they are."""
        if self._rotors_key != theta:
            r = rotor_positions_body_m(np.asarray(theta), self.spec.body.width_m, self.spec.arm.length_m)
            self._rotors_key, self._rotors = theta, (tuple(r[:, 0].tolist()), tuple(r[:, 1].tolist()))
        return self._rotors

    def _filtered(self, s: FlightSample, theta: tuple[float, ...]) -> _Row:
        t = s.time_s
        f_cmd = [float(v) for v in s.rotor_thrust_n]
        dt = 0.0 if self._last_t is None else t - self._last_t
        if self._motor_n is None:
            self._motor_n = f_cmd
        else:
            lag_s = self.spec.rotor.time_constant_s
            k = 1.0 - math.exp(-dt / lag_s) if lag_s > 0 else 1.0
            self._motor_n = [m + (c - m) * k for m, c in zip(self._motor_n, f_cmd, strict=True)]
        f0, f1, f2, f3 = self._motor_n
        (x0, x1, x2, x3), (y0, y1, y2, y3) = self._rotors_xy(theta)  # eq (1)
        n = down_row(s.roll_rad, s.pitch_rad)
        n0, n1, n2 = float(n[0]), float(n[1]), float(n[2])
        total = ((f0 + f1) + f2) + f3
        # the sums in the order numpy's f @ r takes them (pairwise), so the numbers stay the same
        mx = (f0 * x0 + f2 * x2) + (f1 * x1 + f3 * x3)
        my = (f0 * y0 + f2 * y2) + (f1 * y1 + f3 * y3)
        w = s.rates_body_rad_s
        x = [total * n2, total, mx, my, float(s.vel_ned_m_s[2]), float(w[0]), float(w[1]), float(w[2])]
        if self._filter is None:
            self._filter = _LowPass2(1.0 / (2.0 * math.pi * self.gates.cutoff_hz), x)
            self._clean_since_s = t
            y = self._filter.y2
        else:
            y = self._filter.update(x, dt)
        rate = self._filter.rate()
        self._last_t = t
        return _Row(
            time_s=t,
            thrust_n=y[1],
            vertical_thrust_n=y[0],
            moment_n_m=(y[2], y[3]),
            acc_down_m_s2=rate[4],
            vel_down_m_s=y[4],
            down_row=(n0, n1, n2),
            rates=(y[5], y[6], y[7]),
            ang_acc=(rate[5], rate[6], rate[7]),
            theta_rad=theta,
        )

    # --- the balance -----------------------------------------------------------------------------
    def _samples(self, rows: list[_Row] | deque[_Row]) -> BalanceSamples:
        return BalanceSamples(
            thrust_n=np.array([w.thrust_n for w in rows]),
            vertical_thrust_n=np.array([w.vertical_thrust_n for w in rows]),
            thrust_moment_n_m=np.array([w.moment_n_m for w in rows]),
            acc_down_m_s2=np.array([w.acc_down_m_s2 for w in rows]),
            vel_down_m_s=np.array([w.vel_down_m_s for w in rows]),
            down_row=np.array([w.down_row for w in rows]),
            rates_body_rad_s=np.array([w.rates for w in rows]),
            ang_acc_body_rad_s2=np.array([w.ang_acc for w in rows]),
            theta_rad=np.array([w.theta_rad for w in rows]),
        )

    def _solve(self) -> BalanceFit:
        fit = fit_balance(self.spec, self._samples(self._window), self._prior, self.gates.drag_n_s_m)
        self._fit = fit
        self._fit_std = (
            float(np.std(fit.force_residual_n)),
            float(np.linalg.norm(np.std(fit.moment_residual_n_m, axis=0))),
        )
        return fit

    def _row_masses(self, row: _Row) -> _RowMasses:
        """Eq (13) at ``row``'s arms with the prior: computed again only when either changed."""
        key = (row.theta_rad, self._prior)
        if self._masses is None or self._masses_key != key:
            mp, drone = mass_at_samples(self.spec, np.array([row.theta_rad]), self._prior)
            c = mp.cog_body_m[0].tolist()
            j = mp.inertia_body_kg_m2[0].tolist()
            own = float(self.spec.total_mass_kg)
            d = drone.cog_body_m[0].tolist()
            self._masses_key = key
            (j00, j01, j02), (j10, j11, j12), (j20, j21, j22) = j
            inertia = ((j00, j01, j02), (j10, j11, j12), (j20, j21, j22))
            self._masses = _RowMasses((c[0], c[1], c[2]), inertia, (own * d[0], own * d[1]))
        return self._masses

    def _innovation(self, row: _Row, fit: BalanceFit) -> tuple[float, float]:
        """|force residual| (N) and |moment residual| (N m) of one new row at the window's solution.

        The rows of :func:`~bench.model.dynamic_estimation.balance_residuals` for one sample, written
        out in floats (50 times a second): only compared with the step thresholds.
        """
        ms = self._row_masses(row)
        cx, cy, cz = ms.cog_body_m
        wx, wy, wz = row.rates
        ax, ay, az = row.ang_acc
        # a_cog - a_o in the body: alpha x c + w x (w x c)
        vx, vy, vz = wy * cz - wz * cy, wz * cx - wx * cz, wx * cy - wy * cx
        rx = ay * cz - az * cy + wy * vz - wz * vy
        ry = az * cx - ax * cz + wz * vx - wx * vz
        rz = ax * cy - ay * cx + wx * vy - wy * vx
        n0, n1, n2 = row.down_row
        s = self.spec.gravity_m_s2 - row.acc_down_m_s2 - (n0 * rx + n1 * ry + n2 * rz)
        y = row.vertical_thrust_n - self.gates.drag_n_s_m * row.vel_down_m_s
        tx, ty, _tz = rate_control_torque_n_m(ms.inertia_kg_m2, row.rates, row.ang_acc)  # J alpha + w x J w
        m = fit.mass_kg
        sx, sy = float(fit.first_moment_kg_m[0]), float(fit.first_moment_kg_m[1])
        u = row.thrust_n / m
        ox, oy = ms.own_moment_kg_m
        bx = row.moment_n_m[0] - ty - ox * row.thrust_n / m - u * sx
        by = row.moment_n_m[1] + tx - oy * row.thrust_n / m - u * sy
        return abs(y - m * s), math.hypot(bx, by)

    def _check_step(self, row: _Row) -> None:
        """A run of innovations far beyond the residual noise: a grab or a drop; restart."""
        g = self.gates
        fit = self._fit
        if fit is None or len(fit.force_residual_n) < g.min_samples:
            if len(self._window) >= g.min_samples:
                self._solve()
            return
        e_force, e_moment = self._innovation(row, fit)
        f_std, m_std = self._fit_std
        big_force = e_force > max(g.step_sigmas * f_std, g.step_force_n)
        big_moment = e_moment > max(g.step_sigmas * m_std, g.step_moment_n_m)
        if big_force or big_moment:
            self._outliers.append(row.time_s)
        else:
            self._outliers.clear()
        if len(self._outliers) >= g.step_count:
            onset = self._outliers[0]
            self.restarts += 1
            self._window.clear()
            self._fit = None
            self._outliers.clear()
            self._clean_since_s = onset  # the filters carry the old mass for settle_s
            return
        if len(self._window) % 5 == 0:
            self._solve()

    # --- output --------------------------------------------------------------------------------
    @property
    def samples(self) -> int:
        return len(self._window)

    def estimate(self, now_s: float) -> WindowEstimate | None:
        """Eq (11)+ - (14) on the window, with its sigmas, bounds and confidence."""
        if len(self._window) < 2:
            return None
        g = self.gates
        fit = self._solve()
        theta = np.asarray(self._window[-1].theta_rad)
        est = estimate_from_balance(self.spec, theta, fit.mass_kg, fit.first_moment_kg_m)  # eq (11-1)-(14)
        self._prior = self._bounded_payload(est)  # the next step's J and c (eq 13)
        n = len(self._window)
        span = self._window[-1].time_s - self._window[0].time_s
        inflate = math.sqrt(n / max(1.0, min(float(n), span / g.correlation_s)))
        mass_sigma = float(np.std(fit.force_residual_n)) / math.sqrt(fit.force_info) * inflate
        m_std = float(np.linalg.norm(np.std(fit.moment_residual_n_m, axis=0)))
        cog_sigma = m_std / math.sqrt(fit.moment_info) / fit.mass_kg * inflate
        notes: list[str] = []
        valid = self._valid(est, theta, notes)
        confident = n >= g.min_samples and span >= g.min_span_s
        if not confident:
            notes.append(f"{n} samples over {span:.2f} s (need {g.min_samples} over {g.min_span_s:g} s)")
        if mass_sigma > g.mass_sigma_max_kg or cog_sigma > g.cog_sigma_max_m:
            confident = False
            notes.append(f"sigma {mass_sigma * 1000:.0f} g / {cog_sigma * 1000:.1f} mm above the limits")
        f_mean = np.array([w.thrust_n for w in self._window]).mean() / 4.0
        return WindowEstimate(
            time_s=now_s,
            estimate=est,
            theta_rad=tuple(float(v) for v in theta),
            thrust_n=(float(f_mean),) * 4,
            samples=n,
            mass_sigma_kg=mass_sigma,
            cog_sigma_m=cog_sigma,
            valid=valid,
            confident=confident,
            note="; ".join(notes),
        )

    def _valid(self, est: Estimate, theta: np.ndarray, notes: list[str]) -> bool:
        g = self.gates
        out = bounds_notes(self.spec, est, theta, self._bare_mass_kg, g.mass_min_ratio, g.mass_max_ratio)
        notes.extend(out)
        return not out

    def _bounded_payload(self, est: Estimate) -> Payload | None:
        """The estimate's payload for the next J and c, None when it is not physical."""
        p = payload_of(est)
        if p is None or est.mass_kg > self.gates.mass_max_ratio * self._bare_mass_kg:
            return None
        if math.hypot(*p.pos_body_m) > self._reach_m:
            return None
        return p
