"""The simulated vehicle's physics from a plant file, its firmware from the paper's model."""

from __future__ import annotations

import pytest

from bench import shipped
from bench.model.vehicle import Payload, VehicleSpec
from bench.sim.build import build_sim, sim_spec
from bench.sim.vehicle.battery import Battery
from bench.sim.vehicle.vehicle import SimVehicle
from bench.trials.summary import HoldSamples, hold_summary
from bench.vehicles import load_vehicle


def plant(name: str) -> VehicleSpec:
    return load_vehicle(shipped.VEHICLES / f"{name}.toml")


def test_heavier_arms_weigh_what_the_file_says_and_the_firmware_keeps_the_paper() -> None:
    veh = SimVehicle(plant("plant_arms_heavy"), noise=False)
    # plant_arms_heavy.toml: body_kg 1.54, 4 arms of rod 0.052 + tip 0.0975
    assert veh.state.mass_kg == pytest.approx(1.54 + 4 * (0.052 + 0.0975))  # 2.138 kg
    paper = SimVehicle(noise=False)
    assert paper.state.mass_kg == pytest.approx(2.0)
    # the firmware's nominal model and parameter defaults: the paper's 2.0 kg vehicle, not the plant
    assert veh.params["MQ_MASS"] == pytest.approx(2.0)
    assert dict(veh.params) == dict(paper.params)
    veh.set_param("MQ_CTRL_MODE", 0)
    assert veh.fc.model.name == "conventional" and veh.fc.model.mass_kg == pytest.approx(2.0)
    # heavier tips: the true inertia is the plant's, larger than the model's
    assert veh.state.inertia_body_kg_m2[2][2] > paper.state.inertia_body_kg_m2[2][2]


def test_build_sim_builds_the_physics_from_the_plant_and_the_params_from_the_model() -> None:
    sim = build_sim(sim_spec(plant="plant_arms_light", links=(), noise=False))
    assert sim.vehicle.state.mass_kg == pytest.approx(1.54 + 4 * (0.028 + 0.0525))  # 1.862 kg
    assert sim.vehicle.params["MQ_MASS"] == pytest.approx(2.0)
    assert sim.vehicle.model == load_vehicle()


def test_a_payload_hung_below_moves_the_true_cog_down_by_the_parallel_axis_theorem() -> None:
    payload = Payload(1.0, (0.0, 0.15))
    flat = SimVehicle(payload=payload, noise=False).state
    low = SimVehicle(plant("plant_payload_low"), payload=payload, noise=False).state
    # 1 kg at z = 0.03 m under a 2 kg vehicle whose CoG (X configuration) is at the body centre
    assert low.cog_body_m[2] == pytest.approx(1.0 * 0.03 / 3.0)  # 0.01 m below
    assert low.cog_body_m[:2] == pytest.approx(flat.cog_body_m[:2])
    mu = 2.0 * 1.0 / 3.0  # the reduced mass of vehicle and payload
    j_low, j_flat = low.inertia_body_kg_m2, flat.inertia_body_kg_m2
    assert j_low[0][0] - j_flat[0][0] == pytest.approx(mu * 0.03**2)  # + 0.0006 kg m^2
    assert j_low[1][1] - j_flat[1][1] == pytest.approx(mu * 0.03**2)
    assert j_low[2][2] == pytest.approx(j_flat[2][2])
    assert j_low[1][2] == pytest.approx(-mu * 0.15 * 0.03)  # J_yz = -mu dy dz = -0.003 kg m^2
    assert j_low[0][2] == pytest.approx(0.0, abs=1e-12)


def test_the_gripper_hangs_a_picked_up_payload_at_the_plants_height() -> None:
    veh = SimVehicle(plant("plant_payload_low"), noise=False)
    veh.set_pickup(Payload(1.0, (0.0, 0.15)))
    veh.gripper(True)
    assert veh.state.cog_body_m[2] == pytest.approx(1.0 * 0.03 / 3.0)


def test_the_rotor_exponent_sets_the_true_power() -> None:
    spec = plant("plant_exponent_1_45")
    battery = Battery(spec)
    battery.update([5.0, 5.0, 5.0, 5.0], 0.01)
    power_w = 12.0 + 4 * 8.9 * 5.0**1.45  # avionics + 4 rotors at P = gamma f^k, k = 1.45
    assert battery.current_a * battery.voltage_v == pytest.approx(power_w)
    hold = HoldSamples()
    hold.add((0.0, 0.0, -2.0), (0.0, 0.0, -2.0), (5.0, 5.0, 5.0, 5.0), (0.8, 0.8, 0.8, 0.8))
    assert hold_summary(spec, hold)["mean_power_w"] == pytest.approx(4 * 8.9 * 5.0**1.45)
    assert hold_summary(load_vehicle(), hold)["mean_power_w"] == pytest.approx(4 * 8.9 * 5.0**1.5)


def test_the_plants_spread_is_fixed_on_top_of_the_seeded_one() -> None:
    spread = plant("plant_rotor_spread")
    assert SimVehicle(spread, noise=False).body.thrust_scale == (1.03, 1.0, 0.97, 1.0)
    seeded = SimVehicle(seed=4).body.thrust_scale
    both = SimVehicle(spread, seed=4).body.thrust_scale
    assert both == pytest.approx([s * p for s, p in zip(seeded, (1.03, 1.0, 0.97, 1.0), strict=True)])
