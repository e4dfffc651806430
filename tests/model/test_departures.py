"""The controller's departures from the paper's printed eq (15)-(23), pinned at their stated sizes.

Each expectation is written out from the printed formula (closed forms, or the paper's equation in
numpy as printed) and held against the bench's form, so a change to the bench's controller that
silently changes a departure documented in docs/model.md fails here. ``scripts/departures.py``
prints the same measurements as a table; the last test holds it to these numbers.

Frames: the printed eq (15)-(18) in z-up frames (see the script's docstring), the bench's in
NED/FRD, mapped by S = diag(1, -1, -1).
"""

from __future__ import annotations

import cmath
import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from bench.model.allocation import allocate_saturated_rows, allocation_matrix
from bench.model.control import (
    attitude_error,
    body_z_ned,
    collective_thrust_n,
    desired_attitude,
    desired_force_ned_n,
    limit_tilt,
    quat_from_euler,
    quat_from_rotation,
    quat_mul,
    rate_setpoint_rad_s,
    yaw_of,
)
from bench.model.geometry import X_CONFIG_RAD, rotor_positions_body_m
from bench.model.rotor import ideal_gamma, power_w
from bench.sim.vehicle.flight_controller import FlightController, Gains, Limits, conventional_model
from bench.sim.vehicle.param_defs import param_table
from bench.vehicles import load_vehicle

SPEC = load_vehicle()
G = SPEC.gravity_m_s2
M0 = SPEC.total_mass_kg
S = np.diag([1.0, -1.0, -1.0])
E_Z = np.array([0.0, 0.0, 1.0])
PARAMS = {k: d.default for k, d in param_table(SPEC).items()}


def _skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _rz(psi):
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _printed_eq16(f, psi):
    """R_z(psi) (I + [e_z x F^]^2 / (1 + e_z . F^) + [e_z x F^]), eq (16) as printed."""
    fh = np.asarray(f) / np.linalg.norm(f)
    k = _skew(np.cross(E_Z, fh))
    return _rz(psi) @ (np.eye(3) + k @ k / (1.0 + E_Z @ fh) + k)


def _angle_deg(a, b):
    return math.degrees(math.acos(np.clip(np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b), -1.0, 1.0)))


def _conj(q):
    return (q[0], -q[1], -q[2], -q[3])


# --- eq (15) ---------------------------------------------------------------------------------
def test_eq15_bench_scales_the_pid_by_the_mass_where_the_printed_gains_are_fixed():
    k = Gains()
    kp, kd, ki = k.pos_kp_1_s2[0], k.pos_kd_1_s[0], k.pos_ki_1_s3[0]
    # printed: F = Kp e + ... + m g with N/m gains; the same gains tuned at 2 kg are 2/3 as stiff at 3 kg
    e = 0.1
    printed = M0 * kp * e
    bench = desired_force_ned_n(M0 + 1.0, (kp * e, 0.0, 0.0), G)
    assert bench[0] == pytest.approx(1.5 * printed)
    # the loop m s^3 + Kd s^2 + Kp s + Ki: the bench keeps its triple pole at 1.2 rad/s, the printed
    # form's slowest pole falls to 0.67 rad/s at 3 kg (-44 %)
    bench_poles = np.roots([1.0, kd, kp, ki])
    printed_poles = np.roots([1.0, kd * 2 / 3, kp * 2 / 3, ki * 2 / 3])
    assert np.abs(bench_poles) == pytest.approx([1.2, 1.2, 1.2], abs=1e-3)
    assert min(np.abs(printed_poles)) == pytest.approx(0.669, abs=1e-3)


def test_eq15_bench_clamps_the_tilt_at_45_deg_where_the_printed_form_tilts_53():
    assert PARAMS["MPC_TILTMAX_AIR"] == 45.0
    kp = Gains().pos_kp_1_s2[0]
    e = 3.0  # m north of the target, at rest, 2 kg
    f = desired_force_ned_n(M0, (kp * e, 0.0, 0.0), G)
    assert math.degrees(math.atan2(M0 * kp * e, M0 * G)) == pytest.approx(52.876, abs=1e-3)  # printed
    fl = limit_tilt(f, math.radians(45.0), 0.1 * M0 * G)
    assert math.degrees(math.atan2(math.hypot(fl[0], fl[1]), -fl[2])) == pytest.approx(45.0)
    assert 1.0 - math.hypot(fl[0], fl[1]) / (M0 * kp * e) == pytest.approx(1.0 - G / (kp * e))  # -24.3 %
    assert fl[2] == pytest.approx(-M0 * G)  # the vertical has priority


