"""The tables of docs/results.md from a sweep of the paper's grid, printed as Markdown.

    bench sweep -o sweep-paper
    python scripts/results_tables.py sweep-paper

Reads the run records (``runs/*.json``, so a sweep still flying can be looked at too). Means over
the seeds; the model's columns come from :func:`bench.trials.sweep.analysis.expected`.
"""

from __future__ import annotations

import argparse
import json
import statistics
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from bench.model.morphology import optimal_morphology
from bench.model.vehicle import Payload
from bench.trials.sweep.analysis import expected, formula_flight_time_ratio
from bench.trials.sweep.table import row_of
from bench.vehicles import load_vehicle

VARIANTS = ("fixed", "morphing-conventional", "morphing")
GAINS = ("bench", "bench-i50", "px4")
ORDER = ("centre", "+x", "+y", "diagonal")
Row = dict[str, Any]


def _label(direction: str, distance_m: float) -> str:
    return "centre" if direction == "centre" else f"{round(100 * distance_m)} cm {direction}"


def _mean(rows: list[Row], key: str) -> float:
    values = [r[key] for r in rows if r[key] is not None]
    return statistics.fmean(values) if values else float("nan")


def _fmt(value: float, spec: str) -> str:
    return "-" if value != value else format(value, spec)  # NaN: no run of that cell held


def _where(rows: list[Row], at: tuple[str, float], **equal: object) -> list[Row]:
    """The rows with the payload ``at`` (direction, distance) whose columns equal ``equal``."""
    return [r for r in rows if (r["direction"], r["distance_m"]) == at and all(r[k] == v for k, v in equal.items())]


def _crashes(rows: list[Row]) -> str:
    crashed = [r for r in rows if r["outcome"] == "crashed"]
    if not crashed:
        return f"0/{len(rows)}"
    phases = sorted({str(r["crash_phase"]) for r in crashed})
    at = ", ".join(f"{r['crashed_at_s']:.2f}" for r in crashed)
    return f"**{len(crashed)}/{len(rows)}** ({'/'.join(phases)}, at {at} s)"


def _main_table(cells: dict[tuple[str, float], dict[str, list[Row]]], positions: list[tuple[str, float]]) -> None:
    spec = load_vehicle()
    print(
        "| payload (1 kg) at | flight time, min: fixed X / morphing-conv. / morphing | t_morph / t_X: sim / model / "
        "formula | hover power, W: X / morphing-conv. / morphing (true optimum) | thrust spread: X / m.-conv. / "
        "morphing | morphing's arms, seed 0 (optimum), deg | RMS 3-D hold error, cm: fixed / m.-conv. / morphing "
        "| largest take-off tilt, deg: fixed / m.-conv. / morphing | take-off command to the morphed hold, s |"
    )
    print("|" + " --- |" * 9)
    for pos in positions:
        v = cells[pos]
        fx, mc, mo = (v[name] for name in VARIANTS)
        ok = [r for r in mo if r["outcome"] == "ok"]
        r0 = next((r for r in ok if r["seed"] == 0), ok[0] if ok else None)
        payload = Payload(1.0, (mo[0]["payload_x_m"], mo[0]["payload_y_m"]))
        e = expected(spec, payload)
        opt = [round(float(t)) for t in np.degrees(optimal_morphology(spec, payload).theta_rad)]
        times = " / ".join(_fmt(_mean(x, "flight_time_min"), ".3f") for x in (fx, mc, mo))
        ratio = _mean(mo, "flight_time_min") / _mean(fx, "flight_time_min")
        arms = ", ".join(str(round(r0[f"theta_{i}_deg"])) for i in range(1, 5)) if r0 else "-"
        errs = " / ".join(_fmt(100 * _mean(x, "pos_err_rms_3d_m"), ".3f") for x in (fx, mc, mo))
        tilts = " / ".join(_fmt(_mean(x, "takeoff_tilt_max_deg"), ".1f") for x in (fx, mc, mo))
        ratios = f"{_fmt(ratio, '.4f')} / {e.flight_time_ratio:.4f} / {formula_flight_time_ratio(spec, e):.4f}"
        power = " / ".join(_fmt(_mean(x, "mean_power_w"), ".1f") for x in (fx, mc, mo)) + f" ({e.power_opt_w:.1f})"
        spread = " / ".join(_fmt(_mean(x, "thrust_spread"), ".2f") for x in (fx, mc, mo))
        morphed = [r["morphed_after_takeoff_s"] for r in mo if r["morphed_after_takeoff_s"] is not None]
        when = f"{min(morphed):.1f}-{max(morphed):.1f}" if morphed else "-"
        optimum = ", ".join(map(str, opt))
        cols = (_label(*pos), times, ratios, power, spread, f"{arms} ({optimum})", errs, tilts, when)
        print("| " + " | ".join(cols) + " |")


