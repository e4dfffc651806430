"""One run of a sweep: the function a worker runs, a trial flown in lockstep and turned into a record.

:func:`fly_hover` flies one :class:`~bench.trials.sweep.grid.RunKey` and :func:`fly_grasp` the grasp
figure's flight. Both fly their :class:`~bench.trials.spec.TrialSpec` with
:func:`bench.trials.lockstep.fly_lockstep`: the trial's own script, monitor and summary (what
``bench trial`` flies, on the simulation's clock), the companion's decision object in the loop, the
payload attached from the start and unknown to the firmware. The record keeps the summary's hold
figures (``hold``, measured after the morph), its take-off and morph (``phases``), the companion's
(``companion``) and the outcome; a crash is an outcome (with its phase), not an error.

Both return plain JSON-able dicts and depend only on their arguments (the lockstep simulation is
deterministic: the same key and seed give the same numbers in any process, local or on Ray).
"""

from __future__ import annotations

import math
from typing import Any

from bench.model.control import Quat, tilt_rad
from bench.trials.lockstep import LockstepFlight, fly_lockstep
from bench.trials.spec import TrialSpec
from bench.trials.summary import hold_figures, settled_after_s
from bench.trials.sweep.grid import RunKey, run_spec, spec_digest
from bench.trials.variants import variant


def tilt_deg(q_wxyz: Quat) -> float:
    """Angle between the body z axis and the vertical, deg."""
    return math.degrees(tilt_rad(q_wxyz))


def outcome_of(flown: LockstepFlight) -> tuple[str, dict[str, Any] | None]:
    """("crashed" | "ok" | "aborted", the hold's figures or None)."""
    hold = hold_figures(flown.summary)
    if flown.run.crashed is not None:
        return "crashed", None
    if flown.flight.aborted is not None or hold is None:
        return "aborted", None
    return "ok", hold


def fly_hover(key: RunKey, hover: TrialSpec) -> dict[str, Any]:
    """Fly one run of a grid whose runs share ``hover``; the record ``runs/<run_id>.json`` holds."""
    spec = run_spec(hover, key)
    v = variant(key.variant)
    flown = fly_lockstep(spec)
    outcome, hold = outcome_of(flown)
    run = flown.run
    return {
        "kind": "hover",
        "run_id": key.run_id,
        "settings_hash": spec_digest(spec),
        "key": {
            "variant": key.variant,
            "solver": key.solver,
            "gains": key.gains,
            "direction": key.direction,
            "distance_m": key.distance_m,
            "seed": key.seed,
            "payload_mass_kg": spec.payload_mass_kg,
            "payload_at_m": list(key.payload_at_m),
        },
        "vehicle": {
            "airframe": v.airframe,
            "controller": v.controller,
            "companion": flown.companion.mode,
            "firmware": spec.firmware_flown,
        },
        "outcome": outcome,
        "aborted": flown.flight.aborted,
        "crashed": run.crashed,
        "crashed_at_s": run.sim_time_s if run.crashed is not None else None,
        "sim_time_s": run.sim_time_s,
        "wall_time_s": run.wall_time_s,
        "hold": hold,
        "phases": _phases(flown.summary),
        "crash_phase": _crash_phase(flown),
        "companion": flown.summary["companion"],
    }


def _crash_phase(flown: LockstepFlight) -> str | None:
    """The crash's phase; a crash the monitor did not see (it samples until the script ends: the
    vehicle tipped over as it touched down) is the landing's."""
    if flown.summary["crash"]:
        return str(flown.summary["crash"]["phase"])
    return "landing" if flown.run.crashed is not None else None


def _phases(summary: dict[str, Any]) -> dict[str, Any]:
    """The summary's take-off and morph, and where its hold was measured (its figures are ``hold``)."""
    window = ("start_s", "end_s", "window_s", "duration_s", "after_morph")
    phases = summary["phases"]
    return {"takeoff": phases["takeoff"], "morph": phases["morph"], "hold": {k: phases["hold"][k] for k in window}}


def fly_grasp(spec: TrialSpec) -> dict[str, Any]:
    """The grasp figure's flight: the adaptive vehicle grabs ``spec``'s object in hover and lets it go.

    Returns the time series (truth, the companion's usable estimates, the arm angles) and how long
    the estimate took to settle within 3 % of the true mass after the grab and after the release.
    """
    flown = fly_lockstep(spec)
    f, run = flown.flight, flown.run
    events = {e["event"]: e["t_s"] for e in f.events}
    grab_s, release_s = events.get("grab", math.nan), events.get("drop", math.nan)
    estimates = [
        {
            "t_s": e.time_s,
            "mass_kg": float(e.estimate.mass_kg),
            "cog_xy_m": [float(e.estimate.cog_body_m[0]), float(e.estimate.cog_body_m[1])],
            "payload_mass_kg": float(e.estimate.payload_mass_kg),
        }
        for e in flown.companion.history
    ]
    truth = f.truth
    series: dict[str, list[Any]] = {
        "t_s": [s["t_s"] for s in truth],
        "true_mass_kg": [s["mass_kg"] for s in truth],
        "true_cog_xy_m": [s["cog_xy_m"] for s in truth],
        "theta_deg": [[math.degrees(t) for t in s["theta_rad"]] for s in truth],
    }
    bare_kg = truth[0]["mass_kg"] if truth else math.nan
    return {
        "kind": "grasp",
        "run_id": "grasp",
        "settings_hash": spec_digest(spec),
        "settings": {"mass_kg": spec.pickup_mass_kg, "at_m": list(spec.pickup_at_m), "seed": spec.seed},
        "grab_s": grab_s,
        "release_s": release_s,
        "aborted": f.aborted,
        "crashed": run.crashed,
        "sim_time_s": run.sim_time_s,
        "wall_time_s": run.wall_time_s,
        "settled_after_grab_s": _settled_after(estimates, grab_s, release_s, bare_kg + spec.pickup_mass_kg),
        "settled_after_release_s": _settled_after(estimates, release_s, run.sim_time_s, bare_kg),
        "events": flown.summary.get("events"),
        "estimates": estimates,
        "series": series,
    }


def _settled_after(estimates: list[dict[str, Any]], after_s: float, until_s: float, mass_kg: float) -> float | None:
    """Seconds from ``after_s`` to the first estimate within 3 % of ``mass_kg`` that stays so until ``until_s``."""
    window = [(e["t_s"], e["mass_kg"]) for e in estimates if after_s < e["t_s"] <= until_s]
    return settled_after_s(window, after_s, mass_kg)
