"""The tables of docs/results.md from a finished sweep of the paper's grid, printed as Markdown.

    bench sweep -o sweep-paper
    python scripts/results_tables.py sweep-paper

Means over the seeds; the model's columns come from :func:`bench.trials.sweep.analysis.expected`.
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
from bench.trials.sweep.table import read_csv
from bench.vehicles import load_vehicle

VARIANTS = ("fixed", "morphing-conventional", "morphing")
ORDER = ("centre", "+x", "+y", "diagonal")


def _label(direction: str, distance_m: float) -> str:
    return "centre" if direction == "centre" else f"{round(100 * distance_m)} cm {direction}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep", type=Path, help="the sweep's output folder (results.csv, runs/)")
    args = parser.parse_args()
    rows = read_csv(args.sweep / "results.csv")
    spec = load_vehicle()
    cells: dict[tuple[str, float], dict[str, list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for r in rows:
        cells[(r["direction"], r["distance_m"])][r["variant"]].append(r)
    positions = sorted(cells, key=lambda k: (ORDER.index(k[0]), k[1]))

    def mean(rs: list[dict[str, Any]], key: str) -> float:
        return statistics.fmean(r[key] for r in rs)

    print(
        "| payload (1 kg) at | flight time, min: fixed X / morphing-conv. / morphing | t_morph / t_X: sim / model / "
        "formula | hover power, W: X / morphing | thrust spread (max/min): X / morphing | morphing's arms, seed 0 "
        "(optimum), deg | RMS 3-D hold error, cm: fixed / morphing-conv. / morphing | largest tilt in the hold, deg |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for pos in positions:
        v = cells[pos]
        fx, mc, mo = (v[name] for name in VARIANTS)
        r0 = next(r for r in mo if r["seed"] == 0)
        payload = Payload(1.0, (r0["payload_x_m"], r0["payload_y_m"]))
        e = expected(spec, payload)
        opt = [round(float(t)) for t in np.degrees(optimal_morphology(spec, payload).theta_rad)]
        times = " / ".join(f"{mean(x, 'flight_time_min'):.3f}" for x in (fx, mc, mo))
        ratio = mean(mo, "flight_time_min") / mean(fx, "flight_time_min")
        arms = ", ".join(str(round(r0[f"theta_{i}_deg"])) for i in range(1, 5))
        errs = " / ".join(f"{100 * mean(x, 'pos_err_rms_3d_m'):.3f}" for x in (fx, mc, mo))
        tilt = max(r["tilt_max_deg"] for x in (fx, mc, mo) for r in x)
        ratios = f"{ratio:.4f} / {e.flight_time_ratio:.4f} / {formula_flight_time_ratio(spec, e):.4f}"
        power = f"{mean(fx, 'mean_power_w'):.1f} / {mean(mo, 'mean_power_w'):.1f}"
        spread = f"{mean(fx, 'thrust_spread'):.2f} / {mean(mo, 'thrust_spread'):.2f}"
        optimum = ", ".join(map(str, opt))
        cols = (_label(*pos), times, ratios, power, spread, f"{arms} ({optimum})", errs, f"{tilt:.1f}")
        print("| " + " | ".join(cols) + " |")
    print()
    print(
        "| payload | seed 0: conv. / adapt. | seed 1 | seed 2 "
        "| adaptive minus conventional, mm (seeds 0, 1, 2) | mean margin |"
    )
    print("| --- | --- | --- | --- | --- | --- |")
    for pos in positions:
        v = cells[pos]
        conv = {r["seed"]: r["pos_err_rms_3d_m"] for r in v["morphing-conventional"]}
        adapt = {r["seed"]: r["pos_err_rms_3d_m"] for r in v["morphing"]}
        seeds = sorted(conv)
        pairs = " | ".join(f"{100 * conv[s]:.3f} / {100 * adapt[s]:.3f}" for s in seeds)
        diff = ", ".join(f"{1000 * (adapt[s] - conv[s]):+.2f}" for s in seeds)
        margin = 1 - statistics.fmean(adapt.values()) / statistics.fmean(conv.values())
        print(f"| {_label(*pos)} | {pairs} | {diff} | {100 * margin:.1f} % |")
    print()
    first = [r["first_estimate_s"] for r in rows if r["first_estimate_s"] is not None]
    missing = sum(r["first_estimate_s"] is None for r in rows)
    crashed = sum(r["outcome"] == "crashed" for r in rows)
    print(f"first estimate: {min(first):.1f}-{max(first):.1f} s; runs without one: {missing}; crashed: {crashed}")
    for name in VARIANTS:
        rtf = [r["real_time_factor"] for r in rows if r["variant"] == name]
        print(f"{name}: median {statistics.median(rtf):.0f}x real time per run")
    sim_s = sum(r["sim_time_s"] for r in rows)
    grasp = json.loads((args.sweep / "runs" / "grasp.json").read_text())
    print(f"simulated: {sim_s + grasp['sim_time_s']:.0f} s of flight in all (the grasp {grasp['sim_time_s']:.0f} s)")
    print(
        f"grasp: grab at {grasp['grab_s']:.1f} s, drop at {grasp['release_s']:.1f} s; settled "
        f"{grasp['settled_after_grab_s']} s after the grab, {grasp['settled_after_release_s']} s after the drop"
    )
    print("grasp events:", json.dumps(grasp["events"], default=str)[:600])


if __name__ == "__main__":
    main()
