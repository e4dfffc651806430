"""The results table: one row per hover run, flattened from the run records, as CSV (and Parquet).

Columns (units in the names; empty where a crashed run has no hold): the key (``run_id``,
``variant``, ``solver``, ``gains``, ``airframe``, ``controller``, ``direction``, ``distance_m``, ``payload_x_m``,
``payload_y_m``, ``seed``), the outcome (``outcome``, ``crashed``, ``crashed_at_s``, ``crash_phase``), the take-off's
(``takeoff_tilt_max_deg``, ``takeoff_overshoot_m``) and the morph's (``morph_s`` from the first
estimate to the arms at rest, ``morphed_after_takeoff_s`` from the take-off command to the arms at
rest: the morphed hold) figures (:mod:`bench.trials.phases`), the hold's
figures of :func:`bench.trials.summary.hold_summary` (``pos_err_rms_{x,y,z}_m``,
``pos_err_rms_3d_m``, ``pos_err_max_{x,y,z}_m``, ``thrust_{1..4}_n``, ``thrust_spread``,
``mean_power_w``, ``flight_time_min``, ``theta_{1..4}_deg``, ``mass_error_rel``, ``cog_error_m``,
``tilt_max_deg``), the companion's (``first_estimate_s``, ``arm_moves``) and the run's speed
(``sim_time_s``, ``wall_time_s``, ``real_time_factor``).

Parquet is written beside the CSV when pyarrow is installed (the optional ``parquet`` extra;
rerun-sdk brings it in with the dev extras); the CSV is always there.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from bench.trials.phases import morphed_after_s

AXES = ("x", "y", "z")
COLUMNS: tuple[str, ...] = (
    "run_id",
    "variant",
    "solver",
    "gains",
    "airframe",
    "controller",
    "direction",
    "distance_m",
    "payload_x_m",
    "payload_y_m",
    "seed",
    "outcome",
    "crashed",
    "crashed_at_s",
    "crash_phase",
    "takeoff_tilt_max_deg",
    "takeoff_overshoot_m",
    "morph_s",
    "morphed_after_takeoff_s",
    *(f"pos_err_rms_{a}_m" for a in AXES),
    "pos_err_rms_3d_m",
    *(f"pos_err_max_{a}_m" for a in AXES),
    *(f"thrust_{i}_n" for i in range(1, 5)),
    "thrust_spread",
    "mean_power_w",
    "flight_time_min",
    *(f"theta_{i}_deg" for i in range(1, 5)),
    "mass_error_rel",
    "cog_error_m",
    "tilt_max_deg",
    "first_estimate_s",
    "arm_moves",
    "sim_time_s",
    "wall_time_s",
    "real_time_factor",
)


def row_of(record: dict[str, Any]) -> dict[str, Any]:
    """The table row of one hover run record (:func:`bench.trials.sweep.flights.fly_hover`)."""
    key, hold = record["key"], record["hold"]
    row: dict[str, Any] = dict.fromkeys(COLUMNS)
    row.update(
        run_id=record["run_id"],
        variant=key["variant"],
        solver=key.get("solver", "exact"),
        gains=key.get("gains", "bench"),
        airframe=record["vehicle"]["airframe"],
        controller=record["vehicle"]["controller"],
        direction=key["direction"],
        distance_m=key["distance_m"],
        payload_x_m=key["payload_at_m"][0],
        payload_y_m=key["payload_at_m"][1],
        seed=key["seed"],
        outcome=record["outcome"],
        crashed=record["crashed"],
        crashed_at_s=record["crashed_at_s"],
        crash_phase=record.get("crash_phase"),
        first_estimate_s=record["companion"]["first_estimate_s"],
        arm_moves=record["companion"]["arm_moves"],
        sim_time_s=record["sim_time_s"],
        wall_time_s=record["wall_time_s"],
        real_time_factor=record["sim_time_s"] / record["wall_time_s"] if record["wall_time_s"] > 0 else math.inf,
    )
    phases = record.get("phases") or {}
    takeoff, morph = phases.get("takeoff"), phases.get("morph")
    if takeoff is not None:
        row.update(takeoff_tilt_max_deg=takeoff["tilt_max_deg"], takeoff_overshoot_m=takeoff["altitude_overshoot_m"])
    if morph is not None and morph["end_s"] is not None:
        row["morph_s"] = morph["duration_s"]
    row["morphed_after_takeoff_s"] = morphed_after_s(phases)
    if hold is not None:
        for a in AXES:
            row[f"pos_err_rms_{a}_m"] = hold["position_error_rms_m"][a]
            row[f"pos_err_max_{a}_m"] = hold["position_error_max_m"][a]
        for i in range(4):
            row[f"thrust_{i + 1}_n"] = hold["thrust_n"][i]
            row[f"theta_{i + 1}_deg"] = hold["theta_deg"][i]
        row.update(
            pos_err_rms_3d_m=hold["position_error_rms_3d_m"],
            thrust_spread=hold["thrust_spread"],
            mean_power_w=hold["mean_power_w"],
            flight_time_min=hold["flight_time_min"],
            mass_error_rel=hold["mass_error_rel"],
            cog_error_m=hold["cog_error_m"],
            tilt_max_deg=hold["tilt_max_deg"],
        )
    return row


def write_csv(rows: Sequence[dict[str, Any]], path: Path) -> Path:
    """``rows`` to ``path`` (written whole: a temporary file renamed into place)."""
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        for row in rows:
            w.writerow({k: "" if row[k] is None else row[k] for k in COLUMNS})
    tmp.replace(path)
    return path


def read_csv(path: Path) -> list[dict[str, Any]]:
    """The rows of a results CSV, numbers as numbers and empty cells as None."""

    def value(text: str) -> Any:
        if text == "":
            return None
        try:
            return int(text)
        except ValueError:
            pass
        try:
            return float(text)
        except ValueError:
            return text

    with path.open(newline="") as f:
        return [{k: value(v) for k, v in row.items()} for row in csv.DictReader(f)]


def write_parquet(rows: Sequence[dict[str, Any]], path: Path) -> Path | None:
    """``rows`` to a Parquet file if pyarrow is installed (None otherwise: the CSV is the table)."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    table = pa.Table.from_pylist([{k: row[k] for k in COLUMNS} for row in rows])
    tmp = path.with_name(path.name + ".tmp")
    pq.write_table(table, tmp)
    tmp.replace(path)
    return path
