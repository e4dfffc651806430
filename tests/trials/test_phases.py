"""The trial summary in phases: take-off, morph, hold; the hold never averages over the arms' move.

Lockstep flights (a second or two each): the morphing vehicle with 1 kg at (0, 0.15 m) morphs about
4 s into the hold (the companion's first usable estimate, then a correction), so a hold window from
the hover point on overlaps the move; the fixed X with 1 kg at 20 cm tilts 33-35 deg at take-off.
"""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from bench.cli import app
from bench.dashboards.events import run_events
from bench.dashboards.run_loader import load_run
from bench.telemetry import messages as m
from bench.telemetry.reader import open_recording
from bench.trials import trial as trial_module
from bench.trials.lockstep import LockstepFlight, fly_lockstep
from bench.trials.phases import ARMS_AT_REST_TOL_RAD, arms_at_rest_s
from bench.trials.spec import TrialSpec
from bench.trials.summary import hold_figures, hold_summary
from bench.vehicles import load_vehicle

#: 10 s at the hover point from the moment it is reached: the morph (from ~7.5 s) falls inside it (the
#: hover estimator waits for the hover; the dynamic one estimates in the climb and morphs before it)
MORPHING = TrialSpec(payload_mass_kg=1.0, payload_at_m=(0.0, 0.15), hover_s=10.0, settle_hold_s=0.0, estimator="hover")
#: the fixed X, its take-off tilt allowed past the default 35 deg abort
FIXED = TrialSpec(vehicle="fixed", payload_mass_kg=1.0, payload_at_m=(0.0, 0.20), hover_s=3.0, max_tilt_deg=60.0)


@pytest.fixture(scope="module")
def morphing() -> LockstepFlight:
    return fly_lockstep(MORPHING)


def _last_arm_motion_s(truth: list[dict[str, Any]]) -> float:
    """The last sample at which any measured arm angle still changed, from the truth alone."""
    moved = [
        b["t_s"]
        for a, b in itertools.pairwise(truth)
        if max(abs(x - y) for x, y in zip(a["theta_rad"], b["theta_rad"], strict=True)) > math.radians(0.01)
    ]
    assert moved, "the arms never moved"
    return moved[-1]


def test_the_hold_starts_after_the_arms_last_move(morphing: LockstepFlight) -> None:
    s, f = morphing.summary, morphing.flight
    assert s["aborted"] is None and s["outcome"] == "ok"
    morph, hold = s["phases"]["morph"], s["phases"]["hold"]
    assert morph["moves"] >= 1 and morph["end_s"] is not None
    window_start = f.phase_start_s("hold")
    assert window_start is not None and window_start < morph["end_s"]  # the window given overlaps the move
    # the truth says when the arms last moved: the hold's figures start after it, and say so
    before_landing = [t for t in f.truth if t["t_s"] < f.phase_start_s("landing")]
    assert hold["start_s"] >= _last_arm_motion_s(before_landing)
    assert hold["start_s"] == morph["end_s"] and hold["after_morph"] is True
    assert hold["window_s"] == pytest.approx(MORPHING.hover_s, abs=0.01)
    assert hold["duration_s"] == pytest.approx(hold["end_s"] - morph["end_s"])
    assert hold["duration_s"] < hold["window_s"] - 3.0
    assert hold["samples"] == s["samples"] == pytest.approx(20 * hold["duration_s"], abs=2)
    # the hold's arms are the last goal's, throughout: the figures are the settled vehicle's
    goal = [d.theta_rad for d in morphing.companion.decisions if d.move][-1]
    held = [t["theta_rad"] for t in f.truth if hold["start_s"] <= t["t_s"] < hold["end_s"]]
    assert all(abs(a - b) <= ARMS_AT_REST_TOL_RAD for theta in held for a, b in zip(theta, goal, strict=True))
    # the settled hold has near-equal thrusts; the whole hover (today's window, the move inside) has not
    assert s["thrust_spread"] < 1.05
    whole = hold_summary(load_vehicle(), f.hold)
    assert whole["thrust_spread"] > 1.05 and whole["samples"] > s["samples"]
    # one hold for every consumer: the flat figures (the sweep's record) are the phase's
    figures = hold_figures(s)
    assert figures is not None
    assert figures["mean_power_w"] == hold["mean_power_w"] and "phases" not in figures
    assert {"takeoff", "morph", "hold"} <= set(s["phases"])


