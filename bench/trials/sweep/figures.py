"""The sweep's figures (PNG, Agg): the paper's three hover figures and the grasp figure.

* ``flight_time.png``: flight time against the payload offset, one panel per direction, one line
  per variant (mean over the seeds, the seeds' range as bars), with the model's X and optimum;
* ``thrust_per_rotor.png``: the four mean rotor thrusts against the offset, a panel per variant
  and direction, with the equal-thrust share W/4;
* ``position_error.png``: the RMS 3-D position error in the hold against the offset, per variant;
* ``grasp.png``: the companion's mass estimate against the truth, and the arm angles, over the
  grasp flight.

A crashed run has no hold: it is drawn as an x at the bottom of its panel.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import FuncFormatter

from bench.model.vehicle import Payload
from bench.trials.sweep.analysis import expected
from bench.trials.sweep.grid import CENTRE, DIRECTIONS, HoverGrid
from bench.vehicles import load_vehicle

COLOURS = {"fixed": "C0", "morphing-conventional": "C1", "morphing": "C2", "morphing-at-x": "C3"}
LABELS = {
    "fixed": "fixed X (conventional)",
    "morphing-conventional": "morphing frame, conventional controller (arms morphed)",
    "morphing-at-x": "morphing frame held at X, conventional",
    "morphing": "morphing, adaptive (the paper's method)",
}
Row = dict[str, Any]


def _colour(variant: str) -> str:
    return COLOURS.get(variant, "C7")


def _curve(rows: Sequence[Row], variant: str, direction: str) -> tuple[list[float], list[Row]]:
    """Distances (cm) with the rows of ``variant`` there: the centre, then ``direction``."""
    picked = [r for r in rows if r["variant"] == variant and r["direction"] in (CENTRE, direction)]
    distances = sorted({float(r["distance_m"]) for r in picked})
    return [100 * d for d in distances], picked


def _at(rows: Sequence[Row], x_cm: float) -> list[Row]:
    return [r for r in rows if abs(100 * float(r["distance_m"]) - x_cm) < 1e-9]


def _held(rows: Sequence[Row], column: str, scale: float) -> dict[int, float]:
    """``column`` (times ``scale``) of the runs that held, by seed."""
    return {int(r["seed"]): scale * float(r[column]) for r in rows if r["outcome"] == "ok" and r[column] is not None}


def _stats(
    rows: Sequence[Row], variant: str, direction: str, column: str, scale: float = 1.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[float]]:
    """(offset cm, mean, min, max) of ``column`` over the seeds of the runs that held; the crashed offsets."""
    xs, picked = _curve(rows, variant, direction)
    mean, lo, hi, crashed = [], [], [], []
    for x in xs:
        at = _at(picked, x)
        values = list(_held(at, column, scale).values())
        if any(r["outcome"] == "crashed" for r in at):
            crashed.append(x)
        mean.append(float(np.mean(values)) if values else np.nan)
        lo.append(min(values) if values else np.nan)
        hi.append(max(values) if values else np.nan)
    return np.array(xs), np.array(mean), np.array(lo), np.array(hi), crashed


def _paired(
    rows: Sequence[Row], variant: str, reference: str, direction: str, column: str, scale: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(offset cm, mean, min, max) over the seeds of ``variant`` minus ``reference`` on the same seed."""
    xs, picked = _curve(rows, variant, direction)
    _, ref = _curve(rows, reference, direction)
    x_out, mean, lo, hi = [], [], [], []
    for x in xs:
        a, b = _held(_at(picked, x), column, scale), _held(_at(ref, x), column, scale)
        diffs = [a[k] - b[k] for k in sorted(set(a) & set(b))]
        if diffs:
            x_out.append(x)
            mean.append(float(np.mean(diffs)))
            lo.append(min(diffs))
            hi.append(max(diffs))
    return np.array(x_out), np.array(mean), np.array(lo), np.array(hi)


def _errorbar(ax: Any, x: Any, mean: Any, lo: Any, hi: Any, variant_name: str, label: str) -> None:
    """Means with their range over the seeds, in the variant's colour."""
    ax.errorbar(
        x, mean, yerr=[mean - lo, hi - mean], fmt="o-", ms=4, capsize=2, color=_colour(variant_name), label=label
    )


def _per_variant(
    ax: Any, rows: Sequence[Row], variants: Sequence[str], direction: str, column: str, scale: float = 1.0
) -> None:
    for k, v in enumerate(variants):
        x, mean, lo, hi, crashed = _stats(rows, v, direction, column, scale)
        dx = (k - (len(variants) - 1) / 2) * 0.25  # side by side, so equal curves stay visible
        _errorbar(ax, x + dx, mean, lo, hi, v, LABELS.get(v, v))
        if crashed:
            ax.plot(
                np.array(crashed) + dx,
                [0.02] * len(crashed),
                "x",
                ms=8,
                mew=2,
                color=_colour(v),
                transform=ax.get_xaxis_transform(),
            )


