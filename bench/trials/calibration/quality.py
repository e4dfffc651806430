"""Quality gates a rotor calibration must pass before it may become the one the model uses.

A fit that becomes current sets gamma for every morphology, power and flight time the bench
reports, so one mistyped cell must not get there (a thrust of 5e5 gf in a CSV gave
gamma = 0.0006 W/N^1.5 and 395-minute flights). :func:`judge` applies the gates of
:class:`QualityGates` to a fit; a fit that fails any is stored as *rejected* (never current) and
``bench calibrate`` exits with status 2 naming every failed gate. The thresholds and why
(``calibrations/rotor/README.md`` repeats them):

* ``min_points`` = 5 plateaus in the fit: a line through the origin is fixed by one point, so
  five leave four to show whether P really goes as f^1.5 (the default sweeps give 8 to 16);
* ``min_r2`` = 0.99: eq (3) explains 0.9999 of the variance of a clean sweep on the simulated
  stand and of the sample logs; 0.99 allows ten times their scatter and still refuses any fit
  with a gross error in it;
* ``max_rmse_rel`` = 0.05: the RMS residual at most 5 % of the mean power (clean runs: < 1 %);
* gamma within ``gamma_range_w_per_n1_5``: from momentum theory's ideal rotor,
  1/sqrt(2 rho S) of the vehicle's prop (4.05 W/N^1.5 for the 7-inch prop; no real rotor draws
  less), to ten times that (an overall figure of merit times motor and ESC efficiency of 0.1;
  the paper's 8.9 is 2.2 times the ideal);
* no outliers: a point is an outlier when, with it left out, the offset fit P = c + gamma f^1.5
  of the others misses it by more than ``outlier_sigma`` times their own RMS residual and by
  more than ``outlier_rel`` of its power (and by 1 W). Points are taken out worst first, one at
  a time, so a second bad point cannot hide behind the first. ``--drop-outliers`` leaves them
  out of the fit (named in the record); without it their presence rejects the fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from bench.model.rotor import ideal_gamma
from bench.model.vehicle import VehicleSpec
from bench.vehicles import load_vehicle

if TYPE_CHECKING:  # the store imports this module at start-up: keep scipy and protobuf out of it
    from bench.trials.calibration.fit import PowerLawFit
    from bench.trials.calibration.plateau import Plateau

#: the highest gamma accepted, in multiples of the ideal rotor's
GAMMA_MAX_PER_IDEAL = 10.0


def plausible_gamma_range(spec: VehicleSpec | None = None) -> tuple[float, float]:
    """gamma (W/N^1.5) a real rotor of ``spec`` (default: the reference vehicle) can have:
    from momentum theory's ideal, 1/sqrt(2 rho S), to ``GAMMA_MAX_PER_IDEAL`` times that."""
    rotor = (spec or load_vehicle()).rotor
    ideal = ideal_gamma(rotor.air_density_kg_m3, rotor.disk_area_m2)
    return ideal, GAMMA_MAX_PER_IDEAL * ideal


@dataclass(frozen=True)
class QualityGates:
    """The thresholds of the gates (see the module docstring for why each has its value)."""

    gamma_range_w_per_n1_5: tuple[float, float]
    min_points: int = 5
    min_r2: float = 0.99
    max_rmse_rel: float = 0.05
    outlier_sigma: float = 5.0
    outlier_rel: float = 0.05
    outlier_abs_w: float = 1.0

    @classmethod
    def for_vehicle(cls, spec: VehicleSpec | None = None) -> QualityGates:
        """The gates for the vehicle's rotor (default: the reference vehicle's)."""
        return cls(plausible_gamma_range(spec))


@dataclass(frozen=True)
class Outlier:
    """A plateau the others disagree with."""

    plateau: Plateau
    predicted_w: float  # what the fit of the others gives at its thrust

    def describe(self) -> str:
        p = self.plateau
        level = f"{p.throttle_us:.0f} us: " if math.isfinite(p.throttle_us) else ""
        why = f"the others give {self.predicted_w:.4g} W" if math.isfinite(self.predicted_w) else "not usable in eq (3)"
        return f"plateau {p.step_index} ({level}{p.thrust_n_mean:.4g} N, {p.electrical_power_w_mean:.4g} W; {why})"


