"""Fits of electrical power against thrust: the paper's law and two checks of it.

- eq (3): ``P = gamma f^1.5`` by least squares in linear space (through the origin):
  ``gamma = sum(P f^1.5) / sum(f^3)``, standard error ``sqrt(s^2 / sum(f^3))`` with
  ``s^2 = SSres / (n - 1)``, 95 % interval from Student's t with ``n - 1`` dof.
- free exponent ``P = a f^b`` (nonlinear least squares, ``scipy.optimize.curve_fit``): how close
  ``b`` comes to 1.5.
- offset ``P = c + gamma f^1.5`` (linear least squares): ``c`` absorbs the ESC's idle draw and any
  current-sensor offset, which bias the through-origin gamma upward at low thrust.

Points below ``min_thrust_n`` are left out of every fit (the idle draw dominates there).
R^2 is ``1 - SSres / SStot`` with SStot about the mean power, for all three models alike.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass

import numpy as np

from bench.errors import CalibrationError

MIN_POINTS = 3


@dataclass(frozen=True)
class ExponentFit:
    """``P = a f^b``."""

    a: float
    b: float
    a_se: float
    b_se: float
    b_ci95: tuple[float, float]
    r2: float


@dataclass(frozen=True)
class OffsetFit:
    """``P = c + gamma f^1.5``."""

    c_w: float
    gamma_w_per_n1_5: float
    c_se: float
    gamma_se: float
    r2: float


@dataclass(frozen=True)
class PowerLawFit:
    """The eq (3) fit with its uncertainty, the points used, and the two comparison fits."""

    gamma_w_per_n1_5: float
    gamma_se: float
    gamma_ci95: tuple[float, float]
    r2: float
    rmse_w: float
    n_points: int
    n_excluded: int
    min_thrust_n: float
    thrust_n: tuple[float, ...]
    power_w: tuple[float, ...]
    residuals_w: tuple[float, ...]
    exponent: ExponentFit | None
    offset: OffsetFit

    def summary(self) -> dict[str, object]:
        """The figures ``bench calibrate --json`` prints."""
        return {
            "gamma": self.gamma_w_per_n1_5,
            "gamma_se": self.gamma_se,
            "gamma_ci95": list(self.gamma_ci95),
            "r2": self.r2,
            "rmse_w": self.rmse_w,
            "n_points": self.n_points,
            "n_excluded": self.n_excluded,
            "min_thrust_n": self.min_thrust_n,
            "exponent_fit": None
            if self.exponent is None
            else {
                "a": self.exponent.a,
                "b": self.exponent.b,
                "b_se": self.exponent.b_se,
                "b_ci95": list(self.exponent.b_ci95),
                "r2": self.exponent.r2,
            },
            "offset_fit": {
                "c": self.offset.c_w,
                "gamma": self.offset.gamma_w_per_n1_5,
                "c_se": self.offset.c_se,
                "gamma_se": self.offset.gamma_se,
                "r2": self.offset.r2,
            },
        }

    def as_dict(self) -> dict[str, object]:
        """Everything, as plain values (for the calibration record)."""
        return asdict(self)


def _r2(p: np.ndarray, residuals: np.ndarray) -> float:
    ss_tot = float(np.sum((p - p.mean()) ** 2))
    return 1.0 - float(np.sum(residuals**2)) / ss_tot if ss_tot > 0 else float("nan")


def _student_t_975(dof: int) -> float:
    """The two-sided 95 % quantile of Student's t with ``dof`` degrees of freedom."""
    from scipy import stats  # here, not at the top: scipy.stats is ~1 s of import for every replay

    return float(stats.t.ppf(0.975, dof))


def _exponent_fit(f: np.ndarray, p: np.ndarray, gamma: float) -> ExponentFit | None:
    from scipy import optimize

    n = f.size
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optimize.OptimizeWarning)
            popt, pcov = optimize.curve_fit(lambda x, a, b: a * np.power(x, b), f, p, p0=(gamma, 1.5), maxfev=10_000)
    except (RuntimeError, ValueError, np.linalg.LinAlgError):
        return None
    a, b = (float(v) for v in popt)
    se = np.sqrt(np.diag(pcov)) if np.all(np.isfinite(pcov)) else np.array([math.nan, math.nan])
    t = _student_t_975(n - 2) if n > 2 else math.nan
    return ExponentFit(
        a, b, float(se[0]), float(se[1]), (b - t * float(se[1]), b + t * float(se[1])), _r2(p, p - a * np.power(f, b))
    )


