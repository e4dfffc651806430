"""The paper's method on stock PX4, end to end: 1 kg unknown to the firmware at (0, +0.15 m), two flights.

The simulated autopilot runs the ``stock`` personality (no ``MQ_*`` parameter; its allocator takes
``CA_ROTOR*`` only while disarmed, as PX4's ``ControlAllocator::Run``). The companion is ``bench
companion --mode adaptive --push-geometry-on-land`` in a process of its own, on its own MAVLink
endpoint and the Dynamixel twin's pty; the flights go through MAVSDK. What the test expects comes
from outside the companion: the simulator's truth (the arms it measured, its CoG), eq (1) written
out for the rotor positions, the model's hover thrusts and power at those arms with the true payload
(``bench.model.metrics``), and the solver's optimum for the true payload (checked against a brute
force in tests/model).
"""

from __future__ import annotations

import asyncio
import math
import time

import numpy as np
import pytest

from bench.model.metrics import evaluate
from bench.model.morphology import optimal_morphology
from bench.model.vehicle import Payload
from bench.vehicles import load_vehicle
from tests.companion.conftest import TruthSampler, companion_process, mean_thrusts, sim_bench, topic
from tests.companion.test_companion_hover import _hover

SPEC = load_vehicle()
PAYLOAD = Payload(1.0, (0.0, 0.15))
GEOMETRY = tuple(f"CA_ROTOR{n}_P{a}" for n in range(4) for a in "XY")


def rotors_eq1(theta_rad) -> np.ndarray:
    """Eq (1) as printed (body FRD, m)."""
    d, arm = SPEC.body.width_m, SPEC.arm.length_m
    t1, t2, t3, t4 = theta_rad
    return np.array(
        [
            (d / 2 + arm * math.cos(t1), d / 2 + arm * math.sin(t1)),
            (-d / 2 - arm * math.sin(t2), d / 2 + arm * math.cos(t2)),
            (-d / 2 - arm * math.cos(t3), -d / 2 - arm * math.sin(t3)),
            (d / 2 + arm * math.sin(t4), -d / 2 - arm * math.cos(t4)),
        ]
    )


def allocator_view(vehicle):
    """What the vehicle's parameters say of the geometry and what its allocation flies, and whether it is armed."""
    return vehicle.state.armed, {k: vehicle.params[k] for k in GEOMETRY}, vehicle.allocation_rotors_m


def _wait_for(check, timeout_s: float) -> bool:
    end = time.time() + timeout_s
    while time.time() < end:
        if check():
            return True
        time.sleep(0.1)
    return False


