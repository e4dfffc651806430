"""What a plant unlike the model costs: the mismatch sweep (``bench mismatch``).

::

    rows = mismatch_sweep()                       # the shipped plants, 1 kg at (0, 0.15) and (0.15, 0)
    print(mismatch_table(rows))                   # markdown

The companion, the optimiser and the firmware are configured from the paper's vehicle
(``paper.toml``); the simulated physics is built from a plant file (:mod:`bench.vehicles`, the
shipped ``plant_*.toml``: heavier or lighter arms, another gamma or power exponent, a payload hung
below the arm plane, a fixed rotor spread). For each plant and payload position the adaptive
morphing vehicle flies its hover trial in lockstep (:func:`bench.trials.lockstep.fly_lockstep`, the
companion in the loop), and the row reports:

* the companion's last confident estimate in the hold against the plant's truth (the simulator's):
  the total mass error (%) and the CoG error (mm, in the body plane); and what it makes of the
  payload, the total less the model's own vehicle (eq 14): its mass error (%) and position error
  (mm) against the true payload. A total the thrusts measure well but a split the model has wrong
  shows here: the model's error lands on the payload;
* the hold's true hover power: the rotors' thrusts over the hold, each by the plant's own law
  P = gamma f^k (:meth:`bench.model.vehicle.RotorSpec.power_w`);
* the true optimum's hover power: :func:`bench.model.morphology.optimal_morphology` on the plant's
  spec with the true payload, its hover thrusts (eq 4-6) by the plant's law. The optimiser's own
  objective is eq (3) with k = 1.5, but for any k > 1 the least power carrying a weight is at equal
  thrusts where they are reachable, so its argmin is the plant's too; the payload's height does not
  enter the hover thrusts;
* the power lost: hold over optimum, in %. The hold's power includes the trim against the seeded
  gusts and rotor spread, so the paper's own vehicle as the plant (the first row by default) is
  the baseline every other row is read against.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bench import shipped
from bench.model.metrics import evaluate
from bench.model.morphology import optimal_morphology
from bench.model.vehicle import Payload
from bench.sim.build import sim_spec
from bench.trials.lockstep import fly_lockstep
from bench.trials.spec import TrialSpec
from bench.trials.sweep.flights import outcome_of
from bench.trials.sweep.grid import PAPER_HOVER

#: the paper's vehicle first (the baseline), then the shipped plants of the stated mismatches
DEFAULT_PLANTS = (
    "paper",
    "plant_arms_heavy",
    "plant_arms_light",
    "plant_gamma_high",
    "plant_gamma_low",
    "plant_payload_low",
    "plant_exponent_1_45",
    "plant_rotor_spread",
)
#: the payload's positions (body x, y in m): on the y axis and on the x axis
POSITIONS_M: tuple[tuple[float, float], ...] = ((0.0, 0.15), (0.15, 0.0))
#: the hover every row flies: the paper grid's (1 kg unknown to the firmware) on the adaptive morphing
#: vehicle, 20 s at the hover point with the last 8 s measured (the companion has settled the arms well
#: within the first 12 s: the 35 s hover gives the same hold power to 0.1 W); about 2 s of wall time
MISMATCH_HOVER = dataclasses.replace(PAPER_HOVER, vehicle="morphing", seed=0, hover_s=20.0, settle_hold_s=12.0)


@dataclass(frozen=True)
class MismatchRow:
    """One plant at one payload position (see the module docstring); None where the flight has no hold."""

    plant: str
    plant_file: str
    payload_at_m: tuple[float, float]
    outcome: str  # "ok" | "aborted" | "crashed"
    mass_error_pct: float | None
    cog_error_mm: float | None
    payload_mass_error_pct: float | None
    payload_pos_error_mm: float | None
    #: the hold's 3-D position error, RMS (the firmware's nominal mass is the model's)
    hold_error_cm: float | None
    hold_power_w: float | None
    optimum_power_w: float
    power_lost_pct: float | None
    hold_theta_deg: tuple[float, ...] | None
    optimum_theta_deg: tuple[float, ...]
    wall_time_s: float

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def plant_path(name: str | Path) -> Path:
    """The plant file ``name`` means: a path, or a shipped vehicle's name (``plant_gamma_high``)."""
    spec = sim_spec(plant=name, links=(), label=lambda _o: "--plants")  # one line naming the file if it is bad
    assert spec.plant_file is not None
    return spec.plant_file


