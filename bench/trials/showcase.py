"""The whole bench on its simulated hardware, in about two minutes (``bench showcase``, ``make demo``).

1. calibrate the rotor power law on the simulated stand (the shipped ``sweeps/quick.toml``), into
   the output folder's own calibration store, ``OUT/calibrations`` (the lab's store is not touched,
   and its calibration in use stays the one the flights and their recordings name);
2. hover with 1 kg unknown to the firmware at (0, +0.15 m): the morphing vehicle with the
   adaptive companion, then the fixed X;
3. one grasp-and-drop (the shipped ``trials/grasp_drop.toml``);
4. a summary of what was measured and where every file is (``summary.json`` beside them).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bench import shipped
from bench.connect import open_stand
from bench.trials.calibration.calibrate import calibrate_stand
from bench.trials.calibration.spec import load_sweep_spec
from bench.trials.spec import load_trial_spec
from bench.trials.trial import run_trial

STAND_URL = "sim://?seed=1&time_scale=20"
HOVER = {"payload.mass_kg": 1.0, "payload.at_m": (0.0, 0.15), "flight.hover_s": 16.0, "flight.settle_hold_s": 8.0}

Progress = Callable[[str], None]


def run_showcase(out: Path, progress: Progress, *, seed: int = 1) -> dict[str, Any]:
    """Run the four steps into ``out``; the summary (also written to ``out/summary.json``)."""
    out.mkdir(parents=True, exist_ok=True)
    summary: dict[str, Any] = {"out": str(out)}

    progress("1/4 calibrating the rotor power law on the simulated stand")
    spec = load_sweep_spec(shipped.SWEEPS / "quick.toml")
    with open_stand(STAND_URL, limits=spec.limits, slew_us_per_s=spec.slew_us_per_s, watchdog_s=spec.watchdog_s) as st:
        cal = calibrate_stand(
            st, spec, out / "calibration", source_path=STAND_URL, activate=False, store=out / "calibrations"
        )
    fit = cal.fit
    summary["calibration"] = {
        "gamma_w_per_n1_5": fit.gamma_w_per_n1_5 if fit else None,
        "r2": fit.r2 if fit else None,
        "recording": str(cal.recording_path),
        "plot": str(cal.plot_path) if cal.plot_path else None,
    }

    for i, vehicle in enumerate(("morphing", "fixed"), start=2):
        progress(f"{i}/4 hover, {vehicle}, 1 kg at (0, +0.15 m)")
        trial = load_trial_spec(None, kind="hover", overrides={**HOVER, "vehicle": vehicle, "seed": seed})
        summary[f"hover_{vehicle}"] = run_trial(trial, out / f"hover_{vehicle}.mcap", progress=_indent(progress))

    progress("4/4 grasp and drop, 0.5 kg at (0, +0.20 m)")
    grasp = load_trial_spec(shipped.TRIALS / "grasp_drop.toml", kind="grasp", overrides={"seed": seed})
    summary["grasp"] = run_trial(grasp, out / "grasp_drop.mcap", progress=_indent(progress))

    m, x = summary["hover_morphing"], summary["hover_fixed"]
    if m.get("mean_power_w") and x.get("mean_power_w"):
        summary["power_saving_rel"] = 1.0 - m["mean_power_w"] / x["mean_power_w"]
        summary["flight_time_gain_rel"] = m["flight_time_min"] / x["flight_time_min"] - 1.0
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    return summary


def _indent(progress: Progress) -> Progress:
    """Only every fifth progress line of a trial, indented."""
    count = [0]

    def show(line: str) -> None:
        count[0] += 1
        if count[0] % 5 == 1 or line.startswith("aborting"):
            progress("    " + line)

    return show
