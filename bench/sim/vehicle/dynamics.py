"""Rigid-body dynamics of the morphing quadrotor: 6 DOF at a fixed step, rotors, ground contact.

State (world NED, body FRD): the CoG position and velocity, the attitude quaternion (body ->
NED, w first), the body rates and the four rotor thrusts. Each step (semi-implicit Euler:
velocities first, then positions with the new velocities; the attitude by the exact
exponential of the new body rates, renormalised):

    f_i <- f_i + (clamp(f_cmd,i, 0, f_max) - f_i)(1 - e^(-dt/tau))     first-order motor lag
    thrust_i = s_i f_i                                                   s_i: per-rotor spread
    F = -sum(thrust_i) z_b + m g e_3 - c_drag (v - v_wind) + contact     (world)
    tau = sum r_i x (0, 0, -thrust_i) + k_i thrust_i e_3 + contact       eq (2), about the CoG
    J dw/dt = tau - w x J w                                              gyroscopic term

with r_i the rotor positions relative to the *current* CoG. The mass properties are set from
outside (:meth:`RigidBody.set_mass`) when the arms or the payload change; the rate of change of
the inertia and the arms' reaction torques are neglected (the arms turn at <= 3 rad/s).

Ground: the plane z = 0; four landing-gear feet (:data:`FEET_BODY_M`) are spring-dampers with
viscous friction capped at the Coulomb limit. A touchdown faster than :data:`CRASH_IMPACT_M_S`
or a tilt beyond :data:`CRASH_TILT_RAD` ends the run (:attr:`RigidBody.crashed`).

The hot path is plain Python floats: at 1 kHz numpy's per-call overhead on 3-vectors costs more
than the arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from bench.model.control import Mat3, Quat, Vec3, quat_integrate, quat_rotate, rotation_matrix
from bench.model.mass import MassProperties

#: landing-gear feet relative to the body centre (m, body FRD): 0.2 m square, 0.1 m below
FEET_BODY_M: tuple[Vec3, ...] = ((0.1, 0.1, 0.1), (-0.1, 0.1, 0.1), (-0.1, -0.1, 0.1), (0.1, -0.1, 0.1))
CONTACT_STIFFNESS_N_M = 3000.0  # per foot
CONTACT_DAMPING_N_S_M = 80.0  # per foot, along the normal
FRICTION_DAMPING_N_S_M = 100.0  # per foot, tangential (viscous, capped by mu N)
FRICTION_MU = 0.6
#: linear aerodynamic drag of the airframe and rotors (N per m/s of airspeed)
DRAG_N_S_M = 0.3
CRASH_TILT_RAD = math.radians(60.0)
CRASH_IMPACT_M_S = 3.0
#: below this height of the CoG (m above ground) the feet are checked for contact
_CONTACT_CHECK_M = 0.4
_COS_CRASH_TILT = math.cos(CRASH_TILT_RAD)


def _invert3(m: Mat3) -> Mat3:
    """Inverse of a 3x3 matrix (rows)."""
    (a, b, c), (d, e, f), (g, h, i) = m
    co00, co01, co02 = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * co00 + b * co01 + c * co02
    if abs(det) < 1e-15:
        raise ValueError("singular inertia matrix")
    k = 1.0 / det
    return (
        (co00 * k, (c * h - b * i) * k, (b * f - c * e) * k),
        (co01 * k, (a * i - c * g) * k, (c * d - a * f) * k),
        (co02 * k, (b * g - a * h) * k, (a * e - b * d) * k),
    )


class RigidBody:
    """The airframe's physics at a fixed step ``dt_s``.

    :param max_thrust_n: per-rotor command clamp (the rotor's full thrust)
    :param time_constant_s: first-order motor lag
    :param yaw_coeff_m: signed torque/thrust ratio per rotor, eq (2)
    :param thrust_scale: per-rotor thrust-coefficient factor (1 +- spread)
    """

    def __init__(
        self,
        *,
        dt_s: float,
        gravity_m_s2: float,
        max_thrust_n: float,
        time_constant_s: float,
        yaw_coeff_m: Iterable[float],
        thrust_scale: Iterable[float] = (1.0, 1.0, 1.0, 1.0),
    ) -> None:
        self.dt_s = dt_s
        self.gravity_m_s2 = gravity_m_s2
        self.max_thrust_n = max_thrust_n
        self._lag = 1.0 - math.exp(-dt_s / time_constant_s) if time_constant_s > 0 else 1.0
        self.yaw_coeff_m = tuple(float(k) for k in yaw_coeff_m)
        self.thrust_scale = tuple(float(s) for s in thrust_scale)
        # state
        self.pos_cog_ned_m: Vec3 = (0.0, 0.0, 0.0)
        self.vel_cog_ned_m_s: Vec3 = (0.0, 0.0, 0.0)
        self.q_wxyz: Quat = (1.0, 0.0, 0.0, 0.0)
        self.rates_body_rad_s: Vec3 = (0.0, 0.0, 0.0)
        #: lagged rotor thrust before the spread (what the ESC has reached), N
        self.motor_thrust_n: list[float] = [0.0, 0.0, 0.0, 0.0]
        #: thrust each rotor produces, N
        self.rotor_thrust_n: list[float] = [0.0, 0.0, 0.0, 0.0]
        # mass model (set_mass)
        self.mass_kg = 1.0
        self.cog_body_m: Vec3 = (0.0, 0.0, 0.0)
        self.inertia_kg_m2: Mat3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
        self._inertia_inv: Mat3 = self.inertia_kg_m2
        #: rotor positions (x, y) relative to the CoG, m
        self.rotor_pos_cog_m: list[tuple[float, float]] = [(0.0, 0.0)] * 4
        # contact and outcome
        self.wind_ned_m_s: Vec3 = (0.0, 0.0, 0.0)
        self.in_contact = False
        self.normal_force_n = 0.0
        self.crashed: str | None = None

    # --- configuration ----------------------------------------------------------------------
    def set_mass(
        self,
        mp: MassProperties,
        rotor_pos_body_m: Sequence[Sequence[float]],
        *,
        internal: bool,
        captured_mass_kg: float = 0.0,
    ) -> None:
        """New mass properties and rotor positions (from the body centre, m).

        ``internal=True`` (the arms moved): the system's CoG stays where it is in the world and the
        body shifts around it. ``internal=False`` (a payload attached or dropped): the body stays and
        the CoG jumps; its velocity is that of the rigid body at the new CoG, and for a captured
        payload (at rest) momentum is conserved: v <- v m_old / m_new. Body rates are kept.
        """
        new_cog = (float(mp.cog_body_m[0]), float(mp.cog_body_m[1]), float(mp.cog_body_m[2]))
        new_mass = float(mp.mass_kg)
        if not internal:
            shift = quat_rotate(
                self.q_wxyz,
                (new_cog[0] - self.cog_body_m[0], new_cog[1] - self.cog_body_m[1], new_cog[2] - self.cog_body_m[2]),
            )
            w = quat_rotate(self.q_wxyz, self.rates_body_rad_s)
            p, v = self.pos_cog_ned_m, self.vel_cog_ned_m_s
            self.pos_cog_ned_m = (p[0] + shift[0], p[1] + shift[1], p[2] + shift[2])
            v = (
                v[0] + w[1] * shift[2] - w[2] * shift[1],
                v[1] + w[2] * shift[0] - w[0] * shift[2],
                v[2] + w[0] * shift[1] - w[1] * shift[0],
            )
            k = (new_mass - captured_mass_kg) / new_mass if captured_mass_kg > 0 else 1.0
            self.vel_cog_ned_m_s = (v[0] * k, v[1] * k, v[2] * k)
        (j00, j01, j02), (j10, j11, j12), (j20, j21, j22) = np.asarray(mp.inertia_body_kg_m2, dtype=float).tolist()
        self.inertia_kg_m2 = ((j00, j01, j02), (j10, j11, j12), (j20, j21, j22))
        self._inertia_inv = _invert3(self.inertia_kg_m2)
        self.mass_kg, self.cog_body_m = new_mass, new_cog
        self.rotor_pos_cog_m = [(float(r[0]) - new_cog[0], float(r[1]) - new_cog[1]) for r in rotor_pos_body_m]

    def place(
        self,
        pos_ned_m: Vec3,
        vel_ned_m_s: Vec3 = (0.0, 0.0, 0.0),
        q_wxyz: Quat = (1.0, 0.0, 0.0, 0.0),
        rates_body_rad_s: Vec3 = (0.0, 0.0, 0.0),
    ) -> None:
        """Put the body centre at ``pos_ned_m`` with the given motion (tests, scenario starts)."""
        self.q_wxyz = q_wxyz
        c = quat_rotate(q_wxyz, self.cog_body_m)
        self.pos_cog_ned_m = (pos_ned_m[0] + c[0], pos_ned_m[1] + c[1], pos_ned_m[2] + c[2])
        self.vel_cog_ned_m_s = vel_ned_m_s
        self.rates_body_rad_s = rates_body_rad_s
        self.in_contact = self._lowest_foot_z() >= 0.0

    def rest_position(self, xy: tuple[float, float] = (0.0, 0.0)) -> Vec3:
        """Body-centre position resting level on the gear at ``xy`` (static spring deflection included)."""
        sag = self.mass_kg * self.gravity_m_s2 / (4 * CONTACT_STIFFNESS_N_M)
        return (xy[0], xy[1], -FEET_BODY_M[0][2] + sag)

    # --- reading ---------------------------------------------------------------------------
    @property
    def pos_ned_m(self) -> Vec3:
        """Position of the body centre (what an autopilot's estimator tracks)."""
        c = quat_rotate(self.q_wxyz, self.cog_body_m)
        p = self.pos_cog_ned_m
        return (p[0] - c[0], p[1] - c[1], p[2] - c[2])

    @property
    def vel_ned_m_s(self) -> Vec3:
        """Velocity of the body centre."""
        w = quat_rotate(self.q_wxyz, self.rates_body_rad_s)
        c = quat_rotate(self.q_wxyz, self.cog_body_m)
        v = self.vel_cog_ned_m_s
        return (
            v[0] - (w[1] * c[2] - w[2] * c[1]),
            v[1] - (w[2] * c[0] - w[0] * c[2]),
            v[2] - (w[0] * c[1] - w[1] * c[0]),
        )

    @property
    def tilt_rad(self) -> float:
        """Angle between the body z axis and the vertical."""
        x, y = self.q_wxyz[1], self.q_wxyz[2]
        return math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y))))

    def _lowest_foot_z(self) -> float:
        r = rotation_matrix(self.q_wxyz)
        pz = self.pos_cog_ned_m[2]
        cx, cy, cz = self.cog_body_m
        return max(pz + r[2][0] * (fx - cx) + r[2][1] * (fy - cy) + r[2][2] * (fz - cz) for fx, fy, fz in FEET_BODY_M)

    # --- the step --------------------------------------------------------------------------
    def step(self, cmd_n: Sequence[float]) -> None:
        """Advance one step with rotor thrust commands ``cmd_n`` (N, clamped to [0, max])."""
        if self.crashed is not None:
            return
        dt, lag, fmax = self.dt_s, self._lag, self.max_thrust_n
        mf = self.motor_thrust_n
        s0, s1, s2, s3 = self.thrust_scale
        c0, c1, c2, c3 = cmd_n
        c0 = 0.0 if c0 < 0.0 else (fmax if c0 > fmax else c0)
        c1 = 0.0 if c1 < 0.0 else (fmax if c1 > fmax else c1)
        c2 = 0.0 if c2 < 0.0 else (fmax if c2 > fmax else c2)
        c3 = 0.0 if c3 < 0.0 else (fmax if c3 > fmax else c3)
        m0 = mf[0] + (c0 - mf[0]) * lag
        m1 = mf[1] + (c1 - mf[1]) * lag
        m2 = mf[2] + (c2 - mf[2]) * lag
        m3 = mf[3] + (c3 - mf[3]) * lag
        mf[0], mf[1], mf[2], mf[3] = m0, m1, m2, m3
        t0, t1, t2, t3 = m0 * s0, m1 * s1, m2 * s2, m3 * s3
        rt = self.rotor_thrust_n
        rt[0], rt[1], rt[2], rt[3] = t0, t1, t2, t3
        total = t0 + t1 + t2 + t3
        (x0, y0), (x1, y1), (x2, y2), (x3, y3) = self.rotor_pos_cog_m
        k0, k1, k2, k3 = self.yaw_coeff_m
        # eq (2): r x (0, 0, -f) = (-y f, x f, 0); reaction torque k f about body z
        tx = -(y0 * t0 + y1 * t1 + y2 * t2 + y3 * t3)
        ty = x0 * t0 + x1 * t1 + x2 * t2 + x3 * t3
        tz = k0 * t0 + k1 * t1 + k2 * t2 + k3 * t3

        qw, qx, qy, qz = self.q_wxyz
        zbx = 2.0 * (qx * qz + qw * qy)
        zby = 2.0 * (qy * qz - qw * qx)
        zbz = 1.0 - 2.0 * (qx * qx + qy * qy)
        vx, vy, vz = self.vel_cog_ned_m_s
        wnx, wny, wnz = self.wind_ned_m_s
        m = self.mass_kg
        fx = -total * zbx - DRAG_N_S_M * (vx - wnx)
        fy = -total * zby - DRAG_N_S_M * (vy - wny)
        fz = -total * zbz - DRAG_N_S_M * (vz - wnz) + m * self.gravity_m_s2

        px, py, pz = self.pos_cog_ned_m
        if pz > -_CONTACT_CHECK_M:
            cfx, cfy, cfz, ctx, cty, ctz = self._contact()
            fx += cfx
            fy += cfy
            fz += cfz
            tx += ctx
            ty += cty
            tz += ctz
            if self.crashed is not None:
                return
        elif self.in_contact:
            self.in_contact, self.normal_force_n = False, 0.0

        wx, wy, wz = self.rates_body_rad_s
        (j00, j01, j02), (j10, j11, j12), (j20, j21, j22) = self.inertia_kg_m2
        hx = j00 * wx + j01 * wy + j02 * wz
        hy = j10 * wx + j11 * wy + j12 * wz
        hz = j20 * wx + j21 * wy + j22 * wz
        # J dw/dt = tau - w x J w
        ex = tx - (wy * hz - wz * hy)
        ey = ty - (wz * hx - wx * hz)
        ez = tz - (wx * hy - wy * hx)
        (i00, i01, i02), (i10, i11, i12), (i20, i21, i22) = self._inertia_inv
        wx += (i00 * ex + i01 * ey + i02 * ez) * dt
        wy += (i10 * ex + i11 * ey + i12 * ez) * dt
        wz += (i20 * ex + i21 * ey + i22 * ez) * dt
        k = dt / m
        vx += fx * k
        vy += fy * k
        vz += fz * k
        self.vel_cog_ned_m_s = (vx, vy, vz)
        self.pos_cog_ned_m = (px + vx * dt, py + vy * dt, pz + vz * dt)
        self.rates_body_rad_s = (wx, wy, wz)
        q = quat_integrate(self.q_wxyz, (wx, wy, wz), dt)
        self.q_wxyz = q
        if 1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2]) < _COS_CRASH_TILT:
            self.crashed = f"tilt beyond {math.degrees(CRASH_TILT_RAD):.0f} deg"

    def _contact(self) -> tuple[float, float, float, float, float, float]:
        """Ground force (world) and torque (body, about the CoG) of the feet touching z = 0."""
        r = rotation_matrix(self.q_wxyz)
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = r
        _px, _py, pz = self.pos_cog_ned_m
        vx, vy, vz = self.vel_cog_ned_m_s
        bwx, bwy, bwz = self.rates_body_rad_s
        wx = r00 * bwx + r01 * bwy + r02 * bwz
        wy = r10 * bwx + r11 * bwy + r12 * bwz
        wz = r20 * bwx + r21 * bwy + r22 * bwz
        cx, cy, cz = self.cog_body_m
        fx = fy = fz = 0.0
        tx = ty = tz = 0.0  # world
        touching = False
        impact = 0.0
        normal = 0.0
        for bx, by, bz in FEET_BODY_M:
            bx, by, bz = bx - cx, by - cy, bz - cz
            ax = r00 * bx + r01 * by + r02 * bz
            ay = r10 * bx + r11 * by + r12 * bz
            az = r20 * bx + r21 * by + r22 * bz
            depth = pz + az
            if depth <= 0.0:
                continue
            touching = True
            ux = vx + wy * az - wz * ay
            uy = vy + wz * ax - wx * az
            uz = vz + wx * ay - wy * ax
            impact = max(impact, uz)
            n = CONTACT_STIFFNESS_N_M * depth + CONTACT_DAMPING_N_S_M * uz
            if n <= 0.0:
                continue
            gx, gy = -FRICTION_DAMPING_N_S_M * ux, -FRICTION_DAMPING_N_S_M * uy
            g = math.hypot(gx, gy)
            if g > FRICTION_MU * n:
                gx, gy = gx * FRICTION_MU * n / g, gy * FRICTION_MU * n / g
            fx += gx
            fy += gy
            fz -= n
            normal += n
            tx += ay * -n - az * gy
            ty += az * gx - ax * -n
            tz += ax * gy - ay * gx
        if touching and not self.in_contact and impact > CRASH_IMPACT_M_S:
            self.crashed = f"hit the ground at {impact:.1f} m/s (limit {CRASH_IMPACT_M_S:.0f} m/s)"
        self.in_contact, self.normal_force_n = touching, normal
        # torque to the body frame: R^T tau_world
        return (
            fx,
            fy,
            fz,
            r00 * tx + r10 * ty + r20 * tz,
            r01 * tx + r11 * ty + r21 * tz,
            r02 * tx + r12 * ty + r22 * tz,
        )
