"""The flight controller's mathematics, eq (15)-(21), and the quaternion algebra it runs on.

Frames: world NED, body FRD; a quaternion ``q = (w, x, y, z)`` (Hamilton, scalar first) rotates
body vectors into the world, ``v_ned = q (x) v_body (x) q*``. The cascade of the paper (§IV-B):

    F_des = m (Kp e_p + Ki int(e_p) + Kd e_v + a_ref - g e_3)                      # eq (15)
    z_b,des = -F_des / |F_des|,  x_c = (cos psi_des, sin psi_des, 0)               # eq (16)
    y_b,des = z_b,des x x_c / |.|,  x_b,des = y_b,des x z_b,des,  R_des = [x y z]  # eq (17)
    T = -F_des . z_b            (projection on the current body z axis)            # eq (18)
    q_e = q^-1 (x) q_des                                                           # eq (19)
    w_des = 2 K_att sgn(q_e,w) q_e,xyz                                             # eq (20)
    tau = J (Kp e_w + Ki int(e_w) + Kd de_w/dt) + w x J w                          # eq (21)

followed by the allocation f = A(theta, CoG)^-1 [T, tau] (eq 22, :mod:`bench.model.allocation`).

Everything here is plain-float maths on tuples: the simulated firmware runs it at up to 1 kHz,
where numpy's per-call overhead on 3-vectors costs more than the arithmetic. Functions are
pure; the PID states live in :mod:`bench.sim.flight_controller`.
"""

from __future__ import annotations

import math

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]

QUAT_IDENTITY: Quat = (1.0, 0.0, 0.0, 0.0)


# --- small vector algebra --------------------------------------------------------------------
def cross(a: Vec3, b: Vec3) -> Vec3:
    """a x b."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def mat3_vec(m: Mat3, v: Vec3) -> Vec3:
    """M v for a 3x3 matrix given as three rows."""
    r0, r1, r2 = m
    return (
        r0[0] * v[0] + r0[1] * v[1] + r0[2] * v[2],
        r1[0] * v[0] + r1[1] * v[1] + r1[2] * v[2],
        r2[0] * v[0] + r2[1] * v[1] + r2[2] * v[2],
    )


def norm3(v: Vec3) -> float:
    """Euclidean norm."""
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


# --- quaternions (w, x, y, z), body FRD -> world NED ---------------------------------------
def quat_mul(p: Quat, q: Quat) -> Quat:
    """Hamilton product p (x) q."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return (
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    )


def quat_conj(q: Quat) -> Quat:
    """Conjugate (the inverse of a unit quaternion)."""
    return (q[0], -q[1], -q[2], -q[3])


