"""A trial spec flown as a mission (flown_as = "mission") against the same spec in offboard, in lockstep.

Same seed, same simulated bench, same companion: the only differences are who flies the setpoints
(the script's offboard stream, or the autopilot's mission executor) and when a phase starts (the
mission's items advance at the commander's 100 Hz, so phases and gripper moments are within 10 ms of
the offboard ones). Tolerance of the comparison: 1 % of the mass and 2 mm of CoG between the two, and
both within 3 % / 5 mm of the simulator's truth, the outside reference (the estimator's own error at
this noise is about 1 %, docs/companion.md).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from bench.companion.estimator import WindowEstimate
from bench.trials.lockstep import fly_lockstep
from bench.trials.script import mission_items
from bench.trials.spec import TrialSpec, parse_trial_spec

SPEC = TrialSpec(kind="grasp", seed=3)


def _fly(flown_as: str) -> tuple[Any, list[WindowEstimate]]:
    estimates: list[WindowEstimate] = []

    def keep(step: Any) -> None:
        if step.estimate is not None and step.estimate.usable:
            estimates.append(step.estimate)

    flown = fly_lockstep(TrialSpec(**{**SPEC.to_dict(), "flown_as": flown_as}), on_step=keep)
    return flown, estimates


def _at(estimates: list[WindowEstimate], before_s: float) -> WindowEstimate:
    return [e for e in estimates if e.time_s < before_s][-1]


def _truth(flown: Any, at_s: float) -> dict[str, Any]:
    return min(flown.flight.truth, key=lambda s: abs(s["t_s"] - at_s))


@pytest.mark.timeout(120)
def test_a_grasp_flown_as_a_mission_gives_the_offboard_estimates() -> None:
    offboard, est_off = _fly("offboard")
    mission, est_mis = _fly("mission")
    assert offboard.summary["aborted"] is None and mission.summary["aborted"] is None
    events = {e["event"]: e["t_s"] for e in mission.flight.events}
    off_events = {e["event"]: e["t_s"] for e in offboard.flight.events}
    for name in ("grab", "drop"):  # the DO_GRIPPER items land where the offboard script's commands did
        assert events[name] == pytest.approx(off_events[name], abs=0.02)
    phases = [p for p, _t in mission.flight.phase_log]
    assert phases == [p for p, _t in offboard.flight.phase_log]
    drop_s = off_events["drop"]
    for flown, ests in ((offboard, est_off), (mission, est_mis)):
        carrying, after = _at(ests, drop_s), ests[-1]
        for est, truth in ((carrying, _truth(flown, drop_s - 0.1)), (after, _truth(flown, after.time_s))):
            assert est.estimate.mass_kg == pytest.approx(truth["mass_kg"], rel=0.03)
            assert np.allclose(est.estimate.cog_body_m[:2], truth["cog_xy_m"], atol=0.005)
    for off, mis in ((_at(est_off, drop_s), _at(est_mis, drop_s)), (est_off[-1], est_mis[-1])):
        assert mis.estimate.mass_kg == pytest.approx(off.estimate.mass_kg, rel=0.01)
        assert np.allclose(mis.estimate.cog_body_m[:2], off.estimate.cog_body_m[:2], atol=0.002)
    assert mission.summary["mass_error_rel"] == pytest.approx(offboard.summary["mass_error_rel"], abs=0.01)


def test_the_mission_of_a_spec_and_the_spec_key() -> None:
    items, marks = mission_items(TrialSpec(kind="grasp", waypoints_ned_m=((1.0, 0.0, -2.0),)))
    kinds = [i.kind for i in items]
    assert kinds == [
        "takeoff",
        "waypoint",
        "waypoint",
        "waypoint",
        "gripper",
        "waypoint",
        "waypoint",
        "gripper",
        "waypoint",
        "land",
    ]
    assert [m for m in marks if m[1]] == [(None, "grab"), ("after the drop", "drop")]
    assert parse_trial_spec({"flown_as": "mission"}).flown_as == "mission"
    with pytest.raises(Exception, match="flown_as"):
        parse_trial_spec({"flown_as": "teleport"})
