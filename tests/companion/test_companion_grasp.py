"""The companion follows a grasp in flight and survives a servo that goes silent.

Grasp: 0.5 kg at (0, +0.20 m) grabbed with the gripper (MAVSDK -> DO_GRIPPER) while hovering,
carried, released. The companion's estimates (its own recording) are checked against
``/sim/truth`` in the simulator's recording, by wall-clock log time.
"""

from __future__ import annotations

import asyncio
import time

import numpy as np
import pytest

from bench.devices.vehicle.hw import VehicleLink
from bench.model.vehicle import Payload
from bench.vehicles import load_vehicle
from tests.companion.conftest import TruthSampler, companion_process, sim_bench, topic

SPEC = load_vehicle()
PICKUP = Payload(0.5, (0.0, 0.20))
HOVER_NED_M = (0.0, 0.0, -2.0)


async def _grasp(url: str, marks: dict, settle_s: float, carry_s: float, after_s: float) -> None:
    link = await VehicleLink.connect(url, timeout_s=15)
    async with link:
        await link.wait_healthy()
        async with link.flight_guard():
            await link.arm()
            await link.takeoff(2.0, timeout_s=15)
            await link.start_offboard(HOVER_NED_M)
            marks["hover"] = time.time()
            await link.sleep(settle_s)
            marks["grab"] = time.time()
            await link.gripper(True)
            await link.sleep(carry_s)
            marks["drop"] = time.time()
            await link.gripper(False)
            await link.sleep(after_s)
            marks["end"] = time.time()
            await link.stop_offboard()
            await link.land()


def _settled_at(estimates: list, after: float, until: float, mass_kg: float) -> float | None:
    """Wall time of the first confident estimate after ``after`` within 3 % of ``mass_kg``, staying so."""
    window = [(t, m) for t, m in estimates if after < t <= until]
    for i, (t, _m) in enumerate(window):
        if all(abs(m.mass_kg - mass_kg) / mass_kg < 0.03 for _t, m in window[i:]):
            return t
    return None


@pytest.mark.timeout(300)
def test_the_estimate_and_the_arms_follow_a_grab_and_a_drop(tmp_path):
    marks: dict = {}
    record, sim_record = tmp_path / "companion.mcap", tmp_path / "sim.mcap"
    with sim_bench(
        tmp_path, truth_record=sim_record, pickup_mass=PICKUP.mass_kg, pickup_at=PICKUP.pos_body_m, seed=5
    ) as bench:
        with companion_process(bench, record) as proc:
            asyncio.run(_grasp(bench.script_url, marks, settle_s=12.0, carry_s=16.0, after_s=16.0))
        _out, err = proc.communicate(timeout=15)
    assert proc.returncode == 0 and "Traceback" not in err, err

    truth = topic(sim_record, "/sim/truth")
    estimates = [(t, m) for t, m in topic(record, "/companion/estimate") if m.confident and m.valid]
    moves = [(t, m) for t, m in topic(record, "/companion/morphology") if m.move]
    arms = topic(record, "/arms/state")  # what the servos report, through the companion's driver

    def true_mass(at: float) -> float:
        return min(truth, key=lambda tm: abs(tm[0] - at))[1].mass_kg

    bare, loaded = true_mass(marks["grab"] - 1.0), true_mass(marks["drop"] - 1.0)
    assert loaded == pytest.approx(bare + PICKUP.mass_kg)
    t_grab = _settled_at(estimates, marks["grab"], marks["drop"], loaded)
    t_drop = _settled_at(estimates, marks["drop"], marks["end"], bare)
    assert t_grab is not None and t_drop is not None, [(round(t - marks["hover"], 1), m.mass_kg) for t, m in estimates]

    # the arms moved for the payload after the grab, and back after the drop
    carry = [m for t, m in moves if marks["grab"] < t < marks["drop"]]
    back = [m for t, m in moves if marks["drop"] < t < marks["end"]]
    before = [m for t, m in moves if t < marks["grab"]]
    assert before and carry and back
    goal_empty, goal_carry, goal_back = (np.asarray(x[-1].theta_deg) for x in (before, carry, back))
    assert np.max(np.abs(goal_carry - goal_empty)) > 10.0  # the payload's optimum is another morphology
    assert np.max(np.abs(goal_back - goal_empty)) < 1.0  # back to the no-payload optimum

    def arms_at(at: float) -> np.ndarray:
        return np.degrees(min(arms, key=lambda tm: abs(tm[0] - at))[1].theta_meas_rad)

    assert np.max(np.abs(arms_at(marks["drop"] - 0.5) - goal_carry)) < 0.5
    assert np.max(np.abs(arms_at(marks["end"] - 0.5) - goal_back)) < 0.5
    print(
        f"\ngrasp: estimate settled {t_grab - marks['grab']:.1f} s after the grab, "
        f"{t_drop - marks['drop']:.1f} s after the drop; carry arms {np.round(goal_carry, 1)} deg"
    )


@pytest.mark.timeout(240)
def test_a_silent_servo_mid_flight_is_held_and_recorded(tmp_path):
    record = tmp_path / "companion.mcap"
    marks: dict = {}
    with sim_bench(tmp_path, payload_mass=1.0, payload_at=(0.0, 0.15), seed=4) as bench:
        with TruthSampler(bench) as truth, companion_process(bench, record) as proc:

            async def fly() -> None:
                link = await VehicleLink.connect(bench.script_url, timeout_s=15)
                async with link:
                    await link.wait_healthy()
                    async with link.flight_guard():
                        await link.arm()
                        await link.takeoff(2.0, timeout_s=15)
                        await link.start_offboard(HOVER_NED_M)
                        await link.sleep(9.0)
                        assert bench.dxl.bus is not None
                        bench.dxl.bus.set_silent(2)  # arm 2's servo stops answering
                        marks["silent"] = time.time()
                        await link.sleep(8.0)
                        marks["end"] = time.time()
                        await link.stop_offboard()
                        await link.land()

            asyncio.run(fly())
        _out, err = proc.communicate(timeout=15)
    assert proc.returncode == 0 and "Traceback" not in err, err
    decisions = topic(record, "/companion/morphology")
    # the companion learns of the fault from the driver, which calls a servo silent after 3 polls
    # in a row without its answer and says so on /arms/servos. On the twin bus (TWIN_BUS_OPTIONS:
    # 50 ms latency, 5 retries) a poll waits out 7 packet timeouts of about 0.1 s, the sync read's
    # and 6 tries alone: 3 polls are 2.1 s (2.06 s measured). A move decided before the companion
    # was told was decided on what it knew; the promise is a hold once it is told, and no move after
    reported_s = next(
        m.timestamp.ToNanoseconds() * 1e-9
        for t, m in topic(record, "/arms/servos")
        if t > marks["silent"] and any(e.silent for e in m.servos)
    )
    held = [(t, m) for t, m in decisions if t > marks["silent"] and "faulted" in m.reason]
    assert held and not held[0][1].move
    noticed_s = held[0][0]
    assert reported_s - marks["silent"] < 4.0
    assert abs(noticed_s - reported_s) < 0.5  # the companion reads the driver's state every step
    assert not [m for t, m in decisions if t >= noticed_s and m.move]
    logs = [m.message for t, m in topic(record, "/log") if t > marks["silent"]]
    assert any("fault" in text for text in logs)
    after = truth.between(marks["silent"], marks["end"])
    assert after and all(s.crashed is None for s in after)
    worst = max(np.linalg.norm(np.subtract(s.true_pos_ned_m, HOVER_NED_M)) for s in after)
    assert worst < 0.3
