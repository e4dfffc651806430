"""The calibration figure: power against thrust with the three fits, and the residuals (PNG, Agg)."""

from __future__ import annotations

from collections.abc import Collection, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from bench.trials.calibration.fit import PowerLawFit
from bench.trials.calibration.plateau import Plateau

PAPER_GAMMA = 8.9  # eq (23)


def plot_calibration(
    fit: PowerLawFit, plateaus: list[Plateau], path: str | Path, title: str = "", outliers: Collection[Plateau] = ()
) -> Path:
    """Write the figure to ``path``; points left out of the fit are drawn hollow, ``outliers`` as red
    crosses. Points too far out to draw (f^1.5 overflows) are left off the figure."""
    with np.errstate(all="ignore"):
        drawable = [p for p in plateaus if np.isfinite(np.float64(p.thrust_n_mean) ** 1.5 * p.electrical_power_w_mean)]
        return _plot(fit, drawable, Path(path), title, {id(p) for p in outliers})


def _plot(fit: PowerLawFit, plateaus: list[Plateau], path: Path, title: str, outlier_ids: set[int]) -> Path:
    fig, (ax, ax_res) = plt.subplots(2, 1, figsize=(7.5, 7.0), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    f_all = np.array([p.thrust_n_mean for p in plateaus])
    p_all = np.array([p.electrical_power_w_mean for p in plateaus])
    f_err = np.array([p.thrust_n_std if np.isfinite(p.thrust_n_std) else 0.0 for p in plateaus])
    p_err = np.array([p.electrical_power_w_std if np.isfinite(p.electrical_power_w_std) else 0.0 for p in plateaus])
    odd = np.array([id(p) in outlier_ids for p in plateaus], dtype=bool)
    used = np.array([p.steady and p.thrust_n_mean >= fit.min_thrust_n for p in plateaus], dtype=bool) & ~odd
    ax.errorbar(
        f_all[used],
        p_all[used],
        xerr=f_err[used],
        yerr=p_err[used],
        fmt="o",
        color="C0",
        ms=5,
        label=f"plateaus used ({used.sum()})",
    )
    if odd.any():
        ax.plot(f_all[odd], p_all[odd], "x", color="red", ms=9, mew=2, label=f"outliers ({odd.sum()})")
    rest = ~used & ~odd
    if rest.any():
        ax.errorbar(
            f_all[rest],
            p_all[rest],
            xerr=f_err[rest],
            yerr=p_err[rest],
            fmt="o",
            mfc="none",
            color="0.5",
            ms=5,
            label=f"left out ({rest.sum()}: < {fit.min_thrust_n:g} N or unsteady)",
        )
    f = np.linspace(0.0, max(float(np.nanmax(f_all)) if f_all.size else 1.0, 1e-3) * 1.05, 200)
    g = fit.gamma_w_per_n1_5
    lo, hi = fit.gamma_ci95
    ax.plot(f, g * f**1.5, color="C1", lw=2, label=f"P = {g:.3f} f^1.5 (95 % CI {lo:.3f}..{hi:.3f}), R² {fit.r2:.5f}")
    if fit.exponent is not None:
        e = fit.exponent
        ax.plot(f, e.a * f**e.b, "--", color="C2", label=f"P = {e.a:.3f} f^{e.b:.3f} (free exponent)")
    o = fit.offset
    ax.plot(
        f,
        o.c_w + o.gamma_w_per_n1_5 * f**1.5,
        ":",
        color="C3",
        lw=2,
        label=f"P = {o.c_w:.2f} + {o.gamma_w_per_n1_5:.3f} f^1.5 (offset)",
    )
    ax.plot(f, PAPER_GAMMA * f**1.5, color="0.6", lw=1, label="paper, eq (23): P = 8.9 f^1.5")
    ax.set_ylabel("electrical power P (W)")
    ax.set_title(title or "Rotor power vs thrust, eq (3)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    ax_res.axhline(0.0, color="0.5", lw=1)
    ax_res.plot(*_finite(fit.thrust_n, fit.residuals_w), "o", color="C1", ms=4)
    ax_res.set_xlabel("thrust f (N)")
    ax_res.set_ylabel("residual (W)")
    ax_res.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _finite(x: Sequence[float], y: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """The pairs of ``x`` and ``y`` where both are finite."""
    xa, ya = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.isfinite(xa) & np.isfinite(ya)
    return xa[ok], ya[ok]