# --- eq (16)-(17) ----------------------------------------------------------------------------
def test_eq16_printed_thrust_axis_is_10_2_deg_off_at_20_deg_tilt_and_psi_30():
    t, psi = math.radians(20.0), math.radians(30.0)
    f_ned = M0 * G / math.cos(t) * np.array([math.sin(t), 0.0, -math.cos(t)])
    printed_axis = _printed_eq16(S @ f_ned, -psi)[:, 2]  # psi about NED's down axis is -psi about up
    expected = math.degrees(math.acos(math.cos(t) ** 2 + math.sin(t) ** 2 * math.cos(psi)))
    assert expected == pytest.approx(10.157, abs=1e-3)
    assert _angle_deg(printed_axis, S @ f_ned) == pytest.approx(expected, abs=1e-9)
    # the bench's thrust axis is F_des exactly
    q = desired_attitude(tuple(f_ned), psi)
    assert _angle_deg(-np.asarray(body_z_ned(q)), f_ned) == pytest.approx(0.0, abs=1e-6)
    # ... and at psi = 0 the printed form agrees with it
    assert _angle_deg(_printed_eq16(S @ f_ned, 0.0)[:, 2], S @ f_ned) == pytest.approx(0.0, abs=1e-6)


def test_eq16_bench_heading_departs_from_px4s_by_3_2_deg_at_the_same_point():
    """The bench builds y_b normal to x_c (Mellinger-Kumar); PX4's bodyzToAttitude x_b normal to y_c."""
    t, psi = math.radians(20.0), math.radians(30.0)
    f_ned = np.array([math.sin(t), 0.0, -math.cos(t)])
    z = -f_ned
    x = np.cross([-math.sin(psi), math.cos(psi), 0.0], z)
    x /= np.linalg.norm(x)
    px4 = quat_from_rotation(tuple(map(tuple, np.column_stack([x, np.cross(z, x), z]))))
    assert math.degrees(yaw_of(px4)) == pytest.approx(30.0, abs=1e-9)
    assert math.degrees(yaw_of(desired_attitude(tuple(f_ned), psi))) - 30.0 == pytest.approx(3.178, abs=1e-3)


def test_eq17_printed_quaternion_is_not_finite_at_a_180_deg_heading_and_the_bench_is():
    r = _rz(math.pi)  # level, heading south: trace -1
    qr = 0.5 * math.sqrt(max(0.0, 1.0 + np.trace(r)))
    assert qr == 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        printed = np.array([qr, r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]) / np.array(
            [1, 4 * qr, 4 * qr, 4 * qr]
        )
    assert not np.all(np.isfinite(printed))
    assert np.abs(quat_from_rotation(tuple(map(tuple, r)))) == pytest.approx([0.0, 0.0, 0.0, 1.0], abs=1e-12)


# --- eq (18) ---------------------------------------------------------------------------------
def test_eq18_bench_thrust_is_cos_of_the_attitude_error_times_the_printed_norm():
    f = (0.0, 0.0, -M0 * G)
    q = quat_from_euler(math.radians(10.0), 0.0, 0.0)
    assert collective_thrust_n(f, q) == pytest.approx(math.cos(math.radians(10.0)) * M0 * G)  # 98.48 %


# --- eq (19)-(20) ----------------------------------------------------------------------------
def test_eq19_printed_world_frame_error_turns_the_rate_command_by_the_heading():
    k = Gains().att_k_1_s[0]
    q_hat = quat_from_euler(0.0, 0.0, math.radians(30.0))
    q_des = quat_mul(q_hat, quat_from_euler(math.radians(10.0), 0.0, 0.0))  # 10 deg about body x
    e_printed = quat_mul(q_des, _conj(q_hat))  # q_des (x) q^*, eq (19)
    w_printed = 2 * k * np.sign(e_printed[0]) * np.asarray(e_printed[1:])  # eq (20), K_a = 2 k
    w_bench = rate_setpoint_rad_s(attitude_error(q_hat, q_des), (k, k, k))
    s5 = math.sin(math.radians(5.0))
    assert w_bench == pytest.approx((2 * k * s5, 0.0, 0.0))
    assert w_printed == pytest.approx(
        2 * k * s5 * np.array([math.cos(math.radians(30)), math.sin(math.radians(30)), 0])
    )
    assert _angle_deg(w_printed, w_bench) == pytest.approx(30.0)  # half the command goes into pitch


