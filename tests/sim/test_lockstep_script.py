"""run_lockstep's script cadence: every tick, or every ``script_every`` ticks at the same sim times."""

from __future__ import annotations

import pytest

from bench.sim.lockstep import run_lockstep
from bench.sim.vehicle.vehicle import SimVehicle


@pytest.mark.parametrize("every", [1, 7, 20])
def test_the_script_runs_every_n_ticks_at_those_ticks(every):
    veh = SimVehicle(seed=0, noise=False)
    seen: list[float] = []
    run = run_lockstep(veh, 0.5, script=lambda t, _v: seen.append(t), script_every=every)
    assert run.ticks == 500
    assert len(seen) == -(-500 // every)  # ceil: the first tick too
    assert seen == pytest.approx([k * every * 0.001 for k in range(len(seen))], abs=1e-12)


def test_script_every_with_a_recorder_keeps_both_cadences(tmp_path):
    from bench.telemetry.recorder import Recorder

    veh = SimVehicle(seed=0, noise=False)
    seen: list[float] = []
    with Recorder(tmp_path / "run.mcap") as rec:
        run = run_lockstep(veh, 0.2, recorder=rec, record_every=10, script=lambda t, _v: seen.append(t), script_every=4)
    assert run.records == 20 and len(seen) == 50


@pytest.mark.parametrize("bad", [0, -1, 2.5])
def test_script_every_must_be_a_positive_integer(bad):
    with pytest.raises(ValueError, match="script_every"):
        run_lockstep(SimVehicle(seed=0, noise=False), 0.1, script=lambda t, v: None, script_every=bad)
