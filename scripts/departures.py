"""The controller's departures from the paper, eq (15)-(23): the printed form beside the bench's, measured.

    python scripts/departures.py

prints one Markdown row per equation (operating point, printed form, bench's form, size of the
difference), then why the bench departs, citing the PX4 source it follows.

For each equation the paper's form is written out here in numpy exactly as printed (Kim et al.,
§IV-B-C and eq 23), the bench's form is the one the simulated firmware runs (``bench.model.control``,
``bench.model.allocation``, ``bench.sim.vehicle.flight_controller``), and the script prints the size
of the difference at a stated operating point. docs/model.md's departures table quotes these
numbers; tests/model/test_departures.py pins them.

Frames. The paper's §II sets the body z axis down and the thrust along -z_body (eq 4), but eq (15)-
(18) are self-consistent only in the frames of the controller they take from (Brescianini, Hehn,
D'Andrea 2013): inertial z up, body z along the thrust, F_des the thrust vector and ``m g`` the
weight's compensation m g e_z. Read in NED/FRD instead, eq (16) would put body z (down) along
F_des, so the thrust would point away from it (180 deg). The printed forms are therefore evaluated
in z-up frames, and the bench's NED/FRD quantities are mapped there by the 180 deg rotation about
x, S = diag(1, -1, -1) (a heading psi about NED's down axis is -psi about the up axis). Eq (19)-(22)
do not depend on that choice: they are evaluated in the bench's frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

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
    rotation_matrix,
    yaw_of,
)
from bench.model.geometry import X_CONFIG_RAD, rotor_positions_body_m
from bench.model.mass import mass_properties
from bench.model.rotor import ideal_gamma
from bench.sim.vehicle.flight_controller import FlightController, Gains, Limits, conventional_model
from bench.sim.vehicle.param_defs import param_table
from bench.vehicles import load_vehicle

SPEC = load_vehicle()
G = SPEC.gravity_m_s2
M_NOMINAL_KG = SPEC.total_mass_kg
GAINS = Gains()
DT_S = 0.001  # the rate loop's period (1 kHz)
#: NED/FRD -> z-up frames (180 deg about x)
S = np.diag([1.0, -1.0, -1.0])
E_Z = np.array([0.0, 0.0, 1.0])


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _rz(psi_rad: float) -> np.ndarray:
    c, s = math.cos(psi_rad), math.sin(psi_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _d(x: float) -> str:
    """A signed angle to 0.01, without a '-0.00'."""
    return f"{round(x, 2) + 0.0:+.2f}"


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    c = float(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)))
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


# --- the paper's forms, as printed (z-up frames for eq 15-18) --------------------------------
def printed_eq15_force_n(kp: float, kd: float, ki: float, e_p, e_v, e_int, mass_kg: float) -> np.ndarray:
    """F_des^I = K_p,p p_err + K_d,p p_err_dot + K_i,p int p_err dt + m g, eq (15) (z up, g = g e_z)."""
    return kp * np.asarray(e_p) + kd * np.asarray(e_v) + ki * np.asarray(e_int) + mass_kg * G * E_Z


def printed_eq16_r_des(f_des: np.ndarray, psi_des_rad: float) -> np.ndarray:
    """R_des^IB = R_z(psi_des) (I_3 + [e_z x F^]_x^2 / (1 + e_z . F^) + [e_z x F^]_x), eq (16)."""
    f_hat = np.asarray(f_des, dtype=float) / np.linalg.norm(f_des)
    k = _skew(np.cross(E_Z, f_hat))
    return _rz(psi_des_rad) @ (np.eye(3) + k @ k / (1.0 + E_Z @ f_hat) + k)


def printed_eq17_quat(r: np.ndarray) -> np.ndarray:
    """q_r = sqrt(1 + R11 + R22 + R33) / 2, q_i = (R32 - R23) / (4 q_r), ..., eq (17)."""
    qr = 0.5 * math.sqrt(max(0.0, 1.0 + r[0, 0] + r[1, 1] + r[2, 2]))
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.float64(4.0 * qr)
        return np.array([qr, (r[2, 1] - r[1, 2]) / d, (r[0, 2] - r[2, 0]) / d, (r[1, 0] - r[0, 1]) / d])


def printed_eq18_thrust_n(f_des: np.ndarray) -> float:
    """F_z,des^B = ||F_des^I||, eq (18)."""
    return float(np.linalg.norm(f_des))


def printed_eq19_error(q_des, q_hat) -> np.ndarray:
    """q_err = q_des^IB (x) q_hat^IB*, eq (19)."""
    w, x, y, z = q_hat
    return np.asarray(quat_mul(tuple(q_des), (w, -x, -y, -z)))


def printed_eq20_rates(q_err: np.ndarray, k_a: float) -> np.ndarray:
    """omega_des = K_a sign(q_w,err) q_v,err, eq (20)."""
    return k_a * np.sign(q_err[0]) * np.asarray(q_err[1:])


def printed_eq22_thrusts(a: np.ndarray, wrench: np.ndarray) -> np.ndarray:
    """mu Omega = A^-1 [F_z,des, M_x, M_y, M_z]^T, eq (22), times mu: the rotor thrusts, unsaturated."""
    return np.linalg.inv(a) @ np.asarray(wrench, dtype=float)


def px4_body_z_to_attitude(body_z_ned, yaw_rad: float):
    """PX4's ControlMath::bodyzToAttitude (NED/FRD): x_b = y_C x z_b with y_C = (-sin psi, cos psi, 0)."""
    z = np.asarray(body_z_ned, dtype=float) / np.linalg.norm(body_z_ned)
    x = np.cross([-math.sin(yaw_rad), math.cos(yaw_rad), 0.0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return quat_from_rotation(tuple(map(tuple, np.column_stack([x, y, z]))))


# --- the measurements ------------------------------------------------------------------------
@dataclass(frozen=True)
class Row:
    eq: str
    point: str
    printed: str
    bench: str
    size: str


def eq15() -> tuple[Row, dict[str, float]]:
    """Mass scaling and the tilt clamp: gains of the bench's acceleration PID, printed gains tuned at 2 kg."""
    kp, kd, ki = GAINS.pos_kp_1_s2[0], GAINS.pos_kd_1_s[0], GAINS.pos_ki_1_s3[0]
    m_fly = M_NOMINAL_KG + 1.0
    # printed: the gains in N/m are fixed (tuned as m0 kp at 2 kg); the loop is m s^3 = -(Kd s^2 + Kp s + Ki)
    poles_printed = np.roots([1.0, M_NOMINAL_KG * kd / m_fly, M_NOMINAL_KG * kp / m_fly, M_NOMINAL_KG * ki / m_fly])
    poles_bench = np.roots([1.0, kd, kp, ki])  # the bench scales by the mass: a triple pole at 1.2 rad/s
    slow_printed = float(np.min(np.abs(poles_printed)))
    slow_bench = float(np.min(np.abs(poles_bench)))
    # the tilt clamp: 2 kg, 3 m north of the target, at rest
    e = (3.0, 0.0, 0.0)
    f_printed = printed_eq15_force_n(M_NOMINAL_KG * kp, 0.0, 0.0, S @ e, (0, 0, 0), (0, 0, 0), M_NOMINAL_KG)
    f_bench = desired_force_ned_n(M_NOMINAL_KG, (kp * e[0], 0.0, 0.0), G)
    limits = Limits.from_params({k: d.default for k, d in param_table(SPEC).items()})
    f_lim = limit_tilt(f_bench, limits.tilt_max_rad, GAINS.min_thrust_fraction * M_NOMINAL_KG * G)
    tilt_printed = math.degrees(math.atan2(math.hypot(f_printed[0], f_printed[1]), f_printed[2]))
    tilt_bench = math.degrees(math.atan2(math.hypot(f_lim[0], f_lim[1]), -f_lim[2]))
    assert np.allclose(S @ np.asarray(f_bench), f_printed)  # unclamped at 2 kg the two forms agree
    sizes = {
        "slow_pole_printed_rad_s": slow_printed,
        "slow_pole_bench_rad_s": slow_bench,
        "slow_pole_drop_pct": 100.0 * (1.0 - slow_printed / slow_bench),
        "tilt_printed_deg": tilt_printed,
        "tilt_bench_deg": tilt_bench,
        "horizontal_cut_pct": 100.0 * (1.0 - math.hypot(f_lim[0], f_lim[1]) / math.hypot(f_bench[0], f_bench[1])),
    }
    return (
        Row(
            "15",
            "gains tuned at 2 kg, flying 3 kg; 2 kg 3 m from the target",
            "K e_p + K_d e_v + K_i int e_p + m g (N/m gains)",
            "m (k e_p + k_d e_v + k_i int e_p + a_ref - g e_3), integral clamped, tilt <= MPC_TILTMAX_AIR",
            f"slowest pole {slow_printed:.2f} against {slow_bench:.2f} rad/s (-{sizes['slow_pole_drop_pct']:.0f} %); "
            f"tilt {tilt_printed:.1f} against {tilt_bench:.1f} deg, "
            f"horizontal force -{sizes['horizontal_cut_pct']:.0f} %",
        ),
        sizes,
    )


def eq16(tilt_deg: float = 20.0, psi_deg: float = 30.0) -> tuple[Row, dict[str, float]]:
    """The thrust axis of eq (16) as printed is the thrust direction turned by psi about the vertical."""
    t = math.radians(tilt_deg)
    f_ned = M_NOMINAL_KG * G / math.cos(t) * np.array([math.sin(t), 0.0, -math.cos(t)])  # up and north
    psi = math.radians(psi_deg)
    r_printed = printed_eq16_r_des(S @ f_ned, -psi)
    q_bench = desired_attitude(tuple(f_ned), psi)
    thrust_bench_up = S @ -np.asarray(body_z_ned(q_bench))
    off = _angle_deg(r_printed[:, 2], S @ f_ned)
    r_printed_ned = S @ r_printed @ S  # back to NED/FRD, for its heading
    q_printed = quat_from_rotation(tuple(map(tuple, r_printed_ned)))
    sizes = {
        "thrust_axis_off_deg": off,
        "thrust_axis_off_closed_form_deg": math.degrees(math.acos(math.cos(t) ** 2 + math.sin(t) ** 2 * math.cos(psi))),
        "bench_thrust_axis_off_deg": _angle_deg(thrust_bench_up, S @ f_ned),
        # ZYX yaw against psi_des: the printed form, the bench's (Mellinger-Kumar: y_b normal to x_c) and
        # PX4's bodyzToAttitude (x_b normal to y_c, so its yaw is psi_des exactly)
        "printed_heading_error_deg": math.degrees(yaw_of(q_printed)) - psi_deg,
        "bench_heading_error_deg": math.degrees(yaw_of(q_bench)) - psi_deg,
        "px4_heading_error_deg": math.degrees(yaw_of(px4_body_z_to_attitude(-f_ned, psi))) - psi_deg,
        # read in NED/FRD (body z down along F_des), at psi_des = 0: the thrust -z_b points away from F_des
        "ned_frd_reading_off_deg": _angle_deg(-printed_eq16_r_des(f_ned, 0.0)[:, 2], f_ned),
    }
    return (
        Row(
            "16",
            f"tilt {tilt_deg:g} deg, psi_des {psi_deg:g} deg",
            "R_z(psi) R_min(e_z -> F^): yaw applied after the tilt",
            "z_b = -F^ (FRD), y_b = z_b x x_c normalised, x_b = y_b x z_b",
            f"printed thrust axis {off:.2f} deg off F_des (bench 0); heading {_d(sizes['printed_heading_error_deg'])} "
            f"(printed), {_d(sizes['bench_heading_error_deg'])} (bench), {_d(sizes['px4_heading_error_deg'])} deg "
            "(PX4) from psi_des; read in NED/FRD the thrust is 180 deg off",
        ),
        sizes,
    )


def eq17() -> tuple[Row, dict[str, float]]:
    """Heading 180 deg, level: the printed quaternion divides 0 by 0."""
    r = _rz(math.pi)
    q_printed = printed_eq17_quat(r)
    q_bench = np.asarray(quat_from_rotation(tuple(map(tuple, r))))
    # away from 180 deg the two agree to rounding: 20 deg tilt, heading 30 deg
    r2 = np.asarray(rotation_matrix(quat_from_euler(0.2, -0.3, 0.5)))
    agree = float(np.max(np.abs(printed_eq17_quat(r2) - np.asarray(quat_from_rotation(tuple(map(tuple, r2)))))))
    sizes = {"printed_finite_at_180": float(np.all(np.isfinite(q_printed))), "bench_q_at_180": q_bench, "agree": agree}
    return (
        Row(
            "17",
            "R_des = R_z(180 deg) (level, heading south)",
            "q_r = sqrt(1 + tr R) / 2, q_ijk = (R_kj - R_jk) / (4 q_r)",
            "Shepperd's method (branch on the largest diagonal), w >= 0",
            f"printed q_r = 0, q_ijk = x/0 (not finite); bench (0, 0, 0, 1); elsewhere equal (max diff {agree:.0e})",
        ),
        sizes,
    )


def eq18(error_deg: float = 10.0) -> tuple[Row, dict[str, float]]:
    """The bench projects F_des on the current body z axis."""
    f = (0.0, 0.0, -M_NOMINAL_KG * G)
    q = quat_from_euler(math.radians(error_deg), 0.0, 0.0)
    t_bench = collective_thrust_n(f, q)
    t_printed = printed_eq18_thrust_n(S @ np.asarray(f))
    sizes = {"ratio": t_bench / t_printed}
    return (
        Row(
            "18",
            f"{error_deg:g} deg attitude error, hover force",
            "norm(F_des)",
            "-F_des . z_b(current), >= 0",
            f"bench thrust {100 * sizes['ratio']:.2f} % of the printed (-{100 * (1 - sizes['ratio']):.2f} %)",
        ),
        sizes,
    )


def eq19_20(yaw_deg: float = 30.0, roll_err_deg: float = 10.0) -> tuple[Row, dict[str, float]]:
    """World-frame error (printed) against body-frame error (bench); the factor 2 and the rate clamp."""
    q_hat = quat_from_euler(0.0, 0.0, math.radians(yaw_deg))
    q_des = quat_mul(q_hat, quat_from_euler(math.radians(roll_err_deg), 0.0, 0.0))  # roll about the body x axis
    k = GAINS.att_k_1_s[0]
    w_printed = printed_eq20_rates(printed_eq19_error(q_des, q_hat), 2.0 * k)
    w_bench = np.asarray(rate_setpoint_rad_s(attitude_error(q_hat, q_des), (k, k, k)))
    axis_off = _angle_deg(w_printed, w_bench)
    # 90 deg roll error at heading 0: the printed form with K_a = 2 k is unclamped, the bench clamps
    q90 = quat_from_euler(math.pi / 2, 0.0, 0.0)
    w90_printed = float(np.linalg.norm(printed_eq20_rates(printed_eq19_error(q90, (1.0, 0.0, 0.0, 0.0)), 2.0 * k)))
    sp = rate_setpoint_rad_s(attitude_error((1.0, 0.0, 0.0, 0.0), q90), GAINS.att_k_1_s)
    w90_bench = min(abs(sp[0]), GAINS.rate_max_rad_s[0])
    sizes = {
        "axis_off_deg": axis_off,
        "cross_axis_fraction": float(abs(w_printed[1]) / np.linalg.norm(w_printed)),
        "magnitude_ratio": float(np.linalg.norm(w_printed) / np.linalg.norm(w_bench)),
        "rate90_printed_rad_s": w90_printed,
        "rate90_bench_rad_s": w90_bench,
    }
    return (
        Row(
            "19-20",
            f"heading {yaw_deg:g} deg, {roll_err_deg:g} deg roll error; 90 deg roll error",
            "q_des (x) q^*, omega = K_a sign(q_w) q_v",
            "q^* (x) q_des (body frame), omega = 2 K sgn(q_w) q_v, clamped to MC_*RATE_MAX",
            f"rate axis {axis_off:.1f} deg off ({100 * sizes['cross_axis_fraction']:.0f} % into pitch); "
            f"90 deg error: {w90_printed:.2f} against {w90_bench:.2f} rad/s",
        ),
        sizes,
    )


def _derivative_gain(freq_hz: float, periods: int = 40) -> tuple[float, float]:
    """Amplitude and phase (deg) of the bench's rate derivative (eq 21's D term) relative to d/dt, at ``freq_hz``.

    Drives the simulated firmware's rate loop with w_x = A sin(2 pi f t), setpoint 0 and only the D
    gain, and fits the torque's sinusoid; the printed D term is J Kd d(w_err)/dt = -J Kd A 2 pi f cos(.).
    """
    params = {k: d.default for k, d in param_table(SPEC).items()}
    gains = Gains(rate_kp_1_s=(0.0, 0.0, 0.0), rate_ki_1_s2=(0.0, 0.0, 0.0))
    fc = FlightController(
        conventional_model(SPEC, params), Limits.from_params(params), gravity_m_s2=G, dt_s=DT_S, gains=gains
    )
    fc.frozen = False
    jxx = fc.model.inertia_kg_m2[0][0]
    amp = 1e-3
    w = 2.0 * math.pi * freq_hz
    n = round(periods / freq_hz / DT_S)
    t = np.arange(n) * DT_S
    tau = np.empty(n)
    for i in range(n):
        fc.rate_step((amp * math.sin(w * t[i]), 0.0, 0.0))
        tau[i] = fc.torque_des_n_m[0]
    keep = t >= t[-1] / 2  # past the filter's transient
    basis = np.column_stack([np.cos(w * t[keep]), np.sin(w * t[keep])])
    c, s = np.linalg.lstsq(basis, tau[keep], rcond=None)[0]
    printed = -jxx * GAINS.rate_kd[0] * amp * w  # the coefficient of cos(wt)
    ratio = complex(c, -s) / printed  # c cos + s sin = Re[(c - j s) e^{jwt}]
    return abs(ratio), math.degrees(math.atan2(ratio.imag, ratio.real))


def eq21() -> tuple[Row, dict[str, float]]:
    gain10, phase10 = _derivative_gain(10.0)
    gain30, phase30 = _derivative_gain(30.0)
    mp = mass_properties(SPEC, X_CONFIG_RAD)
    jxx = float(mp.inertia_body_kg_m2[0, 0])
    sizes = {
        "d_gain_10hz": gain10,
        "d_phase_10hz_deg": phase10,
        "d_gain_30hz": gain30,
        "d_phase_30hz_deg": phase30,
        "kick_n_m_per_rad_s": jxx * GAINS.rate_kd[0] / DT_S,
        "int_limit_n_m": jxx * GAINS.rate_int_limit_rad_s2[0],
    }
    return (
        Row(
            "21",
            "D term at 10 and 30 Hz; a 1 rad/s setpoint step; the integral's limit (2 kg, X)",
            "J (Kp e + Kd de/dt + Ki int e) + w x J w",
            "D on -w (not e), low-passed at 30 Hz; integral clamped at 150 rad/s^2, frozen on the ground",
            f"D term {100 * gain10:.0f} % at 10 Hz ({phase10:+.0f} deg), "
            f"{100 * gain30:.0f} % at 30 Hz ({phase30:+.0f} deg); "
            f"printed kick J Kd/dt = {sizes['kick_n_m_per_rad_s']:.1f} N m per rad/s for one tick, bench 0; "
            f"integral <= {sizes['int_limit_n_m']:.2f} N m",
        ),
        sizes,
    )


def eq22() -> tuple[Row, dict[str, float]]:
    """Unsaturated: equal to A^-1 T. A hard roll at hover: the printed thrusts leave [0, f_max]."""
    r = rotor_positions_body_m(X_CONFIG_RAD, SPEC.body.width_m, SPEC.arm.length_m)
    km = np.asarray(SPEC.rotor.spin_signs, dtype=float) * SPEC.rotor.torque_per_thrust_m
    a = allocation_matrix(r, km)
    a_inv_rows = [list(row) for row in np.linalg.inv(a)]
    f_max = SPEC.rotor.max_thrust_n
    hover = M_NOMINAL_KG * G
    small = np.array([hover, 0.5, -0.3, 0.05])
    same = float(
        np.max(
            np.abs(
                np.asarray(allocate_saturated_rows(a_inv_rows, list(small), 0.0, f_max))
                - printed_eq22_thrusts(a, small)
            )
        )
    )
    hard = np.array([hover, 4.0, 0.0, 0.0])
    f_printed = printed_eq22_thrusts(a, hard)
    f_clipped = np.clip(f_printed, 0.0, f_max)  # what the ESCs make of the printed thrusts
    f_bench = np.asarray(allocate_saturated_rows(a_inv_rows, list(hard), 0.0, f_max))
    w_clipped = a @ f_clipped
    w_bench = a @ f_bench
    sizes = {
        "unsaturated_max_diff_n": same,
        "printed_min_n": float(f_printed.min()),
        "clipped_roll_n_m": float(w_clipped[1]),
        "clipped_thrust_n": float(w_clipped[0]),
        "bench_roll_n_m": float(w_bench[1]),
        "bench_thrust_n": float(w_bench[0]),
    }
    return (
        Row(
            "22",
            "X, 2 kg hover thrust, roll torque 4 N m",
            "Omega^2 = mu^-1 A^-1 [F, M] (no limits)",
            "f = A^-1 [F, M] when it fits [0, f_max]; else roll/pitch kept, collective moved, yaw cut",
            f"unsaturated: equal within {same:.0e} N; saturated: printed f_min {sizes['printed_min_n']:.2f} N, "
            f"clipped gives {w_clipped[1]:.2f} N m and {w_clipped[0]:.1f} N; "
            f"bench {w_bench[1]:.2f} N m and {w_bench[0]:.1f} N",
        ),
        sizes,
    )


def eq23() -> tuple[Row, dict[str, float]]:
    """8.9 W/N^1.5 = gamma / sqrt(2 rho S): the combined coefficient, and the gamma of eq (3) it implies."""
    area = math.pi * SPEC.rotor.disk_radius_m**2
    ideal = ideal_gamma(SPEC.rotor.air_density_kg_m3, area)  # 1 / sqrt(2 rho S), W/N^1.5
    gamma = 8.9 / ideal
    sizes = {
        "disk_area_m2": area,
        "ideal_coeff_w_n15": ideal,
        "paper_gamma": gamma,
        "figure_of_merit": 1.0 / gamma,
        "bench_coeff_w_n15": SPEC.rotor.gamma_w_per_n1_5,
        "bench_gamma_implied": SPEC.rotor.gamma_w_per_n1_5 / ideal,
    }
    return (
        Row(
            "23",
            "7-inch disk, rho = 1.225 kg/m^3",
            "P = 8.9 f^1.5 (eq 3: P = gamma sqrt(f^3 / (2 rho S)))",
            "P = gamma_w_per_n1_5 f^1.5, gamma_w_per_n1_5 = 8.9 (paper.toml)",
            f"8.9 = gamma / sqrt(2 rho S): 1/sqrt(2 rho S) = {ideal:.3f} W/N^1.5, so gamma = {gamma:.3f} "
            f"(figure of merit {1 / gamma:.3f}); the bench's gamma_w_per_n1_5 is the combined coefficient "
            f"{sizes['bench_coeff_w_n15']:g}, so its eq (3) gamma is {sizes['bench_gamma_implied']:.3f}",
        ),
        sizes,
    )


#: why the bench departs, with the PX4 source it follows (PX4/PX4-Autopilot unless named)
WHY = {
    "15": "PX4's PID output is an acceleration, scaled to thrust by the hover thrust (the mass): "
    "src/modules/mc_pos_control/PositionControl/PositionControl.cpp, _velocityControl "
    "(acc_sp_velocity = vel_error.emult(_gain_vel_p) + _vel_int + _vel_dot.emult(_gain_vel_d), plus _acc_sp) and "
    "_accelerationControl (collective_thrust = _acc_sp(2) * (_hover_thrust / CONSTANTS_ONE_G) - _hover_thrust; "
    "ControlMath::limitTilt(body_z, ..., _constraints.tilt)). The bench keeps the paper's single PID on position "
    "where PX4 cascades P on position and PID on velocity.",
    "16": "PX4's ControlMath::bodyzToAttitude(-thr_sp, yaw_sp): body_z = -thrust direction, exact; the heading by "
    "y_C = (-sin yaw, cos yaw, 0), body_x = y_C % body_z. The bench's thrust axis is PX4's; its heading is "
    "Mellinger-Kumar's (y_b = z_b x x_c), which PX4's does not match off the axes (+3.18 deg here).",
    "17": "PX4-Matrix matrix/Quaternion.hpp, Quaternion(const Dcm &): branches on the trace and the largest "
    "diagonal element, defined for every rotation; the bench's quat_from_rotation is the same method.",
    "18": "not PX4: PositionControl::getAttitudeSetpoint sets thrust_body[2] = -_thr_sp.length(), the printed "
    "norm. The bench projects on the current body z (as geometric controllers do, f = F_des . R e_3), so the "
    "vehicle does not climb while its attitude catches up: a departure from both.",
    "19-20": "src/modules/mc_att_control/AttitudeControl/AttitudeControl.cpp, update(): qe = q.inversed() * qd "
    "(body frame), eq = 2.f * qe.canonical().imag(), rate_setpoint = eq.emult(_proportional_gain), constrained to "
    "_rate_limit (MC_ROLLRATE_MAX ...). PX4 also weights yaw down (MC_YAW_WEIGHT); the bench does not.",
    "21": "src/lib/rate_control/rate_control.cpp, RateControl::update(): torque = _gain_p.emult(rate_error) + "
    "_rate_int - _gain_d.emult(angular_accel) + ...: D on the measured angular acceleration, which PX4 low-passes "
    "(IMU_DGYRO_CUTOFF, a 2nd-order Butterworth); the integral is constrained to _lim_int and frozen when landed. "
    "J and w x J w are the paper's (PX4's torque is normalised).",
    "22": "src/modules/control_allocator/ControlAllocation/ControlAllocationSequentialDesaturation.cpp, "
    "allocate(): _actuator_sp = _A * _control_sp, then desaturateActuators() axis by axis from the lowest "
    "priority up, then clipActuatorSetpoint(). Omega^2 = f / mu is the motor model's business in the bench.",
    "23": "eq (3) as printed has gamma inside P = gamma sqrt(f^3 / (2 rho S)); the bench stores the product "
    "gamma / sqrt(2 rho S) = 8.9 W/N^1.5 (what a stand measures) under the name gamma_w_per_n1_5.",
}


def measure() -> list[tuple[Row, dict[str, float]]]:
    return [eq15(), eq16(), eq17(), eq18(), eq19_20(), eq21(), eq22(), eq23()]


def main() -> None:
    print("| eq | operating point | printed | bench | size of the difference |")
    print("| --- | --- | --- | --- | --- |")
    for row, _ in measure():
        print(f"| {row.eq} | {row.point} | {row.printed} | {row.bench} | {row.size} |")
    print()
    for eq, why in WHY.items():
        print(f"- eq ({eq}): {why}")


if __name__ == "__main__":
    main()
