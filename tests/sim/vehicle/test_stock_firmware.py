"""The simulated firmware's stock personality: PX4 as it ships, no MQ_* parameter.

What it must do comes from PX4's source: the control allocator reads its parameters only while
disarmed (``ControlAllocator::Run``, PX4 v1.13-v1.15: ``if (_parameter_update_sub.updated() &&
!_armed)``), ``param load`` skips names it does not have (``param_import_callback``), and a
PARAM_SET of an unknown name is answered with "[pm] unknown param: NAME" and no PARAM_VALUE
(``mavlink_parameters.cpp``, v1.14).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.companion.decision import Companion, allocator_geometry, resolve_mode
from bench.devices.vehicle.firmware import MODEL_CONTRACT, firmware_of
from bench.errors import ParamError, UserError
from bench.model.vehicle import Payload
from bench.sim.build import build_sim, sim_spec
from bench.sim.vehicle.param_defs import param_table
from bench.sim.vehicle.vehicle import SimVehicle
from bench.trials.spec import check_spec, parse_trial_spec, sim_spec_for
from bench.vehicles import load_vehicle

SPEC = load_vehicle()


def _fly_to(v: SimVehicle, alt_m: float = 1.5) -> None:
    assert v.arm()[0].value == 0
    assert v.takeoff(alt_m)[0].value == 0
    for _ in range(60):
        v.step(100)
        if v.state.in_air and abs(-v.state.pos_ned_m[2] - alt_m) < 0.1:
            return
    raise AssertionError("did not reach the take-off altitude")


def test_the_stock_parameter_list_is_the_modified_one_without_mq():
    modified, stock = param_table(SPEC), param_table(SPEC, "stock")
    assert not [n for n in stock if n.startswith("MQ_")]
    assert set(modified) - set(stock) == {n for n in modified if n.startswith("MQ_")}
    # the companion's contract is exactly the modified firmware's MQ_* set
    assert {n for n in modified if n.startswith("MQ_")} == MODEL_CONTRACT
    assert firmware_of(modified) == "modified" and firmware_of(stock) == "stock"


def test_stock_has_no_adaptive_controller():
    with pytest.raises(UserError, match="adaptive needs the modified firmware"):
        sim_spec(firmware="stock", controller="adaptive", links=())
    with pytest.raises(ParamError, match="no adaptive controller"):
        SimVehicle(firmware="stock", controller="adaptive")
    assert build_sim(sim_spec(firmware="stock", links=())).vehicle.state.controller == "stock"


def test_a_params_file_with_mq_names_is_skipped_by_stock_and_served_by_modified(tmp_path):
    overlay = tmp_path / "mine.params"
    overlay.write_text("1\t1\tMQ_MASS\t2.5\t9\n1\t1\tMPC_LAND_SPEED\t0.5\t9\n")
    stock = build_sim(sim_spec(firmware="stock", params=overlay, links=()))
    assert "MQ_MASS" not in stock.params and stock.unused_params == ["MQ_MASS"]
    assert stock.vehicle.get_param("MPC_LAND_SPEED") == pytest.approx(0.5)
    modified = build_sim(sim_spec(params=overlay, links=()))
    assert modified.vehicle.get_param("MQ_MASS") == pytest.approx(2.5)


def test_the_allocator_takes_ca_rotor_while_disarmed_and_holds_it_back_while_armed():
    v = build_sim(sim_spec(firmware="stock", noise=False, links=())).vehicle
    x_geometry = v.allocation_rotors_m
    # disarmed: at once
    assert v.set_param("CA_ROTOR0_PX", 0.17)
    assert v.allocation_rotors_m[0][0] == pytest.approx(0.17) and not v.allocation_pending
    assert v.set_param("CA_ROTOR0_PX", x_geometry[0][0])
    _fly_to(v)
    # armed: the parameter changes (its echo says so) but the allocation flies on what it was armed with
    assert v.set_param("CA_ROTOR1_PY", 0.2)
    assert v.get_param("CA_ROTOR1_PY") == pytest.approx(0.2)
    v.step(2000)
    assert v.allocation_rotors_m == x_geometry and v.allocation_pending
    # a rate gain is not the allocator's: PX4's rate controller takes it in flight
    p_before = v.fc.gains.rate_kp_1_s
    assert v.set_param("MC_ROLLRATE_P", 0.1)
    assert v.fc.gains.rate_kp_1_s != p_before
    # after the landing's disarm, the first allocator update takes the held-back geometry
    assert v.land()[0].value == 0
    for _ in range(200):
        v.step(100)
        if not v.state.armed:
            break
    assert not v.state.armed
    v.step(20)
    assert not v.allocation_pending
    assert v.allocation_rotors_m[1][1] == pytest.approx(0.2)


def test_the_modified_firmware_takes_the_model_in_flight():
    v = build_sim(sim_spec(noise=False, links=())).vehicle
    _fly_to(v)
    assert v.set_param("MQ_ARM1_DEG", 30.0)
    # the derived rule rewrote CA_ROTOR0_* and the adaptive allocation took it at once (eq 1)
    assert v.allocation_rotors_m[0][0] == pytest.approx(v.get_param("CA_ROTOR0_PX"))
    assert v.get_param("CA_ROTOR0_PX") == pytest.approx(
        SPEC.body.width_m / 2 + SPEC.arm.length_m * math.cos(math.radians(30)), abs=1e-4
    )


def test_the_companion_against_stock_runs_morph_and_says_so():
    assert resolve_mode("adaptive", "modified") == ("adaptive", None)
    mode, note = resolve_mode("adaptive", "stock")
    assert mode == "morph" and note is not None and "stock PX4" in note
    assert resolve_mode("estimate-only", "stock") == ("estimate-only", None)
    with pytest.raises(ValueError, match="resolve_mode"):
        Companion(SPEC, "adaptive", firmware="stock")


def test_the_geometry_for_the_allocator_is_eq1_minus_the_cog():
    theta = np.radians([70.0, 20.0, 15.0, 80.0])
    payload = Payload(1.0, (0.0, 0.15))
    values = allocator_geometry(SPEC, theta, payload)
    assert set(values) == {f"CA_ROTOR{n}_P{a}" for n in range(4) for a in "XY"}
    # the CoG of eq (13) for the vehicle's masses: all rotor positions move by the same vector
    d, arm = SPEC.body.width_m, SPEC.arm.length_m
    r1 = (d / 2 + arm * math.cos(theta[0]), d / 2 + arm * math.sin(theta[0]))  # eq (1), rotor 1
    r3 = (-d / 2 - arm * math.cos(theta[2]), -d / 2 - arm * math.sin(theta[2]))  # eq (1), rotor 3
    shift = (r1[0] - values["CA_ROTOR0_PX"], r1[1] - values["CA_ROTOR0_PY"])
    assert (r3[0] - values["CA_ROTOR2_PX"], r3[1] - values["CA_ROTOR2_PY"]) == pytest.approx(shift)
    # the payload pulls the CoG toward +y: m_p y_p / m_total at least for the payload's share
    assert shift[1] == pytest.approx(1.0 * 0.15 / (SPEC.total_mass_kg + 1.0), abs=0.02)


def test_trial_specs_fly_the_paper_middle_vehicle_on_stock():
    spec = parse_trial_spec({"vehicle": "morphing-conventional"})
    assert spec.firmware_flown == "stock" and sim_spec_for(spec, links=()).firmware == "stock"
    assert parse_trial_spec({"vehicle": "morphing"}).firmware_flown == "modified"
    on_stock = parse_trial_spec({"vehicle": "morphing", "firmware": "stock"})
    sim = sim_spec_for(on_stock, links=())
    assert sim.firmware == "stock" and sim.controller is None
    with pytest.raises(UserError, match="firmware"):
        check_spec(parse_trial_spec({"firmware": "ardupilot"}))