def fly_mismatch(plant: str | Path, at_m: tuple[float, float], *, hover: TrialSpec = MISMATCH_HOVER) -> MismatchRow:
    """One row: ``hover`` with the payload at ``at_m`` on the physics of ``plant``."""
    path = plant_path(plant)
    spec = dataclasses.replace(hover, payload_at_m=(float(at_m[0]), float(at_m[1])))
    flown = fly_lockstep(spec, plant=path)
    truth = flown.vehicle.plant
    payload = Payload(spec.payload_mass_kg, spec.payload_at_m)
    best = optimal_morphology(truth, payload)
    optimum_w = float(truth.rotor.power_w(evaluate(truth, best.theta_rad, payload).thrust_n).sum())
    outcome, hold = outcome_of(flown)  # the hold's figures only when it flew to the end
    ok = hold is not None
    mass_rel = hold.get("mass_error_rel") if ok and hold else None
    cog_m = hold.get("cog_error_m") if ok and hold else None
    power = hold.get("mean_power_w") if ok and hold else None
    # the companion's last usable estimate in the hold, as the hold's own mass and CoG errors take it
    # (its very last one may come from the landing's descent)
    hold_end_s = flown.summary["phases"]["hold"]["end_s"]
    in_hold = [e for e in flown.companion.history if hold_end_s is not None and e.time_s <= hold_end_s]
    est = in_hold[-1].estimate if ok and in_hold else None
    return MismatchRow(
        plant=truth.name,
        plant_file=path.name,
        payload_at_m=spec.payload_at_m,
        outcome=outcome,
        mass_error_pct=100.0 * mass_rel if mass_rel is not None else None,
        cog_error_mm=1000.0 * cog_m if cog_m is not None else None,
        payload_mass_error_pct=(
            100.0 * (est.payload_mass_kg - payload.mass_kg) / payload.mass_kg if est is not None else None
        ),
        payload_pos_error_mm=(
            1000.0 * math.dist([float(v) for v in est.payload_pos_body_m[:2]], payload.pos_body_m)
            if est is not None
            else None
        ),
        hold_error_cm=100.0 * hold["position_error_rms_3d_m"] if ok and hold else None,
        hold_power_w=power,
        optimum_power_w=optimum_w,
        power_lost_pct=100.0 * (power - optimum_w) / optimum_w if power is not None else None,
        hold_theta_deg=tuple(float(t) for t in hold["theta_deg"]) if ok and hold else None,
        optimum_theta_deg=tuple(float(t) for t in np.degrees(best.theta_rad)),
        wall_time_s=flown.run.wall_time_s,
    )


def mismatch_sweep(
    plants: Sequence[str | Path] = DEFAULT_PLANTS,
    positions_m: Sequence[tuple[float, float]] = POSITIONS_M,
    *,
    hover: TrialSpec = MISMATCH_HOVER,
) -> list[MismatchRow]:
    """Every plant at every payload position, in order (each file checked before anything flies)."""
    paths = [plant_path(p) for p in plants]
    return [fly_mismatch(p, at, hover=hover) for p in paths for at in positions_m]


def _num(value: float | None, fmt: str) -> str:
    return "—" if value is None or not math.isfinite(value) else format(value, fmt)


def mismatch_table(rows: Sequence[MismatchRow]) -> str:
    """The rows as a markdown table."""
    lines = [
        "| plant | payload at (m) | mass error (%) | CoG error (mm) | payload mass error (%) "
        "| payload position error (mm) | hold error (cm) | hold power (W) | optimum power (W) | power lost (%) "
        "| hold arms (deg) | optimum arms (deg) |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---|",
    ]
    for r in rows:
        arms = "—" if r.hold_theta_deg is None else ", ".join(f"{t:.0f}" for t in r.hold_theta_deg)
        best = ", ".join(f"{t:.0f}" for t in r.optimum_theta_deg)
        where = f"({r.payload_at_m[0]:g}, {r.payload_at_m[1]:g})"
        lines.append(
            f"| {r.plant_file}{'' if r.outcome == 'ok' else f' ({r.outcome})'} | {where} "
            f"| {_num(r.mass_error_pct, '+.2f')} | {_num(r.cog_error_mm, '.1f')} "
            f"| {_num(r.payload_mass_error_pct, '+.1f')} | {_num(r.payload_pos_error_mm, '.1f')} "
            f"| {_num(r.hold_error_cm, '.2f')} | {_num(r.hold_power_w, '.1f')} "
            f"| {r.optimum_power_w:.1f} | {_num(r.power_lost_pct, '+.2f')} | {arms} | {best} |"
        )
    return "\n".join(lines)


def shipped_plants() -> list[str]:
    """The names of the shipped plant files."""
    return sorted(p.stem for p in shipped.VEHICLES.glob("plant_*.toml"))