def _offset_fit(f: np.ndarray, p: np.ndarray) -> OffsetFit:
    n = f.size
    x = np.column_stack([np.ones(n), np.power(f, 1.5)])
    try:
        coef, *_ = np.linalg.lstsq(x, p, rcond=None)
        residuals = p - x @ coef
        dof = n - 2
        s2 = float(np.sum(residuals**2)) / dof if dof > 0 else math.nan
        cov = s2 * np.linalg.inv(x.T @ x)
    except np.linalg.LinAlgError:  # a point so far out that the least squares do not converge
        return OffsetFit(math.nan, math.nan, math.nan, math.nan, math.nan)
    return OffsetFit(
        float(coef[0]),
        float(coef[1]),
        math.sqrt(max(cov[0, 0], 0.0)),
        math.sqrt(max(cov[1, 1], 0.0)),
        _r2(p, residuals),
    )


def fit_power_law(
    thrust_n: np.ndarray | list[float], power_w: np.ndarray | list[float], min_thrust_n: float = 0.0
) -> PowerLawFit:
    """Fit ``P = gamma f^1.5`` (eq 3) and the two checks; ``CalibrationError`` with fewer than 3 points.

    A point so far out that f^1.5 overflows makes the figures NaN, never a warning or an
    exception: the quality gates (:mod:`bench.trials.calibration.quality`) reject such a fit.
    """
    with np.errstate(all="ignore"):
        return _fit_power_law(thrust_n, power_w, min_thrust_n)


def _fit_power_law(
    thrust_n: np.ndarray | list[float], power_w: np.ndarray | list[float], min_thrust_n: float
) -> PowerLawFit:
    f_all = np.asarray(thrust_n, dtype=float)
    p_all = np.asarray(power_w, dtype=float)
    if f_all.shape != p_all.shape:
        raise CalibrationError(f"thrust and power differ in length ({f_all.size} vs {p_all.size})")
    keep = np.isfinite(f_all) & np.isfinite(p_all) & (f_all >= min_thrust_n) & (f_all > 0)
    f, p = f_all[keep], p_all[keep]
    n = int(f.size)
    if n < MIN_POINTS:
        raise CalibrationError(
            f"only {n} point(s) at or above min_thrust_n = {min_thrust_n:g} N "
            f"(of {f_all.size}); a fit needs at least {MIN_POINTS}",
            field="min_thrust_n",
        )
    if float(np.ptp(f)) <= 1e-6 * float(np.max(f)):
        raise CalibrationError(f"all {n} points sit at the same thrust ({f[0]:.4g} N): nothing to fit")
    x = np.power(f, 1.5)
    # with f^1.5 overflowing, sxx is inf and gamma NaN (a fit the quality gates reject), and the
    # comparison fits are skipped: LAPACK would print to the console on an inf
    usable = bool(np.all(np.isfinite(x)))
    sxx = float(np.sum(x * x))  # = sum(f^3)
    gamma = float(np.sum(p * x)) / sxx  # least squares of eq (3) through the origin
    residuals = p - gamma * x
    ss_res = float(np.sum(residuals**2))
    s2 = ss_res / (n - 1)
    se = math.sqrt(s2 / sxx) if s2 / sxx >= 0 else math.nan
    t = _student_t_975(n - 1)
    return PowerLawFit(
        gamma_w_per_n1_5=gamma,
        gamma_se=se,
        gamma_ci95=(gamma - t * se, gamma + t * se),
        r2=_r2(p, residuals),
        rmse_w=math.sqrt(ss_res / n),
        n_points=n,
        n_excluded=int(f_all.size - n),
        min_thrust_n=float(min_thrust_n),
        thrust_n=tuple(float(v) for v in f),
        power_w=tuple(float(v) for v in p),
        residuals_w=tuple(float(v) for v in residuals),
        exponent=_exponent_fit(f, p, gamma) if usable else None,
        offset=_offset_fit(f, p) if usable else OffsetFit(math.nan, math.nan, math.nan, math.nan, math.nan),
    )