@pytest.mark.timeout(300)
def test_stock_px4_morphs_in_flight_and_takes_the_geometry_between_flights(tmp_path):
    record = tmp_path / "companion.mcap"
    first: dict = {}
    second: dict = {}
    opts = {"payload_mass": PAYLOAD.mass_kg, "payload_at": PAYLOAD.pos_body_m, "seed": 3, "firmware": "stock"}
    with sim_bench(tmp_path, **opts) as bench:
        vehicle = bench.sitl.vehicle
        names_at_start = [e.name for e in bench.sitl.server.params.entries()]
        boot_geometry = {k: vehicle.params[k] for k in GEOMETRY}
        boot_allocation = vehicle.allocation_rotors_m
        extra = ("--push-geometry-on-land",)
        with TruthSampler(bench) as truth, companion_process(bench, record, "adaptive", extra) as proc:
            with TruthSampler(bench, 10.0, read=lambda: allocator_view(vehicle)) as watch:
                asyncio.run(_hover(bench.script_url, 22.0, first))
            armed_in_first = [(params, allocation) for _t, (armed, params, allocation) in watch.samples if armed]
            # landed, disarmed: the companion hands the allocator the geometry, which stock PX4 takes now
            pushed = _wait_for(lambda: any(vehicle.params[k] != boot_geometry[k] for k in GEOMETRY), 15.0)
            assert pushed, "no geometry push after the landing"
            assert _wait_for(lambda: not vehicle.allocation_pending, 2.0)
            time.sleep(1.0)  # the rest of the push's echoes
            after_push = {k: vehicle.params[k] for k in GEOMETRY}
            allocation_after_push = vehicle.allocation_rotors_m
            state_on_ground = vehicle.state
            asyncio.run(_hover(bench.script_url, 12.0, second))
        names_at_end = [e.name for e in bench.sitl.server.params.entries()]
        _out, err = proc.communicate(timeout=15)
    assert proc.returncode == 0, err
    assert "Traceback" not in err

    # the companion said, in one line, that stock PX4 cannot take the adaptive model and what it does
    notes = [line for line in err.splitlines() if "lists no MQ_* parameters" in line]
    assert len(notes) == 1 and "mode morph instead" in notes[0]
    assert not any(name.startswith("MQ_") for name in names_at_start)
    assert names_at_end == names_at_start  # nothing added by a push
    pushes = [m.text for _t, m in topic(record, "/companion/params")]
    assert pushes and not any(name.startswith("MQ_") for name in pushes)

    # first flight: the arms morphed in flight ...
    moves = [m for _t, m in topic(record, "/companion/morphology") if m.move]
    assert moves
    hold1 = truth.between(first["end_hold"] - 5.0, first["end_hold"])
    theta1 = np.asarray(hold1[-1].theta_meas_rad)
    assert np.max(np.abs(np.degrees(theta1) - 45.0)) > 20.0
    # ... while the allocator kept the armed geometry: CA_ROTOR* unchanged while armed, the X allocation
    assert len(armed_in_first) > 100
    for params, allocation in armed_in_first:
        assert params == boot_geometry
        assert allocation == boot_allocation
    # and the rotors gave the thrusts the morphed vehicle needs in steady hover (four rotors, four
    # balance equations: eq (4-6) at the measured arms with the true payload), whatever the allocator
    # believes; its wrong geometry is carried by the rate loop's integrators
    f1 = mean_thrusts(hold1)
    f1_model = np.asarray(evaluate(SPEC, theta1, PAYLOAD).thrust_n)
    assert np.max(np.abs(f1 - f1_model) / f1_model) < 0.03

    # between the flights: the pushed geometry is eq (1) at the measured arms minus the true CoG
    theta_ground = np.asarray(state_on_ground.theta_meas_rad)
    expected = rotors_eq1(theta_ground) - np.asarray(state_on_ground.cog_body_m[:2])
    for n in range(4):
        assert after_push[f"CA_ROTOR{n}_PX"] == pytest.approx(expected[n, 0], abs=0.004)
        assert after_push[f"CA_ROTOR{n}_PY"] == pytest.approx(expected[n, 1], abs=0.004)
        assert allocation_after_push[n] == pytest.approx(
            (after_push[f"CA_ROTOR{n}_PX"], after_push[f"CA_ROTOR{n}_PY"]), abs=1e-6
        )

    # second flight: nearly equal thrusts and the true hover power within 0.5 % of the true optimum's
    hold2 = truth.between(second["end_hold"] - 5.0, second["end_hold"])
    f2 = mean_thrusts(hold2)
    theta2 = np.asarray(hold2[-1].theta_meas_rad)
    best = optimal_morphology(SPEC, PAYLOAD)
    reached_w = float(evaluate(SPEC, theta2, PAYLOAD).power_w)
    assert f2.max() / f2.min() < 1.05
    assert reached_w <= float(best.figures.power_w) * 1.005
    print(
        f"\nstock PX4: flight 1 spread {f1.max() / f1.min():.4f} (model {f1_model.max() / f1_model.min():.4f}), "
        f"arms {np.round(np.degrees(theta1), 1)} deg; pushed {after_push}; flight 2 spread "
        f"{f2.max() / f2.min():.4f}, power {reached_w:.1f} W vs optimum {float(best.figures.power_w):.1f} W"
    )