def test_a_morph_longer_than_the_hold_leaves_no_hold_figures() -> None:
    short = fly_lockstep(TrialSpec(payload_mass_kg=1.0, payload_at_m=(0.0, 0.15), hover_s=5.0))
    s = short.summary
    assert s["phases"]["morph"]["moves"] >= 1  # the first move comes ~3.8 s into this 5 s hold
    if s["phases"]["morph"]["end_s"] < short.flight.phase_start_s("landing"):
        assert s["phases"]["hold"]["start_s"] >= s["phases"]["morph"]["end_s"]
    else:
        assert s["hold"].startswith("no samples") and hold_figures(s) is None


def test_the_take_off_reports_its_largest_tilt_as_the_recorded_truth_says(tmp_path: Path) -> None:
    record = tmp_path / "fixed.mcap"
    flown = fly_lockstep(FIXED, record=record)
    s, f = flown.summary, flown.flight
    takeoff = s["phases"]["takeoff"]
    assert s["phases"]["morph"] is None  # the fixed X does not morph
    assert takeoff["start_s"] == f.takeoff_s and takeoff["end_s"] == s["phases"]["hold"]["start_s"]
    assert takeoff["crashed"] is False and takeoff["to_hold_s"] == pytest.approx(takeoff["duration_s"])
    # the monitor's own series (20 Hz) ...
    t0, t1 = takeoff["start_s"], takeoff["end_s"]
    in_window = [t for t in f.truth if t0 <= t["t_s"] <= t1]
    assert takeoff["tilt_max_deg"] == pytest.approx(max(math.degrees(t["tilt_rad"]) for t in in_window))
    # ... and, independently, the recording's /sim/truth_state quaternions (100 Hz) over the same window
    rec = open_recording(record)
    takeoff_cmd = next(
        stamp
        for stamp, c in zip(*_topic(rec, "/vehicle/command"), strict=True)
        if isinstance(c, m.VehicleCommand) and c.name == "takeoff"
    )
    zero_ns = takeoff_cmd - round(f.takeoff_s * 1e9)  # the recording's time of the flight's t = 0
    stamps, states = _topic(rec, "/sim/truth_state")
    recorded = [
        math.degrees(2 * math.asin(math.hypot(st.q_wxyz.x, st.q_wxyz.y)))
        for stamp, st in zip(stamps, states, strict=True)
        if t0 <= (stamp - zero_ns) / 1e9 <= t1
    ]
    assert recorded and max(recorded) == pytest.approx(takeoff["tilt_max_deg"], abs=1.5)
    assert 30.0 < takeoff["tilt_max_deg"] < 40.0  # what the fixed X does with 1 kg at 20 cm
    high = max(-t["pos_ned_m"][2] for t in in_window)
    assert takeoff["altitude_overshoot_m"] == pytest.approx(max(0.0, high - FIXED.takeoff_alt_m))
    # the moments are in the recording, and the dashboards mark them
    names = [e.name for e in run_events(load_run(record))]
    assert {"takeoff_start", "hold_start", "hold_end"} <= set(names)
    assert "morph_start" not in names
    assert [mo["moment"] for mo in s["moments"]] == ["takeoff_start", "hold_start", "hold_end"]


def _topic(rec: Any, topic: str) -> tuple[list[int], list[Any]]:
    found = rec.by_topic([topic])[topic]
    return found.log_time_ns, found.messages


def test_a_crash_is_an_outcome_with_its_time_and_phase() -> None:
    flown = fly_lockstep(TrialSpec(vehicle="fixed", payload_mass_kg=1.0, payload_at_m=(0.0, 0.25), max_tilt_deg=89.0))
    s = flown.summary
    assert flown.run.crashed is not None
    assert s["outcome"] == "crashed" and s["crash"]["phase"] == "takeoff"
    assert 0.0 < s["crash"]["t_s"] < 5.0 and s["crash"]["reason"] == flown.run.crashed
    assert s["phases"]["takeoff"]["crashed"] is True
    assert s["moments"][-1]["moment"] == "crash"


