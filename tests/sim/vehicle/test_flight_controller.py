"""The controller's maths (eq 15-21), the saturated allocation (eq 22) and the controller models."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bench.model.allocation import allocate_saturated, allocation_matrix, wrench_from_thrusts
from bench.model.control import (
    attitude_error,
    body_z_ned,
    collective_thrust_n,
    desired_attitude,
    desired_force_ned_n,
    limit_tilt,
    quat_from_euler,
    quat_from_rotation,
    quat_integrate,
    quat_mul,
    quat_rotate,
    quat_rotate_inv,
    quat_to_euler,
    rate_control_torque_n_m,
    rate_setpoint_rad_s,
    rotation_matrix,
    yaw_of,
)
from bench.model.geometry import X_CONFIG_RAD
from bench.model.mass import mass_properties
from bench.model.metrics import allocation_for
from bench.model.vehicle import Payload
from bench.sim.vehicle.flight_controller import adaptive_model, conventional_model
from bench.sim.vehicle.param_defs import DEFAULT_PARAMS, INT_PARAMS
from bench.sim.vehicle.vehicle import SimVehicle
from bench.vehicles import load_vehicle

SPEC = load_vehicle()
angles = st.floats(-math.pi, math.pi, allow_nan=False)
tilts = st.floats(-1.2, 1.2, allow_nan=False)


def q_of(roll: float, pitch: float, yaw: float):
    return quat_from_euler(roll, pitch, yaw)


# --- quaternions -------------------------------------------------------------------------------
@given(tilts, tilts, angles)
def test_euler_round_trip_and_rotation_matrix_agree(roll, pitch, yaw):
    q = q_of(roll, pitch, yaw)
    assert np.allclose(quat_to_euler(q), (roll, pitch, yaw), atol=1e-9)
    v = (0.3, -1.2, 2.0)
    assert np.allclose(quat_rotate(q, v), np.array(rotation_matrix(q)) @ v, atol=1e-12)
    assert np.allclose(quat_rotate_inv(q, quat_rotate(q, v)), v, atol=1e-12)
    assert np.allclose(body_z_ned(q), np.array(rotation_matrix(q))[:, 2], atol=1e-12)
    back = quat_from_rotation(rotation_matrix(q))
    assert abs(abs(np.dot(back, q)) - 1.0) < 1e-9
    assert yaw_of(q) == pytest.approx(yaw, abs=1e-9)


def test_frd_ned_conventions():
    # yaw +90 deg: body x (forward) points east
    assert np.allclose(quat_rotate(q_of(0, 0, math.pi / 2), (1, 0, 0)), (0, 1, 0), atol=1e-12)
    # roll right (+): the body z axis (down) swings toward -y (west)... and body y goes down
    assert quat_rotate(q_of(0.1, 0, 0), (0, 1, 0))[2] > 0
    # pitch up (+): the nose rises, body x gets a negative (up) z component
    assert quat_rotate(q_of(0, 0.1, 0), (1, 0, 0))[2] < 0


def test_quat_integrate_is_exact_for_constant_rate():
    q = (1.0, 0.0, 0.0, 0.0)
    for _ in range(1000):
        q = quat_integrate(q, (0.0, 0.0, math.pi / 2), 0.001)
    assert yaw_of(q) == pytest.approx(math.pi / 2, abs=1e-9)


# --- eq (15)-(21) ------------------------------------------------------------------------------
def test_desired_force_is_weight_plus_mass_times_acceleration():
    assert desired_force_ned_n(2.0, (0.0, 0.0, 0.0), 9.81) == (0.0, 0.0, -2.0 * 9.81)
    assert desired_force_ned_n(3.0, (1.0, -2.0, -1.0), 9.81) == pytest.approx((3.0, -6.0, -3.0 * 10.81))


@given(st.floats(-30, 30), st.floats(-30, 30), st.floats(-60, -1), angles)
def test_desired_attitude_points_the_thrust_along_the_force(fx, fy, fz, yaw):
    f = (fx, fy, fz)
    q = desired_attitude(f, yaw)
    thrust_dir = -np.array(body_z_ned(q))
    assert np.allclose(thrust_dir, np.array(f) / np.linalg.norm(f), atol=1e-9)
    # heading (eq 17): body y is perpendicular to x_c = (cos yaw, sin yaw, 0), body x leans along it
    xc = (math.cos(yaw), math.sin(yaw), 0.0)
    assert abs(np.dot(quat_rotate(q, (0.0, 1.0, 0.0)), xc)) < 1e-9
    assert np.dot(quat_rotate(q, (1.0, 0.0, 0.0)), xc) > 0
    # eq (18): aligned, the collective is the force's magnitude
    assert collective_thrust_n(f, q) == pytest.approx(np.linalg.norm(f))


def test_collective_thrust_projects_on_the_current_body_axis():
    f = (0.0, 0.0, -20.0)
    assert collective_thrust_n(f, q_of(math.radians(30), 0, 0)) == pytest.approx(20 * math.cos(math.radians(30)))


@given(st.floats(-50, 50), st.floats(-50, 50), st.floats(-50, 50))
def test_limit_tilt_keeps_the_force_up_and_inside_the_cone(fx, fy, fz):
    tilt = math.radians(35)
    gx, gy, gz = limit_tilt((fx, fy, fz), tilt, 2.0)
    assert -gz >= 2.0 - 1e-12
    assert math.hypot(gx, gy) <= -gz * math.tan(tilt) + 1e-9
    if fz <= -2.0 and math.hypot(fx, fy) <= -fz * math.tan(tilt):
        assert (gx, gy, gz) == pytest.approx((fx, fy, fz))


@given(tilts, tilts, angles)
def test_rate_setpoint_turns_toward_the_desired_attitude_the_short_way(roll, pitch, yaw):
    q = q_of(0.1, -0.2, 0.3)
    q_des = q_of(roll, pitch, yaw)
    err = attitude_error(q, q_des)
    assert np.allclose(quat_mul(q, err), q_des, atol=1e-9) or np.allclose(quat_mul(q, err), -np.array(q_des), atol=1e-9)
    k = (6.0, 6.0, 3.0)
    sp = rate_setpoint_rad_s(err, k)
    neg = rate_setpoint_rad_s(tuple(-c for c in err), k)  # -q is the same rotation
    assert np.allclose(sp, neg)
    # small errors: rate = K * rotation vector
    small = attitude_error(q, quat_mul(q, q_of(0.01, -0.02, 0.015)))
    assert np.allclose(rate_setpoint_rad_s(small, k), (0.06, -0.12, 0.045), rtol=0.02)


def test_rate_control_torque_adds_the_gyroscopic_term():
    j = np.array([[0.03, 0.001, -0.002], [0.001, 0.012, 0.0005], [-0.002, 0.0005, 0.04]])
    w, a = np.array([1.0, -2.0, 3.0]), np.array([10.0, 5.0, -3.0])
    tau = rate_control_torque_n_m(tuple(map(tuple, j)), tuple(w), tuple(a))
    assert np.allclose(tau, j @ a + np.cross(w, j @ w), atol=1e-14)


# --- eq (22): the saturated allocation ----------------------------------------------------------
def _a(theta_deg=(45, 45, 45, 45), payload=Payload(1.0, (0.0, 0.15))):
    theta = np.radians(theta_deg)
    return allocation_for(SPEC, theta, mass_properties(SPEC, theta, payload).cog_body_m)


def test_unsaturated_allocation_is_exact():
    a = _a()
    w = np.array([30.0, 0.3, -0.2, 0.05])
    f = allocate_saturated(a, w, 0.0, 20.0)
    assert np.allclose(f, np.linalg.solve(a, w))
    assert np.allclose(wrench_from_thrusts(a, f), w)


def test_roll_pitch_kept_by_shifting_the_collective():
    a = _a()
    w = np.array([70.0, 1.2, 0.0, 0.0])  # needs one rotor above 20 N at this collective
    assert np.linalg.solve(a, w).max() > 20.0
    f = allocate_saturated(a, w, 0.0, 20.0)
    got = wrench_from_thrusts(a, f)
    assert f.max() <= 20.0 + 1e-12 and f.min() >= -1e-12
    assert got[1:3] == pytest.approx(w[1:3], abs=1e-9)  # roll/pitch exact
    assert got[0] < w[0]  # the collective gave way


def test_yaw_is_cut_first():
    a = _a((45, 45, 45, 45), None)
    w = np.array([40.0, 0.5, 0.5, 2.0])
    f = allocate_saturated(a, w, 0.0, 20.0)
    got = wrench_from_thrusts(a, f)
    assert got[:3] == pytest.approx(w[:3], abs=1e-9)
    assert 0.0 <= got[3] < w[3]
    assert f.max() == pytest.approx(20.0) or f.min() == pytest.approx(0.0)


def test_roll_pitch_scaled_when_no_collective_fits():
    a = _a((45, 45, 45, 45), None)
    w = np.array([20.0, 8.0, 4.0, 0.0])  # more roll/pitch than the rotors can make at all
    f = allocate_saturated(a, w, 0.0, 20.0)
    got = wrench_from_thrusts(a, f)
    assert f.max() <= 20.0 + 1e-9 and f.min() >= -1e-9
    s = got[1] / w[1]
    assert 0.0 < s < 1.0 and got[2] / w[2] == pytest.approx(s, rel=1e-6)  # the direction is kept
    # and it is the largest such scale: 1 % more does not fit any collective
    bigger = np.linalg.solve(a, np.array([0.0, *(1.01 * s * w[1:3]), 0.0]))
    col = np.linalg.inv(a)[:, 0]
    lo = max((0.0 - b) / c for b, c in zip(bigger, col, strict=True))
    hi = min((20.0 - b) / c for b, c in zip(bigger, col, strict=True))
    assert lo > hi


@settings(max_examples=200)
@given(
    st.floats(0, 90),
    st.floats(0, 90),
    st.floats(0, 90),
    st.floats(0, 90),
    st.floats(0, 100),
    st.floats(-6, 6),
    st.floats(-6, 6),
    st.floats(-1, 1),
)
def test_allocation_always_in_range_and_exact_when_feasible(t1, t2, t3, t4, big_f, tx, ty, tz):
    a = _a((t1, t2, t3, t4), None)
    if np.linalg.cond(a) > 1e6:
        return
    w = np.array([big_f, tx, ty, tz])
    f = allocate_saturated(a, w, 0.0, 20.0)
    assert np.all(f >= -1e-9) and np.all(f <= 20.0 + 1e-9)
    exact = np.linalg.solve(a, w)
    if np.all(exact >= 0) and np.all(exact <= 20.0):
        assert np.allclose(f, exact, atol=1e-9)


# --- controller models and parameters ----------------------------------------------------------
def test_default_params_describe_the_x_configuration_without_payload():
    adaptive, conventional = adaptive_model(DEFAULT_PARAMS), conventional_model(SPEC, DEFAULT_PARAMS)
    assert adaptive.mass_kg == pytest.approx(SPEC.total_mass_kg) and conventional.mass_kg == SPEC.total_mass_kg
    assert np.allclose(adaptive.inertia_kg_m2, conventional.inertia_kg_m2)
    assert np.allclose(adaptive.a_inv_rows, conventional.a_inv_rows)
    assert np.allclose(np.linalg.inv(adaptive.a_inv_rows), allocation_for(SPEC, X_CONFIG_RAD, np.zeros(3)))
    assert {"MQ_CTRL_MODE", "COM_DL_LOSS_T", "MPC_USE_HTE"} == INT_PARAMS
    assert DEFAULT_PARAMS["CA_ROTOR0_PX"] > 0 and DEFAULT_PARAMS["CA_ROTOR0_PY"] > 0  # rotor 1 in (+,+)
    assert DEFAULT_PARAMS["CA_ROTOR2_PX"] < 0 and DEFAULT_PARAMS["CA_ROTOR2_PY"] < 0


def test_set_param_rebuilds_the_adaptive_model_and_derives_the_geometry():
    veh = SimVehicle(noise=False)
    assert veh.fc.model.name == "adaptive"
    before = veh.fc.model.a_inv_rows
    assert veh.set_param("MQ_COG_Y", 0.05)
    assert veh.get_param("CA_ROTOR0_PY") == pytest.approx(DEFAULT_PARAMS["CA_ROTOR0_PY"] - 0.05)
    a = allocation_matrix(
        np.array([[veh.get_param(f"CA_ROTOR{n}_PX"), veh.get_param(f"CA_ROTOR{n}_PY"), 0.0] for n in range(4)]),
        SPEC.rotor.yaw_coeff_m,
    )
    assert np.allclose(veh.fc.model.a_inv_rows, np.linalg.inv(a)) and veh.fc.model.a_inv_rows != before
    assert veh.set_param("MQ_ARM1_DEG", 30.0)
    assert veh.get_param("CA_ROTOR0_PX") == pytest.approx(0.06 + 0.134 * math.cos(math.radians(30)))
    assert veh.set_param("CA_ROTOR0_PX", 0.2) and veh.get_param("CA_ROTOR0_PX") == 0.2  # direct override
    assert veh.set_param("MQ_CTRL_MODE", 0) and veh.fc.model.name == "conventional"


@pytest.mark.parametrize(
    "name, value",
    [
        ("NOPE", 1.0),
        ("MQ_MASS", float("nan")),
        ("MQ_MASS", -1.0),
        ("MQ_CTRL_MODE", 0.5),
        ("MQ_CTRL_MODE", 3),
        ("MQ_ARM1_DEG", 120.0),
    ],
)
def test_bad_params_are_refused(name, value):
    veh = SimVehicle(noise=False)
    before = dict(veh.params)
    assert veh.set_param(name, value) is False
    assert dict(veh.params) == before
    assert veh.get_param("NOPE") is None


def test_an_unbuildable_model_keeps_the_previous_one():
    veh = SimVehicle(noise=False)
    model = veh.fc.model
    assert veh.set_param("MQ_JXY", 0.5)  # stored, but J is no longer positive definite
    assert veh.fc.model is model
    assert any("not rebuilt" in text for _, text in veh.pop_events())


def test_controller_argument_sets_the_mode_parameter():
    assert SimVehicle(controller="conventional").get_param("MQ_CTRL_MODE") == 0
    assert SimVehicle(params={"MQ_CTRL_MODE": 0}).fc.model.name == "conventional"
    with pytest.raises(Exception, match="unknown parameter"):
        SimVehicle(params={"NOT_A_PARAM": 1.0})
