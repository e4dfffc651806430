"""The paper's method in a closed loop, end to end: 1 kg unknown to the firmware at (0, +0.15 m).

Everything the companion knows comes over MAVLink (pymavlink, its own endpoint) and the Dynamixel
twin's pty (dynamixel-sdk); the flight script flies through MAVSDK. The expectations come from
outside the companion: the truth of the simulator (mass 2 + 1 kg, its CoG), the solver's optimum
for the true payload (issue 10's exact solver, checked there against a brute force), and the
parameters the simulated firmware ends with.
"""

from __future__ import annotations

import asyncio
import math
import time

import numpy as np
import pytest

from bench.devices.vehicle.hw import VehicleLink
from bench.model.metrics import evaluate
from bench.model.morphology import optimal_morphology
from bench.model.vehicle import Payload
from bench.vehicles import load_vehicle
from tests.companion.conftest import TruthSampler, companion_process, mean_thrusts, sim_bench, topic

SPEC = load_vehicle()
PAYLOAD = Payload(1.0, (0.0, 0.15))
HOVER_NED_M = (0.0, 0.0, -2.0)


async def _hover(url: str, hold_s: float, marks: dict) -> None:
    link = await VehicleLink.connect(url, timeout_s=15)
    async with link:
        await link.wait_healthy()
        async with link.flight_guard():
            await link.arm()
            marks["takeoff_cmd"] = time.time()
            await link.takeoff(2.0, tolerance_m=0.2, timeout_s=10)  # within 10 s of the command
            marks["at_altitude"] = time.time()
            await link.start_offboard(HOVER_NED_M)
            await link.sleep(hold_s)
            marks["end_hold"] = time.time()
            await link.stop_offboard()
            await link.land()


@pytest.mark.timeout(180)
def test_takeoff_with_an_unmodelled_payload_and_no_companion(tmp_path):
    """PX4's hover-thrust estimator in the simulated firmware: 1 kg it does not know about."""
    marks: dict = {}
    with sim_bench(tmp_path, payload_mass=PAYLOAD.mass_kg, payload_at=PAYLOAD.pos_body_m, seed=3) as bench:
        with TruthSampler(bench) as truth:
            asyncio.run(_hover(bench.script_url, 6.0, marks))
        params = bench.sitl.vehicle.params
        assert params["MQ_MASS"] == pytest.approx(SPEC.total_mass_kg)  # nobody told the firmware
    assert marks["at_altitude"] - marks["takeoff_cmd"] < 10.0
    hold = truth.between(marks["at_altitude"] + 1.0, marks["end_hold"])
    errors = [np.linalg.norm(np.subtract(s.true_pos_ned_m, HOVER_NED_M)) for s in hold]
    assert len(hold) > 50 and max(errors) < 0.2


@pytest.mark.timeout(240)
def test_companion_estimates_morphs_and_updates_the_flight_controller(tmp_path):
    marks: dict = {}
    record = tmp_path / "companion.mcap"
    with sim_bench(tmp_path, payload_mass=PAYLOAD.mass_kg, payload_at=PAYLOAD.pos_body_m, seed=3) as bench:
        with TruthSampler(bench) as truth, companion_process(bench, record) as proc:
            asyncio.run(_hover(bench.script_url, 22.0, marks))
            fc_params = dict(bench.sitl.vehicle.params)
        _out, err = proc.communicate(timeout=15)
    assert proc.returncode == 0, err
    assert "Traceback" not in err

    estimates = [(t, m) for t, m in topic(record, "/companion/estimate") if m.confident and m.valid]
    moves = [(t, m) for t, m in topic(record, "/companion/morphology") if m.move]
    assert estimates and moves
    settled = [(t, m) for t, m in estimates if marks["end_hold"] - 6.0 <= t <= marks["end_hold"]]
    assert settled, "no confident estimate in the last 6 s of the hold"
    last_states = truth.between(marks["end_hold"] - 5.0, marks["end_hold"])
    true_state = last_states[-1]

    # mass within 3 %, CoG within 5 mm of the simulator's truth
    for _t, est in settled:
        assert abs(est.mass_kg - true_state.mass_kg) / true_state.mass_kg < 0.03
        cog_err_m = math.hypot(est.cog_body_m.x - true_state.cog_body_m[0], est.cog_body_m.y - true_state.cog_body_m[1])
        assert cog_err_m < 0.005

    # the arms are at the optimum for the estimate the last move was decided on
    goal_deg = np.asarray(moves[-1][1].theta_deg)
    meas_deg = np.degrees(true_state.theta_meas_rad)
    assert np.max(np.abs(meas_deg - goal_deg)) < 0.5
    # and the true hover power there is within 0.5 % of the true optimum's
    best = optimal_morphology(SPEC, PAYLOAD)
    reached_w = float(evaluate(SPEC, true_state.theta_meas_rad, PAYLOAD).power_w)
    assert reached_w <= float(best.figures.power_w) * 1.005

    # the rotor thrusts are nearly equal (the paper's goal): max/min of the means below 1.05
    f = mean_thrusts(last_states)
    assert f.max() / f.min() < 1.05

    # the flight controller ended with what the companion sent, confirmed by the echo
    sent: dict[str, float] = {}
    for _t, m in topic(record, "/companion/params"):
        if m.result == "ok":
            sent[m.text] = m.args[0]
    for name in (
        "MQ_MASS",
        "MQ_COG_X",
        "MQ_COG_Y",
        "MQ_JXX",
        "MQ_JYY",
        "MQ_JZZ",
        *(f"MQ_ARM{n}_DEG" for n in range(1, 5)),
    ):
        assert fc_params[name] == pytest.approx(sent[name], rel=1e-6, abs=1e-6), name
    print(
        f"\ncompanion: mass {settled[-1][1].mass_kg:.3f} kg (truth {true_state.mass_kg:.3f}), "
        f"arms {np.round(meas_deg, 2)} deg, spread {f.max() / f.min():.4f}, {len(moves)} moves, "
        f"power {reached_w:.1f} W vs optimum {float(best.figures.power_w):.1f} W"
    )
