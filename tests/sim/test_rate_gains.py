"""The rate-loop gains as PX4 parameters (MC_ROLLRATE_P ...), the airframe scale and the two gain sets.

Expected numbers are worked out here from PX4's published defaults
(PX4-Autopilot src/modules/mc_rate_control/mc_rate_control_params.c) and the airframe written out,
not taken from bench.sim.vehicle.gain_sets.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pymavlink.dialects.v20.common as M
import pytest

from bench.connect import _sim_spec
from bench.devices.uri import parse
from bench.devices.vehicle import param_codec
from bench.errors import BadConnectionString, ParamError, UserError
from bench.model.geometry import X_CONFIG_RAD
from bench.model.mass import mass_properties
from bench.model.vehicle import Payload
from bench.sim.build import OPTIONS, build_sim, sim_spec
from bench.sim.lockstep import run_lockstep
from bench.sim.vehicle.flight_controller import Gains
from bench.sim.vehicle.vehicle import SimVehicle
from bench.vehicles import load_vehicle
from tests.sim.mavlink.test_server import Harness, texts

SPEC = load_vehicle()
J = mass_properties(SPEC, X_CONFIG_RAD).inertia_body_kg_m2
#: rotor arm of the X on each body axis: d/2 + l cos 45 deg
ARM_M = 0.120 / 2 + 0.134 * math.cos(math.radians(45.0))
#: PX4's normalized allocation of an X: a unit roll/pitch command moves each of the four actuators
#: by sqrt(2)/2 of full thrust (20 N), a unit yaw command by 1; torque per unit over the inertia
S_RP = 4 * (math.sqrt(2) / 2) * 20.0 * ARM_M / J[0, 0]
S_YAW = 4 * 20.0 * 0.016 / J[2, 2]
#: PX4's defaults: (P, I, D, K, INT_LIM), roll, pitch, yaw
PX4 = ((0.15, 0.2, 0.003, 1.0, 0.30), (0.15, 0.2, 0.003, 1.0, 0.30), (0.2, 0.1, 0.0, 1.0, 0.30))


def test_the_scale_is_the_derivation_in_the_docstring():
    assert abs(S_RP - 763.955) < 1e-3 and abs(S_YAW - 58.198) < 1e-3
    assert SimVehicle().rate_scale == pytest.approx((S_RP, S_RP, S_YAW), rel=1e-12)


def test_default_parameters_give_exactly_todays_gains_also_through_the_params_file():
    todays = dict(
        rate_kp_1_s=(25.0, 25.0, 10.0),
        rate_ki_1_s2=(150.0, 150.0, 10.0),
        rate_kd=(0.3, 0.3, 0.0),
        rate_int_limit_rad_s2=(150.0, 150.0, 40.0),
    )
    for gains in (SimVehicle().fc.gains, build_sim(sim_spec(links=())).vehicle.fc.gains):
        assert gains == Gains()
        for field, value in todays.items():
            assert getattr(gains, field) == value, field  # to the digit


def test_px4_set_is_pxs_defaults_through_the_airframe_scale():
    gains = build_sim(sim_spec(links=(), gains="px4")).vehicle.fc.gains
    for axis, (s, (p, i, d, k, lim)) in enumerate(zip((S_RP, S_RP, S_YAW), PX4, strict=True)):
        assert gains.rate_kp_1_s[axis] == pytest.approx(s * k * p, rel=1e-5)
        assert gains.rate_ki_1_s2[axis] == pytest.approx(s * k * i, rel=1e-5)
        assert gains.rate_kd[axis] == pytest.approx(s * k * d, rel=1e-5, abs=1e-12)
        assert gains.rate_int_limit_rad_s2[axis] == pytest.approx(s * lim, rel=1e-5)
    # PX4's ratios: I/P = 4/3 (roll, pitch) and 1/2 (yaw), D/P = 0.02 s
    assert gains.rate_ki_1_s2[0] / gains.rate_kp_1_s[0] == pytest.approx(0.2 / 0.15, rel=1e-5)
    assert gains.rate_ki_1_s2[2] / gains.rate_kp_1_s[2] == pytest.approx(0.5, rel=1e-5)
    assert gains.rate_kd[1] / gains.rate_kp_1_s[1] == pytest.approx(0.02, rel=1e-5)
    # the other loops are the bench's
    assert gains.att_k_1_s == Gains().att_k_1_s and gains.pos_kp_1_s2 == Gains().pos_kp_1_s2


def test_the_bench_i50_set_is_the_bench_with_the_earlier_roll_and_pitch_integral():
    early = build_sim(sim_spec(links=(), gains="bench-i50")).vehicle.fc.gains
    assert early.rate_ki_1_s2 == (50.0, 50.0, 10.0)  # 50 rad/s^2 per rad/s, the value before the retune
    assert (early.rate_kp_1_s, early.rate_kd, early.rate_int_limit_rad_s2) == (
        Gains().rate_kp_1_s,
        Gains().rate_kd,
        Gains().rate_int_limit_rad_s2,
    )


def test_a_params_file_wins_over_the_gain_set_for_the_names_it_sets(tmp_path):
    f = tmp_path / "tuned.params"
    f.write_text("1\t1\tMC_ROLLRATE_P\t0.1\t9\n1\t1\tMC_ROLLRATE_K\t2.0\t9\n")
    sim = build_sim(sim_spec(links=(), gains="px4", params=f))
    gains = sim.vehicle.fc.gains
    assert gains.rate_kp_1_s[0] == pytest.approx(S_RP * 2.0 * 0.1, rel=1e-5)
    assert gains.rate_ki_1_s2[0] == pytest.approx(S_RP * 2.0 * 0.2, rel=1e-5)  # K scales the set's I too
    assert gains.rate_int_limit_rad_s2[0] == pytest.approx(S_RP * 0.30, rel=1e-5)  # not K
    assert gains.rate_kp_1_s[1] == pytest.approx(S_RP * 0.15, rel=1e-5)  # px4 where the file is silent
    assert sim.params.get("MC_ROLLRATE_P").value == pytest.approx(0.1)  # served as the vehicle has it


def test_param_set_over_mavlink_changes_the_roll_kp_in_flight_and_keeps_the_integrator():
    h = Harness()
    try:
        veh = h.vehicle
        assert veh.arm()[0].name == "ACCEPTED" and veh.takeoff(2.0)[0].name == "ACCEPTED"
        veh.step(3000)
        veh.grasp(Payload(0.5, (0.0, 0.10)))  # an offset payload: the roll integral carries its torque
        veh.step(3000)
        before = list(veh.fc._rate_int)
        assert abs(before[0]) > 10.0  # rad/s^2
        got = h.exchange(M.MAVLink_param_set_message(1, 1, b"MC_ROLLRATE_P", 0.05, param_codec.REAL32))
        assert veh.fc.gains.rate_kp_1_s[0] == pytest.approx(0.05 * S_RP, rel=1e-5)
        assert veh.fc.gains.rate_kp_1_s[1] == 25.0  # pitch untouched
        assert any(m.get_type() == "PARAM_VALUE" and m.param_id == "MC_ROLLRATE_P" for m in got)
        # PX4 keeps the integral on a gain change: the tick of the exchange added one step at most
        assert veh.fc._rate_int[0] == pytest.approx(before[0], rel=0.01)
        # out of PX4's range: refused, old value kept, a STATUSTEXT naming the parameter and the range
        got = h.exchange(M.MAVLink_param_set_message(1, 1, b"MC_ROLLRATE_P", 0.9, param_codec.REAL32))
        assert veh.fc.gains.rate_kp_1_s[0] == pytest.approx(0.05 * S_RP, rel=1e-5)
        assert "param MC_ROLLRATE_P rejected: 0.9 outside [0.01, 0.5]" in "".join(texts(got))  # 50-char chunks
    finally:
        h.close()


@pytest.mark.parametrize(
    ("name", "value", "fragment"),
    [
        ("MC_ROLLRATE_P", 0.9, "MC_ROLLRATE_P: 0.9 outside [0.01, 0.5]"),
        ("MC_PITCHRATE_K", 0.0, "MC_PITCHRATE_K: 0 outside [0.01, 5]"),
        ("MC_ROLLRATE_D", 0.02, "MC_ROLLRATE_D: 0.02 outside [0, 0.01]"),
        ("MC_YAWRATE_I", -1.0, "MC_YAWRATE_I: -1 below the minimum 0"),
        ("MC_RR_INT_LIM", -0.1, "MC_RR_INT_LIM: -0.1 below the minimum 0"),
    ],
)
def test_bad_values_are_refused_with_one_line_naming_the_parameter(tmp_path, name, value, fragment):
    with pytest.raises(ParamError) as err:
        SimVehicle(params={name: value})
    assert str(err.value) == fragment
    veh = SimVehicle()
    assert not veh.set_param(name, value) and veh.fc.gains == Gains()
    f = tmp_path / "bad.params"
    f.write_text(f"1\t1\t{name}\t{value}\t9\n")
    with pytest.raises(ParamError, match=name) as err:
        build_sim(sim_spec(links=(), params=f))
    assert "\n" not in str(err.value)


def test_the_gain_set_is_an_option_of_the_spec_the_cli_and_sim_urls():
    assert "gains" in OPTIONS
    with pytest.raises(UserError, match="gains must be one of bench, bench-i50, px4, got 'nope'") as err:
        sim_spec(gains="nope")
    assert err.value.field == "gains"
    with pytest.raises(UserError, match="--gains") as err:
        sim_spec(gains="nope", label=lambda o: "--" + o)
    assert _sim_spec(parse("sim://?gains=px4")).gains == "px4"
    assert _sim_spec(parse("sim://")).gains == "bench"
    with pytest.raises(BadConnectionString, match="gains") as bad:
        _sim_spec(parse("sim://?gains=nope"))
    assert bad.value.field == "gains"


def _takeoff_tilt_deg(gains: str, seed: int, **params: float) -> tuple[str | None, float]:
    """The fixed X, conventional controller, 1 kg at (0, 0.20) m: takeoff to 2 m, 6 s; crash, largest tilt."""
    veh = build_sim(
        sim_spec(
            vehicle="fixed",
            controller="conventional",
            payload_mass=1.0,
            payload_at=(0.0, 0.20),
            seed=seed,
            gains=gains,
            links=(),
        )
    ).vehicle
    for name, value in params.items():
        assert veh.set_param(name, value), name
    veh.step(500)
    assert veh.arm()[0].name == "ACCEPTED" and veh.takeoff(2.0)[0].name == "ACCEPTED"
    tilt = [0.0]

    def sample(t_s: float, v: SimVehicle) -> None:
        tilt[0] = max(tilt[0], float(np.degrees(v.body.tilt_rad)))

    result = run_lockstep(veh, 6.0, script=sample)
    return result.crashed, tilt[0]


def test_takeoff_with_1_kg_at_20_cm_bench_integral_holds_50_tips_px4_holds_flatter():
    """docs/sim.md "Rate gains": seed 0 of the measurement (seeds 0-2 there)."""
    crashed, bench_tilt = _takeoff_tilt_deg("bench", 0)
    assert crashed is None and 30.0 < bench_tilt < 40.0
    i50 = 50.0 / S_RP  # the bench's earlier roll/pitch integral, 50 rad/s^2 per rad/s
    crashed, _ = _takeoff_tilt_deg("bench", 0, MC_ROLLRATE_I=i50, MC_PITCHRATE_I=i50)
    assert crashed is not None and "tilt" in crashed
    crashed, px4_tilt = _takeoff_tilt_deg("px4", 0)
    assert crashed is None and px4_tilt < 15.0


def test_bench_sim_gains_flag_refuses_an_unknown_set_in_one_line():
    for args, fragment in ((["--gains", "nope"], "error: --gains must be one of bench, bench-i50, px4, got 'nope'"),):
        run = subprocess.run(
            [sys.executable, "-m", "bench.cli", "sim", *args], capture_output=True, text=True, timeout=60
        )
        assert run.returncode == 2 and run.stderr.strip() == fragment, run.stderr
