"""The three hover runners share one script, one monitor and one summary: the MAVSDK trial
(``bench trial hover``, wall clock), the lockstep flight (``bench sim --lockstep``) and the sweep's
run (``bench sweep``).

A change to the hold's summary (here: one more figure) reaches all three, and the one hover script
is what each of them flies, on its own link: MAVSDK's, or the lockstep one.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from bench.trials import script, summary
from bench.trials.lockstep import fly_lockstep
from bench.trials.spec import TrialSpec
from bench.trials.sweep.flights import fly_hover
from bench.trials.sweep.grid import RunKey
from bench.trials.trial import run_trial

#: short flights: 1 kg at (0, +0.15 m), 4 s at the hover point, the last 2 s measured
SPEC = TrialSpec(payload_mass_kg=1.0, payload_at_m=(0.0, 0.15), hover_s=4.0, settle_hold_s=2.0, seed=2)


@pytest.fixture
def changed(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """The hold's summary with one more figure (the number of hold samples, doubled), and the hover
    script noting which link flew it."""
    hold_summary, hover = summary.hold_summary, script.hover
    links: list[str] = []

    def hold_summary_with_more(spec, samples):  # type: ignore[no-untyped-def]
        out = hold_summary(spec, samples)
        out["twice_the_samples"] = 2 * len(samples.true_pos_ned_m)
        return out

    async def hover_noted(v, f):  # type: ignore[no-untyped-def]
        links.append(type(v).__name__)
        await hover(v, f)

    monkeypatch.setattr(summary, "hold_summary", hold_summary_with_more)
    monkeypatch.setattr(script, "hover", hover_noted)
    return links


@pytest.mark.timeout(200)
def test_a_change_to_the_hold_summary_reaches_all_three_runners(changed: list[str], tmp_path: Path) -> None:
    live = run_trial(SPEC, tmp_path / "live.mcap")  # MAVSDK, the wall clock
    lockstep = fly_lockstep(SPEC).summary  # what bench sim --lockstep flies
    swept = fly_hover(RunKey("morphing", "+y", 0.15, 2), SPEC)["hold"]  # one run of bench sweep

    assert changed == ["VehicleLink", "LockstepVehicle", "LockstepVehicle"]  # the one script, on each link
    for figures in (live, lockstep, swept):
        assert figures["twice_the_samples"] == 2 * figures["samples"] > 0
    # and the same definitions give figures of the same flight: the sweep's run is the lockstep flight
    assert swept["position_error_rms_3d_m"] == lockstep["position_error_rms_3d_m"]
    assert live["aborted"] is None and lockstep["aborted"] is None
    # on the wall clock and in lockstep alike the monitor samples at 20 Hz: 2 s of hold, 40 samples in
    # lockstep; on the wall clock the hold starts later when the arms moved into it (a late estimate on
    # a loaded machine), so the 20 Hz is counted over the hold it measured: at most one sample a
    # period (one more where a late sample is followed by one on time), and at least 3 in 4 (late
    # wake-ups drop samples rather than burst); quiet, 34 samples over 1.67 s of hold
    hold_s = live["phases"]["hold"]["duration_s"]
    assert 0.75 * 20 * hold_s <= live["samples"] <= 20 * hold_s + 2, (live["samples"], hold_s)
    assert hold_s > 0 and lockstep["samples"] == 40