def test_eq20_bench_clamps_a_large_error_to_the_rate_limit():
    g = Gains()
    assert g.rate_max_rad_s[0] == 3.8
    q90 = quat_from_euler(math.pi / 2, 0.0, 0.0)
    unclamped = rate_setpoint_rad_s(attitude_error((1.0, 0.0, 0.0, 0.0), q90), g.att_k_1_s)[0]
    assert unclamped == pytest.approx(2 * 7.0 * math.sin(math.pi / 4))  # 9.90 rad/s, the printed form's
    fc = _rate_only_controller(g)
    fc.q_des = q90
    fc.attitude_step((1.0, 0.0, 0.0, 0.0))
    assert fc.rate_sp_rad_s[0] == pytest.approx(3.8)  # -62 %


# --- eq (21) ---------------------------------------------------------------------------------
def _rate_only_controller(gains: Gains) -> FlightController:
    fc = FlightController(
        conventional_model(SPEC, PARAMS), Limits.from_params(PARAMS), gravity_m_s2=G, dt_s=0.001, gains=gains
    )
    fc.frozen = False
    return fc


def _bench_d_response(freq_hz: float) -> complex:
    """The bench's D torque over the printed J Kd d(w_err)/dt for w_x = A sin(2 pi f t), setpoint 0."""
    fc = _rate_only_controller(Gains(rate_kp_1_s=(0.0, 0.0, 0.0), rate_ki_1_s2=(0.0, 0.0, 0.0)))
    jxx, kd, amp, w, dt = fc.model.inertia_kg_m2[0][0], Gains().rate_kd[0], 1e-3, 2 * math.pi * freq_hz, 0.001
    t = np.arange(round(40 / freq_hz / dt)) * dt
    tau = []
    for ti in t:
        fc.rate_step((amp * math.sin(w * ti), 0.0, 0.0))
        tau.append(fc.torque_des_n_m[0])
    keep = t >= t[-1] / 2
    c, s = np.linalg.lstsq(np.column_stack([np.cos(w * t[keep]), np.sin(w * t[keep])]), np.asarray(tau)[keep])[0]
    return complex(c, -s) / (-jxx * kd * amp * w)


@pytest.mark.parametrize(("freq_hz", "gain", "phase_deg"), [(10.0, 0.940, -20.0), (30.0, 0.676, -47.7)])
def test_eq21_bench_derivative_is_low_passed_at_30_hz(freq_hz, gain, phase_deg):
    # written out: backward difference at 1 kHz, then a first-order low pass with tau = 1 / (2 pi 30 Hz)
    dt, tau_d = 0.001, 1 / (2 * math.pi * 30.0)
    alpha = dt / (dt + tau_d)
    z1 = cmath.exp(-1j * 2 * math.pi * freq_hz * dt)
    h = alpha * (1 - z1) / dt / (1 - (1 - alpha) * z1) / (1j * 2 * math.pi * freq_hz)  # over d/dt (printed)
    assert abs(h) == pytest.approx(gain, abs=1e-3)
    assert math.degrees(cmath.phase(h)) == pytest.approx(phase_deg, abs=0.1)
    measured = _bench_d_response(freq_hz)
    assert abs(measured) == pytest.approx(abs(h), rel=1e-3)
    assert math.degrees(cmath.phase(measured)) == pytest.approx(math.degrees(cmath.phase(h)), abs=0.2)


def test_eq21_bench_derivative_does_not_kick_on_a_setpoint_step():
    fc = _rate_only_controller(Gains(rate_kp_1_s=(0.0, 0.0, 0.0), rate_ki_1_s2=(0.0, 0.0, 0.0)))
    fc.rate_step((0.0, 0.0, 0.0))
    fc.rate_sp_rad_s = (1.0, 0.0, 0.0)  # a 1 rad/s step
    fc.rate_step((0.0, 0.0, 0.0))
    assert fc.torque_des_n_m[0] == 0.0
    printed_kick = fc.model.inertia_kg_m2[0][0] * Gains().rate_kd[0] * 1.0 / 0.001  # J Kd de/dt for one tick
    assert printed_kick == pytest.approx(3.44, abs=0.01)