def test_arms_at_rest_when_they_stay_at_the_goal() -> None:
    goal = (1.0, 0.2, 0.1, 1.4)
    series = [(0.0, (0.78, 0.78, 0.78, 0.78)), (0.1, (0.9, 0.5, 0.4, 1.0)), (0.2, goal), (0.3, goal)]
    assert arms_at_rest_s(series, 0.05, goal) == 0.2
    # a pass through the goal that does not stay is not rest
    bounce = [(0.0, goal), (0.1, (1.1, 0.2, 0.1, 1.4)), (0.2, goal)]
    assert arms_at_rest_s(bounce, 0.0, goal) == 0.2
    # arms that stopped short of the goal are at rest where they stopped
    short = [(0.0, (0.78,) * 4), (0.1, (0.9,) * 4), (0.2, (0.9,) * 4)]
    assert arms_at_rest_s(short, 0.0, goal) == 0.1
    assert arms_at_rest_s([], 0.0, goal) is None


def _lockstep_trial(spec: TrialSpec, record: Path, **_: Any) -> dict[str, Any]:
    """run_trial's answer from the lockstep flight of the same spec (the same summary, in a second)."""
    return {**fly_lockstep(spec, record=record).summary, "recording": str(record)}


def test_the_phases_are_in_the_cli_json(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(trial_module, "run_trial", _lockstep_trial)
    args = ["trial", "hover", "--payload-mass", "1", "--payload-at", "0", "0.15", "--duration", "10"]
    result = CliRunner().invoke(app, [*args, "--json", "--record", str(tmp_path / "t.mcap")])
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    assert set(out["phases"]) == {"takeoff", "morph", "hold"} and out["outcome"] == "ok"
    assert out["phases"]["morph"]["moves"] >= 1
    assert out["phases"]["hold"]["start_s"] >= out["phases"]["morph"]["end_s"]  # the hold comes after the move
    assert out["mean_power_w"] == out["phases"]["hold"]["mean_power_w"]
    table = CliRunner().invoke(app, [*args, "--record", str(tmp_path / "u.mcap")])
    assert table.exit_code == 0 and "take-off: max tilt" in table.stdout and "hold measured" in table.stdout


def test_the_phases_are_in_the_service_job_result(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from bench.service import runners
    from bench.service.config import ServiceConfig
    from bench.service.devices import Devices
    from bench.service.jobs import JobManager
    from bench.service.live import LiveHub
    from bench.service.models import TrialRequest
    from bench.service.store import JobStore

    monkeypatch.setattr(runners, "run_trial", _lockstep_trial)
    store = JobStore(tmp_path / "jobs.sqlite")
    jobs = JobManager(store, LiveHub())
    req = TrialRequest.model_validate({"payload": {"mass_kg": 1.0, "at_m": [0.0, 0.15]}, "flight": {"hover_s": 10.0}})
    job = runners.submit_trial(req, Devices(ServiceConfig(data=tmp_path)), jobs)
    jobs.join(60)
    done = store.get(job["id"])
    store.close()
    assert done["status"] == "succeeded", done
    result = done["result"]
    assert set(result["phases"]) == {"takeoff", "morph", "hold"}
    phases = result["phases"]
    assert phases["hold"]["start_s"] >= phases["morph"]["end_s"] and phases["takeoff"]["tilt_max_deg"] > 0
    assert [mo["moment"] for mo in result["moments"]][:2] == ["takeoff_start", "morph_start"]


def test_a_grasp_holds_after_the_carry_s_morph_not_the_moves_after_the_drop() -> None:
    flown = fly_lockstep(TrialSpec(kind="grasp"))
    s, f = flown.summary, flown.flight
    moves = [d.time_s for d in flown.companion.decisions if d.move]
    drop = next(e["t_s"] for e in f.events if e["event"] == "drop")
    assert any(t > drop for t in moves)  # the arms move again once the object is gone
    morph, hold = s["phases"]["morph"], s["phases"]["hold"]
    assert morph["moves"] == sum(t < drop for t in moves) and morph["end_s"] <= hold["start_s"] < drop
    assert hold["samples"] > 0 and s["thrust_spread"] < 1.05