def _directions(rows: Sequence[Row], grid: HoverGrid) -> list[str]:
    return [d for d in grid.directions if any(r["direction"] == d for r in rows)] or [CENTRE]


def plot_flight_time(rows: Sequence[Row], grid: HoverGrid, path: Path) -> Path:
    spec = load_vehicle()
    directions = _directions(rows, grid)
    fig, axes = plt.subplots(1, len(directions), figsize=(4.6 * len(directions), 4.2), sharey=True, squeeze=False)
    for ax, direction in zip(axes[0], directions, strict=True):
        _per_variant(ax, rows, grid.variants, direction, "flight_time_min")
        ux, uy = DIRECTIONS.get(direction, (0.0, 0.0))
        d = np.array(sorted({0.0, *grid.distances_m}))
        model = [expected(spec, Payload(grid.hover.payload_mass_kg, (ux * v, uy * v))) for v in d]
        ax.plot(100 * d, [m.flight_time_x_min for m in model], ":", color="0.4", lw=1.5, label="model: X")
        ax.plot(100 * d, [m.flight_time_opt_min for m in model], "--", color="0.4", lw=1.5, label="model: optimum")
        ax.set_title(f"{grid.hover.payload_mass_kg:g} kg payload along {direction}")
        ax.set_xlabel("payload offset (cm)")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("hover flight time (min)")
    axes[0][-1].legend(fontsize=7, loc="lower left")
    return _save(fig, path)


def plot_thrust(rows: Sequence[Row], grid: HoverGrid, path: Path) -> Path:
    spec = load_vehicle()
    directions = _directions(rows, grid)
    variants = list(grid.variants)
    fig, axes = plt.subplots(
        len(variants),
        len(directions),
        figsize=(4.2 * len(directions), 3.0 * len(variants)),
        sharex=True,
        sharey=True,
        squeeze=False,
    )
    share_n = (spec.total_mass_kg + grid.hover.payload_mass_kg) * spec.gravity_m_s2 / 4
    for i, v in enumerate(variants):
        for j, direction in enumerate(directions):
            ax = axes[i][j]
            for rotor, (line, marker) in enumerate(zip(("-", "--", "-.", ":"), "os^D", strict=True), start=1):
                x, mean, lo, hi, crashed = _stats(rows, v, direction, f"thrust_{rotor}_n")
                ax.errorbar(
                    x,
                    mean,
                    yerr=[mean - lo, hi - mean],
                    ls=line,
                    marker=marker,
                    ms=4,
                    mfc="none",
                    capsize=2,
                    label=f"rotor {rotor}",
                )
                if crashed:
                    ax.plot(crashed, [0.02] * len(crashed), "x", color="k", transform=ax.get_xaxis_transform())
            ax.axhline(share_n, color="0.5", lw=1, ls="--", label="W/4")
            ax.set_title(f"{v}, {direction}", fontsize=9)
            ax.grid(alpha=0.3)
            if i == len(variants) - 1:
                ax.set_xlabel("payload offset (cm)")
            if j == 0:
                ax.set_ylabel("mean thrust (N)")
    axes[0][-1].legend(fontsize=7, loc="upper left")
    return _save(fig, path)


def _has_positive(ax: Any) -> bool:
    """Whether any line drawn on ``ax`` has a finite value above zero (a log axis needs one)."""
    for line in ax.get_lines():
        y = np.asarray(line.get_ydata(), dtype=float)
        if np.any(np.isfinite(y) & (y > 0)) and line.get_transform() is ax.transData:
            return True
    return False


#: tick labels as plain numbers (2, 10, 20), not matplotlib's 2 x 10^1 on a log axis
PLAIN = FuncFormatter(lambda value, _pos: f"{value:g}")
#: the position-error differences are drawn linear within this many mm of zero, logarithmic beyond
DIFF_LINEAR_MM = 0.5