def _offset_fit(f: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, float] | None:
    """(c, gamma) of P = c + gamma f^1.5 and the RMS residual (n - 2 dof), or None if it cannot be fitted."""
    x = np.column_stack([np.ones(f.size), f * np.sqrt(f)])
    if f.size < 3 or not np.all(np.isfinite(x)):
        return None
    try:
        coef, *_ = np.linalg.lstsq(x, p, rcond=None)
    except np.linalg.LinAlgError:
        return None
    residuals = p - x @ coef
    return coef, math.sqrt(float(residuals @ residuals) / (f.size - 2)) if f.size > 2 else math.inf


def find_outliers(plateaus: list[Plateau], gates: QualityGates) -> list[Outlier]:
    """The plateaus (thrust > 0) that disagree with the others, worst first (see the module docstring).

    A plateau whose thrust or power is not a finite number usable in eq (3) (f^1.5 overflows) is
    an outlier outright.
    """
    with np.errstate(all="ignore"):
        f = np.array([pl.thrust_n_mean for pl in plateaus], dtype=float)
        p = np.array([pl.electrical_power_w_mean for pl in plateaus], dtype=float)
        usable = np.isfinite(f * np.sqrt(np.abs(f))) & np.isfinite(p)
        out = [Outlier(pl, math.nan) for pl, ok in zip(plateaus, usable, strict=True) if not ok]
        keep = [i for i in range(len(plateaus)) if usable[i]]
        while len(keep) >= 4 and len(out) < len(plateaus) // 3 + 1:
            worst: tuple[float, int, float] | None = None  # (miss / allowed, index, predicted)
            for i in keep:
                rest = [j for j in keep if j != i]
                fitted = _offset_fit(f[rest], p[rest])
                if fitted is None:
                    continue
                (c, gamma), rms = fitted
                predicted = float(c + gamma * f[i] * math.sqrt(max(f[i], 0.0)))
                allowed = max(gates.outlier_sigma * rms, gates.outlier_rel * abs(predicted), gates.outlier_abs_w)
                ratio = abs(p[i] - predicted) / allowed
                if ratio > 1.0 and (worst is None or ratio > worst[0]):
                    worst = (ratio, i, predicted)
            if worst is None:
                break
            out.append(Outlier(plateaus[worst[1]], worst[2]))
            keep.remove(worst[1])
    return out


def judge(fit: PowerLawFit, gates: QualityGates, outliers_kept: list[Outlier]) -> list[str]:
    """Every gate ``fit`` fails, as short reasons (empty: it passes)."""
    reasons = []
    if fit.n_points < gates.min_points:
        reasons.append(f"only {fit.n_points} plateaus in the fit (at least {gates.min_points})")
    if not fit.r2 >= gates.min_r2:  # also NaN
        reasons.append(f"R^2 = {fit.r2:.4g} (at least {gates.min_r2:g})")
    mean_power = float(np.mean(fit.power_w)) if fit.power_w else math.nan
    if not fit.rmse_w <= gates.max_rmse_rel * mean_power:
        reasons.append(
            f"RMS residual {fit.rmse_w:.4g} W is {fit.rmse_w / mean_power:.1%} of the mean power "
            f"(at most {gates.max_rmse_rel:.0%})"
            if mean_power > 0 and math.isfinite(fit.rmse_w)
            else f"RMS residual {fit.rmse_w:.4g} W"
        )
    lo, hi = gates.gamma_range_w_per_n1_5
    if not lo <= fit.gamma_w_per_n1_5 <= hi:
        reasons.append(f"gamma = {fit.gamma_w_per_n1_5:.4g} W/N^1.5 outside the plausible {lo:.3g}..{hi:.3g}")
    if outliers_kept:
        reasons.append(
            f"{len(outliers_kept)} outlier{'s' if len(outliers_kept) > 1 else ''}: "
            + ", ".join(o.describe() for o in outliers_kept)
            + " (--drop-outliers leaves them out)"
        )
    return reasons
