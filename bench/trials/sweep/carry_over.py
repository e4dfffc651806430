"""The take-off the paper's 20 cm case turns on, and the payload carried over between flights.

With 1 kg at 20 cm on an axis and the rate loop's roll/pitch integral at its earlier 50 (the
``bench-i50`` gain set), the fixed X tips over at take-off, on its feet, about 0.45 s after the
take-off command: the paper's result for the conventional quadrotor. The morphing vehicle does the
same there, in every mode, because on the ground nothing can see the payload: the feet carry the
load until lift-off, so no estimate (hover or whole-balance) exists before the tip-over, and the
arms are at X.

What saves it is knowing the payload at take-off: the estimate of an earlier flight with the same
payload (:meth:`bench.companion.decision.Companion.prime`: on the ground the arms go to its
morphology and the adaptive model is pushed before arming). :func:`fly_carried_over` flies that
pair: a first flight on the ``bench`` gains finds the payload, a second on ``bench-i50`` starts
from its estimate; and beside them the fixed X and the morphing vehicle without the prior on
``bench-i50``. ``scripts/carry_over.py`` prints the table of ``docs/results.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

from bench.model.morphology import optimal_morphology
from bench.model.vehicle import Payload
from bench.trials.lockstep import fly_lockstep
from bench.trials.phases import morphed_after_s
from bench.trials.summary import hold_figures
from bench.trials.sweep.grid import HoverGrid, RunKey, run_spec
from bench.vehicles import load_vehicle


@dataclass(frozen=True)
class CarriedOver:
    """One payload position and seed: who survives the take-off on the soft gains, and the second flight's hold."""

    direction: str
    distance_m: float
    seed: int
    #: crash reasons (None: flew) on the soft gains without a prior
    fixed_crash: str | None
    morphing_crash: str | None
    #: the first flight (``bench`` gains), its estimate, and when its arms were at rest (from the take-off
    #: command, s: the morph in flight)
    first_crash: str | None
    estimate_mass_kg: float | None
    first_morphed_after_s: float | None
    #: the second flight (soft gains, primed with the first flight's estimate)
    second_crash: str | None
    second_takeoff_tilt_deg: float | None
    #: from the take-off command to the arms at rest at their last goal (the morphed hold), s; 0 when
    #: they were there before it (morphed on the ground)
    second_morphed_after_s: float | None
    second_hold_power_w: float | None
    #: the model's optimum for the true payload, sum of eq (23) per rotor, W
    optimum_power_w: float

    @property
    def power_over_optimum(self) -> float | None:
        """The second flight's hold power over the true optimum's (1.0 = the optimum)."""
        return None if self.second_hold_power_w is None else self.second_hold_power_w / self.optimum_power_w


def fly_carried_over(
    direction: str, distance_m: float, seed: int, *, soft: str = "bench-i50", firm: str = "bench"
) -> CarriedOver:
    """Fly the four flights of one position and seed (the module docstring) in lockstep."""
    hover = HoverGrid().hover
    spec = load_vehicle()

    def key_of(variant: str, gains: str) -> RunKey:
        return RunKey(variant, direction, distance_m, seed, "exact", gains)

    fixed = fly_lockstep(run_spec(hover, key_of("fixed", soft)))
    bare = fly_lockstep(run_spec(hover, key_of("morphing", soft)))
    first = fly_lockstep(run_spec(hover, key_of("morphing", firm)))
    prior = first.companion.last_good
    second = fly_lockstep(run_spec(hover, key_of("morphing", soft)), prior=prior) if prior is not None else None
    payload = Payload(hover.payload_mass_kg, key_of("morphing", soft).payload_at_m)
    optimum_w = float(optimal_morphology(spec, payload).figures.power_w)
    hold = hold_figures(second.summary) if second is not None else None
    takeoff = second.summary["phases"]["takeoff"] if second is not None else None
    return CarriedOver(
        direction=direction,
        distance_m=distance_m,
        seed=seed,
        fixed_crash=fixed.run.crashed,
        morphing_crash=bare.run.crashed,
        first_crash=first.run.crashed,
        estimate_mass_kg=float(prior.estimate.mass_kg) if prior is not None else None,
        first_morphed_after_s=morphed_after_s(first.summary["phases"]),
        second_crash=second.run.crashed if second is not None else None,
        second_takeoff_tilt_deg=takeoff["tilt_max_deg"] if takeoff else None,
        second_morphed_after_s=morphed_after_s(second.summary["phases"]) if second is not None else None,
        second_hold_power_w=hold["mean_power_w"] if hold else None,
        optimum_power_w=optimum_w,
    )