def plot_position_error(rows: Sequence[Row], grid: HoverGrid, path: Path) -> Path:
    directions = _directions(rows, grid)
    fig, axes = plt.subplots(
        2,
        len(directions),
        figsize=(4.6 * len(directions), 8.2),
        sharex=True,
        squeeze=False,
        gridspec_kw={"height_ratios": [3, 2]},
    )
    reference = "morphing" if "morphing" in grid.variants else grid.variants[0]
    for j, direction in enumerate(directions):
        ax, ax_d = axes[0][j], axes[1][j]
        _per_variant(ax, rows, grid.variants, direction, "pos_err_rms_3d_m", scale=100.0)
        ax.set_title(f"hold error, payload along {direction}")
        ax.grid(alpha=0.3)
        for k, v in enumerate(grid.variants):
            if v == reference:
                continue
            x, mean, lo, hi = _paired(rows, v, reference, direction, "pos_err_rms_3d_m", 1000.0)
            dx = (k - (len(grid.variants) - 1) / 2) * 0.25
            _errorbar(ax_d, x + dx, mean, lo, hi, v, f"{v} minus {reference}")
        ax_d.axhline(0.0, color="0.5", lw=1)
        ax_d.set_xlabel("payload offset (cm)")
        ax_d.grid(alpha=0.3)
        # a crash-bound hold (10 cm of error) beside holds that differ by tenths of a millimetre: on a
        # linear axis the one flattens the others, so the error is drawn on a log axis and the
        # differences on a symmetric log axis, linear within +-DIFF_LINEAR_MM
        if _has_positive(ax):  # a grid of crashes alone has no error to draw, on any axis
            ax.set_yscale("log")
            ax.yaxis.set_major_formatter(PLAIN)
            ax.yaxis.set_minor_formatter(PLAIN)
        ax_d.set_yscale("symlog", linthresh=DIFF_LINEAR_MM)
        lo, hi = ax_d.get_ylim()
        ax_d.set_yticks([t for t in (-100, -10, -1, 0, 1, 10, 100) if lo <= t <= hi])
        ax_d.yaxis.set_major_formatter(PLAIN)
    axes[0][0].set_ylabel(f"RMS 3-D position error, last {grid.hold_s:g} s (cm, log)")
    axes[1][0].set_ylabel(f"same-seed difference (mm; linear in +-{DIFF_LINEAR_MM:g})")
    # one legend per row, under the figure: never over a bar, and not squeezing a plot
    handles, labels = [], []
    for ax in (axes[0][0], axes[1][0]):
        h, lab = ax.get_legend_handles_labels()
        handles += h
        labels += lab
    if handles:
        fig.legend(handles, labels, fontsize=8, loc="lower center", ncol=3, frameon=False)
        fig.tight_layout(rect=(0.0, 0.07, 1.0, 1.0))
    return _save(fig, path, tight=not handles)


def plot_grasp(record: dict[str, Any], path: Path) -> Path:
    series, est = record["series"], record["estimates"]
    t = np.asarray(series["t_s"])
    fig, (ax_m, ax_a) = plt.subplots(2, 1, figsize=(8.0, 6.4), sharex=True)
    ax_m.plot(t, series["true_mass_kg"], color="k", lw=1.5, label="true mass")
    ax_m.plot([e["t_s"] for e in est], [e["mass_kg"] for e in est], ".", ms=4, color="C3", label="companion's estimate")
    ax_m.set_ylabel("mass (kg)")
    s = record["settings"]
    ax_m.set_title(f"grasp of {s['mass_kg']:g} kg at ({s['at_m'][0]:g}, {s['at_m'][1]:+g}) m, adaptive companion")
    theta = np.asarray(series["theta_deg"])
    for i in range(theta.shape[1] if theta.ndim == 2 else 0):
        ax_a.plot(t, theta[:, i], label=f"arm {i + 1}")
    ax_a.set_ylabel("measured arm angle (deg)")
    ax_a.set_xlabel("time since take-off (s)")
    for ax in (ax_m, ax_a):
        for x, what in ((record["grab_s"], "grab"), (record["release_s"], "release")):
            ax.axvline(x, color="0.5", ls="--", lw=1)
            ax.text(x, 1.0, f" {what}", transform=ax.get_xaxis_transform(), va="top", fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="center left")
    return _save(fig, path)


def _save(fig: Any, path: Path, *, tight: bool = True) -> Path:
    if tight:
        fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


HOVER_FIGURES: dict[str, Callable[[Sequence[Row], HoverGrid, Path], Path]] = {
    "flight_time.png": plot_flight_time,
    "thrust_per_rotor.png": plot_thrust,
    "position_error.png": plot_position_error,
}


def write_figures(rows: Sequence[Row], grid: HoverGrid, grasp: dict[str, Any] | None, folder: Path) -> list[Path]:
    """Every figure into ``folder`` for the grid's first solver and gain set (the variants side by
    side; ``scripts/results_tables.py`` compares the rest); the grasp figure only with a grasp record."""
    rows = [r for r in rows if r["solver"] == grid.solvers[0] and r["gains"] == grid.gains[0]]
    out = [plot(rows, grid, folder / name) for name, plot in HOVER_FIGURES.items()] if rows else []
    if grasp is not None:
        out.append(plot_grasp(grasp, folder / "grasp.png"))
    return out