# --- eq (22) ---------------------------------------------------------------------------------
def _x_allocation():
    r = rotor_positions_body_m(X_CONFIG_RAD, SPEC.body.width_m, SPEC.arm.length_m)
    km = np.asarray(SPEC.rotor.spin_signs, dtype=float) * SPEC.rotor.torque_per_thrust_m
    a = allocation_matrix(r, km)
    return a, [list(row) for row in np.linalg.inv(a)]


def test_eq22_saturating_allocation_is_a_inverse_t_when_nothing_saturates():
    a, rows = _x_allocation()
    w = np.array([M0 * G, 0.5, -0.3, 0.05])
    assert allocate_saturated_rows(rows, list(w), 0.0, 20.0) == pytest.approx(np.linalg.solve(a, w), abs=1e-12)


def test_eq22_with_a_rotor_below_zero_bench_keeps_the_roll_the_clipped_printed_form_loses_12_pct():
    a, rows = _x_allocation()
    y0 = SPEC.body.width_m / 2 + SPEC.arm.length_m * math.sin(math.pi / 4)  # every rotor's |y| at X
    hover, tau = M0 * G, 4.0
    d = tau / (4 * y0)  # printed: f = hover/4 -+ d (rotors 1, 2 at y > 0 lose, 3, 4 gain)
    printed = np.linalg.solve(a, [hover, tau, 0.0, 0.0])
    assert printed == pytest.approx([hover / 4 - d, hover / 4 - d, hover / 4 + d, hover / 4 + d])
    assert printed.min() == pytest.approx(-1.557, abs=1e-3)
    clipped = a @ np.clip(printed, 0.0, 20.0)
    assert clipped[1] == pytest.approx(2 * y0 * (hover / 4 + d))  # 3.52 N m, -12 %
    assert clipped[1] == pytest.approx(3.518, abs=1e-3)
    bench = a @ np.asarray(allocate_saturated_rows(rows, [hover, tau, 0.0, 0.0], 0.0, 20.0))
    assert bench[1] == pytest.approx(tau)  # roll whole
    assert bench[0] == pytest.approx(4 * d)  # the collective rises until rotors 1, 2 sit at 0: 25.8 N (+32 %)


# --- eq (23) ---------------------------------------------------------------------------------
def test_eq23_8_9_is_the_combined_coefficient_gamma_over_sqrt_2_rho_s():
    area = math.pi * 0.0889**2
    assert math.pi * SPEC.rotor.disk_radius_m**2 == pytest.approx(area)
    assert ideal_gamma(1.225, area) == pytest.approx(1 / math.sqrt(2 * 1.225 * area))
    gamma = 8.9 * math.sqrt(2 * 1.225 * area)  # eq (3)'s loss factor implied by eq (23)
    assert gamma == pytest.approx(2.195, abs=1e-3)
    # the bench's gamma_w_per_n1_5 is the combined 8.9: its power is eq (3) as printed with gamma = 2.195
    assert SPEC.rotor.gamma_w_per_n1_5 == 8.9
    f = 4.905
    assert power_w(f, SPEC.rotor.gamma_w_per_n1_5) == pytest.approx(gamma * math.sqrt(f**3 / (2 * 1.225 * area)))


# --- the script prints these numbers --------------------------------------------------------
def test_departures_script_measures_the_pinned_sizes():
    path = Path(__file__).resolve().parents[2] / "scripts" / "departures.py"
    spec = importlib.util.spec_from_file_location("departures", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # its dataclass resolves its annotations through sys.modules
    try:
        spec.loader.exec_module(mod)
    finally:
        del sys.modules[spec.name]
    sizes = {row.eq: s for row, s in mod.measure()}
    assert sizes["15"]["slow_pole_printed_rad_s"] == pytest.approx(0.669, abs=1e-3)
    assert sizes["16"]["thrust_axis_off_deg"] == pytest.approx(10.157, abs=1e-3)
    assert sizes["16"]["bench_heading_error_deg"] == pytest.approx(3.178, abs=1e-3)
    assert sizes["18"]["ratio"] == pytest.approx(0.9848, abs=1e-4)
    assert sizes["19-20"]["axis_off_deg"] == pytest.approx(30.0)
    assert sizes["21"]["d_gain_30hz"] == pytest.approx(0.676, abs=1e-3)
    assert sizes["22"]["clipped_roll_n_m"] == pytest.approx(3.518, abs=1e-3)
    assert sizes["23"]["paper_gamma"] == pytest.approx(2.195, abs=1e-3)