def quat_normalize(q: Quat) -> Quat:
    """q / |q|."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def quat_rotate(q: Quat, v: Vec3) -> Vec3:
    """Rotate a body vector into the world: R(q) v."""
    w, x, y, z = q
    # v + 2 w (u x v) + 2 u x (u x v), u = (x, y, z)
    tx = 2.0 * (y * v[2] - z * v[1])
    ty = 2.0 * (z * v[0] - x * v[2])
    tz = 2.0 * (x * v[1] - y * v[0])
    return (v[0] + w * tx + y * tz - z * ty, v[1] + w * ty + z * tx - x * tz, v[2] + w * tz + x * ty - y * tx)


def quat_rotate_inv(q: Quat, v: Vec3) -> Vec3:
    """Rotate a world vector into the body: R(q)^T v."""
    return quat_rotate(quat_conj(q), v)


def body_z_ned(q: Quat) -> Vec3:
    """The body z axis (down) expressed in NED: the third column of R(q)."""
    w, x, y, z = q
    return (2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y))


def rotation_matrix(q: Quat) -> Mat3:
    """R(q) as three rows (body -> world)."""
    w, x, y, z = q
    return (
        (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)),
        (2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)),
        (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)),
    )


def quat_from_rotation(r: Mat3) -> Quat:
    """Unit quaternion of a rotation matrix (rows), sign chosen with w >= 0 (Shepperd's method)."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = r
    tr = m00 + m11 + m22
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = (0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s)
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        q = ((m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s)
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        q = ((m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        q = ((m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s)
    if q[0] < 0.0:
        q = (-q[0], -q[1], -q[2], -q[3])
    return quat_normalize(q)


def quat_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Quat:
    """Quaternion of the ZYX (yaw, pitch, roll) Euler angles, as PX4 uses them."""
    cr, sr = math.cos(0.5 * roll_rad), math.sin(0.5 * roll_rad)
    cp, sp = math.cos(0.5 * pitch_rad), math.sin(0.5 * pitch_rad)
    cy, sy = math.cos(0.5 * yaw_rad), math.sin(0.5 * yaw_rad)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def quat_to_euler(q: Quat) -> Vec3:
    """(roll, pitch, yaw) in rad, ZYX convention."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return (roll, pitch, yaw)


def tilt_rad(q: Quat) -> float:
    """Angle between the body z axis and the vertical: cos(tilt) = 1 - 2 (x^2 + y^2) for q = (w, x, y, z)."""
    _w, x, y, _z = q
    return math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y))))


def yaw_of(q: Quat) -> float:
    """Heading (rad) of an attitude."""
    w, x, y, z = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quat_integrate(q: Quat, rates_body_rad_s: Vec3, dt_s: float) -> Quat:
    """q (x) exp(w dt / 2): exact for body rates constant over the step; renormalised."""
    wx, wy, wz = rates_body_rad_s
    rate = math.sqrt(wx * wx + wy * wy + wz * wz)
    half = 0.5 * rate * dt_s
    if half < 1e-12:
        return q
    c = math.cos(half)
    k = math.sin(half) / rate
    ex, ey, ez = wx * k, wy * k, wz * k
    qw, qx, qy, qz = q
    # q (x) (c, e), written out (the 1 kHz physics step calls this)
    w = qw * c - qx * ex - qy * ey - qz * ez
    x = qw * ex + qx * c + qy * ez - qz * ey
    y = qw * ey - qx * ez + qy * c + qz * ex
    z = qw * ez + qx * ey - qy * ex + qz * c
    n = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
    return (w * n, x * n, y * n, z * n)


# --- the controller, eq (15)-(21) -------------------------------------------------------------
def desired_force_ned_n(mass_kg: float, acc_cmd_ned_m_s2: Vec3, gravity_m_s2: float) -> Vec3:
    """Thrust force the body must produce for a commanded acceleration, eq (15).

    ``acc_cmd_ned_m_s2`` is the PID output plus any feed-forward; m a = F + m g e_3 gives
    F = m (a - g e_3) (NED: gravity points along +z).
    """
    return (
        mass_kg * acc_cmd_ned_m_s2[0],
        mass_kg * acc_cmd_ned_m_s2[1],
        mass_kg * (acc_cmd_ned_m_s2[2] - gravity_m_s2),
    )  # eq (15)


def limit_tilt(f_ned_n: Vec3, tilt_max_rad: float, min_up_n: float) -> Vec3:
    """Keep the force pointing up by at least ``min_up_n`` and within ``tilt_max_rad`` of vertical.

    Vertical has priority (PX4's rule): the horizontal part is scaled down to fit the cone.
    """
    fx, fy, fz = f_ned_n
    up = max(-fz, min_up_n)
    horizontal = math.hypot(fx, fy)
    limit = up * math.tan(tilt_max_rad)
    if horizontal > limit:
        k = limit / horizontal
        fx, fy = fx * k, fy * k
    return (fx, fy, -up)


def desired_attitude(f_des_ned_n: Vec3, yaw_rad: float) -> Quat:
    """Attitude that points the thrust (-z_body) along ``f_des`` with heading ``yaw_rad``, eq (16)-(17)."""
    n = norm3(f_des_ned_n)
    zb = (-f_des_ned_n[0] / n, -f_des_ned_n[1] / n, -f_des_ned_n[2] / n)  # eq (16)
    xc = (math.cos(yaw_rad), math.sin(yaw_rad), 0.0)
    yb = cross(zb, xc)
    ny = norm3(yb)
    # thrust horizontal along the heading: undefined, keep the heading's normal
    yb = (-math.sin(yaw_rad), math.cos(yaw_rad), 0.0) if ny < 1e-6 else (yb[0] / ny, yb[1] / ny, yb[2] / ny)
    xb = cross(yb, zb)  # eq (17)
    return quat_from_rotation(((xb[0], yb[0], zb[0]), (xb[1], yb[1], zb[1]), (xb[2], yb[2], zb[2])))


def collective_thrust_n(f_des_ned_n: Vec3, q: Quat) -> float:
    """Collective thrust: the desired force projected on the current thrust axis -z_body, eq (18)."""
    zb = body_z_ned(q)
    return -(f_des_ned_n[0] * zb[0] + f_des_ned_n[1] * zb[1] + f_des_ned_n[2] * zb[2])  # eq (18)


def attitude_error(q: Quat, q_des: Quat) -> Quat:
    """Rotation from the current to the desired attitude, in the body frame, eq (19)."""
    return quat_mul(quat_conj(q), q_des)  # eq (19)


def rate_setpoint_rad_s(q_err: Quat, gain_rpy_1_s: Vec3) -> Vec3:
    """Body-rate setpoint from the attitude error, eq (20): 2 K sgn(q_e,w) q_e,xyz (short way round)."""
    s = 2.0 if q_err[0] >= 0.0 else -2.0
    return (s * gain_rpy_1_s[0] * q_err[1], s * gain_rpy_1_s[1] * q_err[2], s * gain_rpy_1_s[2] * q_err[3])  # eq (20)


def rate_control_torque_n_m(inertia_kg_m2: Mat3, rates_body_rad_s: Vec3, alpha_cmd_rad_s2: Vec3) -> Vec3:
    """Body torque J alpha + w x J w for a commanded angular acceleration (the PID output), eq (21)."""
    (j00, j01, j02), (j10, j11, j12), (j20, j21, j22) = inertia_kg_m2
    wx, wy, wz = rates_body_rad_s
    ax, ay, az = alpha_cmd_rad_s2
    hx = j00 * wx + j01 * wy + j02 * wz  # J w
    hy = j10 * wx + j11 * wy + j12 * wz
    hz = j20 * wx + j21 * wy + j22 * wz
    return (
        j00 * ax + j01 * ay + j02 * az + wy * hz - wz * hy,  # eq (21)
        j10 * ax + j11 * ay + j12 * az + wz * hx - wx * hz,
        j20 * ax + j21 * ay + j22 * az + wx * hy - wy * hx,
    )