def _crash_table(rows: list[Row], positions: list[tuple[str, float]]) -> None:
    print("| payload (1 kg) at | gains | fixed X | morphing-conv. (exact / paper) | morphing (exact / paper) |")
    print("| --- | --- | --- | --- | --- |")
    for pos in positions:
        if pos[1] < 0.15:
            continue
        for g in GAINS:
            cell = {
                (v, solver): _crashes(_where(rows, pos, variant=v, gains=g, solver=solver))
                for v in VARIANTS
                for solver in ("exact", "paper")
            }
            mc, mo = (f"{cell[(v, 'exact')]} / {cell[(v, 'paper')]}" for v in VARIANTS[1:])
            print(f"| {_label(*pos)} | {g} | {cell[('fixed', 'exact')]} | {mc} | {mo} |")


def _solver_table(rows: list[Row], positions: list[tuple[str, float]]) -> None:
    print(
        "| payload (1 kg) at | morphing's arms, seed 0: exact / paper, deg | hover power, W: exact / paper "
        "| thrust spread: exact / paper | RMS 3-D hold error, cm: exact / paper |"
    )
    print("| --- | --- | --- | --- | --- |")
    for pos in positions:
        ex, pa = (
            _where(rows, pos, variant="morphing", gains="bench", solver=solver, outcome="ok")
            for solver in ("exact", "paper")
        )
        arms = []
        for group in (ex, pa):
            r0 = next((r for r in group if r["seed"] == 0), None)
            arms.append(", ".join(str(round(r0[f"theta_{i}_deg"])) for i in range(1, 5)) if r0 else "-")
        power = f"{_fmt(_mean(ex, 'mean_power_w'), '.1f')} / {_fmt(_mean(pa, 'mean_power_w'), '.1f')}"
        spread = f"{_fmt(_mean(ex, 'thrust_spread'), '.2f')} / {_fmt(_mean(pa, 'thrust_spread'), '.2f')}"
        err = f"{_fmt(100 * _mean(ex, 'pos_err_rms_3d_m'), '.3f')} / {_fmt(100 * _mean(pa, 'pos_err_rms_3d_m'), '.3f')}"
        print(f"| {_label(*pos)} | {arms[0]} / {arms[1]} | {power} | {spread} | {err} |")


def _ordering(rows: list[Row]) -> None:
    print("| gains | seed | RMS 3-D hold error, cm: fixed / morphing-conv. / morphing | ordering |")
    print("| --- | --- | --- | --- |")
    for g in GAINS:
        for seed in sorted({r["seed"] for r in rows}):
            errs = {}
            for v in VARIANTS:
                hit = _where(rows, ("+y", 0.15), variant=v, gains=g, solver="exact", seed=seed)
                if hit and hit[0]["pos_err_rms_3d_m"] is not None:
                    errs[v] = hit[0]["pos_err_rms_3d_m"]
            if len(errs) < 3:
                continue
            order = " < ".join(sorted(errs, key=errs.__getitem__))
            values = " / ".join(f"{100 * errs[v]:.3f}" for v in VARIANTS)
            print(f"| {g} | {seed} | {values} | {order} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep", type=Path, help="the sweep's output folder (runs/)")
    args = parser.parse_args()
    records = [json.loads(p.read_text()) for p in sorted((args.sweep / "runs").glob("*.json"))]
    rows = [row_of(r) for r in records if r.get("kind") == "hover"]
    cells: dict[tuple[str, float], dict[str, list[Row]]] = defaultdict(lambda: defaultdict(list))
    for r in rows:
        if r["gains"] == "bench" and r["solver"] == "exact":
            cells[(r["direction"], r["distance_m"])][r["variant"]].append(r)
    positions = sorted(
        (k for k in cells if all(cells[k][v] for v in VARIANTS)), key=lambda k: (ORDER.index(k[0]), k[1])
    )
    print(f"{len(rows)} runs\n\n## The grid, bench gains, exact solver\n")
    _main_table(cells, positions)
    print("\n## Crashes at 15 and 20 cm, every gain set and solver\n")
    _crash_table(rows, positions)
    print("\n## The solvers (morphing, bench gains)\n")
    _solver_table(rows, positions)
    print("\n## The three-way ordering at 15 cm on +y\n")
    _ordering(rows)
    print()
    first = [r["first_estimate_s"] for r in rows if r["first_estimate_s"] is not None]
    missing = sum(r["first_estimate_s"] is None for r in rows if r["outcome"] == "ok")
    print(f"first estimate: {min(first):.1f}-{max(first):.1f} s; flown runs without one: {missing}")
    for name in VARIANTS:
        rtf = [r["real_time_factor"] for r in rows if r["variant"] == name]
        print(f"{name}: median {statistics.median(rtf):.0f}x real time per run")
    sim_s = sum(r["sim_time_s"] for r in rows)
    wall_s = sum(r["wall_time_s"] for r in rows)
    print(f"simulated: {sim_s:.0f} s of flight, {wall_s:.0f} s of wall time summed over the runs")
    grasp_path = args.sweep / "runs" / "grasp.json"
    if grasp_path.exists():
        grasp = json.loads(grasp_path.read_text())
        print(
            f"grasp: grab at {grasp['grab_s']:.1f} s, drop at {grasp['release_s']:.1f} s; settled "
            f"{grasp['settled_after_grab_s']} s after the grab, {grasp['settled_after_release_s']} s after the drop; "
            f"{grasp['sim_time_s']:.0f} s simulated"
        )


if __name__ == "__main__":
    main()
