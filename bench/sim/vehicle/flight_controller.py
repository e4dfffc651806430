"""The simulated Pixhawk's multicopter controller (paper §IV-B, IV-C): the cascade of eq (15)-(22).

Rates, as PX4 runs them: position loop 100 Hz, attitude loop 250 Hz, rate loop and allocation
1 kHz. The loops share one set of :class:`Gains`; what differs between the controller modes is
only the :class:`ControlModel` they use:

- ``adaptive`` (MQ_CTRL_MODE = 1): mass, inertia and the allocation matrix A from the parameters
  the companion pushes (``MQ_MASS``, ``MQ_J*``, ``CA_ROTORn_PX/PY`` relative to the CoG) — A is
  rebuilt whenever they change (eq 22);
- ``conventional`` (0): the paper's conventional quadrotor controller — the fixed X geometry with
  the CoG at the centre and the nominal mass and inertia of the vehicle without payload;
- ``stock`` (stock PX4, no ``MQ_*``): the nominal mass and inertia, the allocation of the
  ``CA_ROTORn_PX/PY`` geometry (the X one until someone sets it; the vehicle takes a change only
  while disarmed, :class:`~bench.sim.vehicle.vehicle.SimVehicle`).

Position setpoints pass through a reference generator that respects the PX4 speed and
acceleration limits (``MPC_*``); the position PID (eq 15) tracks that reference.

The rate loop's gains are firmware parameters with PX4's names (``MC_ROLLRATE_P`` ...,
:func:`gains_from_params`, mapped by the airframe scale of :mod:`bench.sim.vehicle.gain_sets`);
the other loops' gains are the bench's :class:`Gains`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from bench.model.allocation import allocate_saturated_rows, allocation_matrix
from bench.model.control import (
    QUAT_IDENTITY,
    Mat3,
    Quat,
    Vec3,
    attitude_error,
    collective_thrust_n,
    desired_attitude,
    desired_force_ned_n,
    limit_tilt,
    rate_control_torque_n_m,
    rate_setpoint_rad_s,
)
from bench.model.geometry import X_CONFIG_RAD, rotor_positions_body_m
from bench.model.mass import mass_properties
from bench.model.vehicle import VehicleSpec
from bench.sim.vehicle.gain_sets import (
    BENCH_RATE_INT_LIMIT_RAD_S2,
    BENCH_RATE_KD,
    BENCH_RATE_KI_1_S2,
    BENCH_RATE_KP_1_S,
    rate_gains,
)
from bench.sim.vehicle.hover_thrust import HoverThrustEstimator

#: loop periods in 1 kHz ticks
POSITION_EVERY = 10
ATTITUDE_EVERY = 4
#: reference leash on velocity-controlled axes (m): the reference never runs further ahead
VELOCITY_LEASH_M = 0.5
#: gain of the reference generator's final approach (1/s)
REFERENCE_APPROACH_1_S = 2.0


@dataclass(frozen=True)
class Gains:
    """Controller gains, the same for both modes (the PID outputs are accelerations: m/s^2, rad/s^2).

    Designed on the nominal vehicle (2 kg, X) from a linear model of the cascade (motor lag 30 ms,
    1.5 ms rate-loop delay, 2 ms attitude, 10 ms position): rate loop crossover ~22 rad/s with
    64 deg phase margin; attitude (eq 20) ~7.7 rad/s, 66 deg; position (eq 15) a triple pole at
    a = 1.2 rad/s (kd = 3a, kp = 3a^2, ki = a^3): crossover ~3.5 rad/s, 42 deg. Faster position
    loops (a = 2) lose their margin when the controller's inertia is 2.4x too small (the
    conventional controller carrying 1 kg at 0.15 m) and went unstable in simulation.
    """

    pos_kp_1_s2: Vec3 = (4.32, 4.32, 4.32)
    pos_kd_1_s: Vec3 = (3.6, 3.6, 3.6)
    pos_ki_1_s3: Vec3 = (1.728, 1.728, 1.728)
    #: limit of the integral's acceleration (m/s^2): z must carry an unmodelled payload
    pos_int_limit_m_s2: Vec3 = (3.0, 3.0, 6.0)
    att_k_1_s: Vec3 = (7.0, 7.0, 3.0)
    rate_max_rad_s: Vec3 = (3.8, 3.8, 2.0)
    #: the rate loop's four are the ``bench`` gain set (bench.sim.vehicle.gain_sets); in flight
    #: they come from the MC_* parameters (:func:`gains_from_params`)
    rate_kp_1_s: Vec3 = BENCH_RATE_KP_1_S
    #: roll/pitch: the integral must build the torque of an unmodelled offset payload before the
    #: vehicle tips on its feet at takeoff (1 kg at 0.15 m: 50 tipped one seed in four past 60 deg,
    #: 150 keeps every seed under 26 deg); the PI zero moves from 2 to 6 rad/s, ~10 deg of margin
    rate_ki_1_s2: Vec3 = BENCH_RATE_KI_1_S2
    rate_kd: Vec3 = BENCH_RATE_KD
    #: limit of the rate integral's angular acceleration (rad/s^2)
    rate_int_limit_rad_s2: Vec3 = BENCH_RATE_INT_LIMIT_RAD_S2
    rate_d_cutoff_hz: float = 30.0
    #: minimum upward force, as a fraction of the model weight, so the attitude stays defined
    min_thrust_fraction: float = 0.1


def gains_from_params(params: Mapping[str, float], scale: Vec3, base: Gains = Gains()) -> Gains:
    """``base`` with the rate loop's gains from the MC_* parameters and the airframe scale S.

    kp = S K P, ki = S K I, kd = S K D, integral limit = S INT_LIM (gain_sets; PX4's
    MulticopterRateControl::parameters_updated multiplies P, I and D by K, not the limit).
    """
    kp, ki, kd, lim = rate_gains(params, scale)
    return dataclasses.replace(base, rate_kp_1_s=kp, rate_ki_1_s2=ki, rate_kd=kd, rate_int_limit_rad_s2=lim)


@dataclass(frozen=True)
class ControlModel:
    """What the controller believes about the airframe."""

    name: str
    mass_kg: float
    inertia_kg_m2: Mat3
    #: A^-1 rows (eq 5-6) for the allocation
    a_inv_rows: tuple[tuple[float, float, float, float], ...]
    #: rotor thrust at full output per rotor (N), CA_ROTORn_CT
    thrust_full_n: tuple[float, float, float, float]
    #: the rotor positions the allocation was built from (m, body FRD, relative to the CoG it assumes)
    rotor_xy_m: tuple[tuple[float, float], ...] = ()


def _vec3(v: np.ndarray) -> Vec3:
    return (float(v[0]), float(v[1]), float(v[2]))


def _vec4(v: np.ndarray) -> tuple[float, float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]), float(v[3]))


def _model(
    name: str, mass_kg: float, inertia: np.ndarray, rotor_pos_cog_m: np.ndarray, km: np.ndarray, ct: np.ndarray
) -> ControlModel:
    """Validate and freeze a model; ValueError names what is wrong."""
    inertia = np.asarray(inertia, dtype=float)
    if not np.allclose(inertia, inertia.T) or np.any(np.linalg.eigvalsh(inertia) <= 0):
        raise ValueError("inertia matrix is not symmetric positive definite")
    a = allocation_matrix(rotor_pos_cog_m, km)  # eq (4), (22)
    if np.linalg.cond(a) > 1e6:
        raise ValueError("allocation matrix is singular for this geometry")
    a_inv = np.linalg.inv(a)
    return ControlModel(
        name=name,
        mass_kg=float(mass_kg),
        inertia_kg_m2=(_vec3(inertia[0]), _vec3(inertia[1]), _vec3(inertia[2])),
        a_inv_rows=tuple(_vec4(row) for row in a_inv),
        thrust_full_n=_vec4(ct),
        rotor_xy_m=tuple((float(p[0]), float(p[1])) for p in rotor_pos_cog_m),
    )


def _rotor_params(params: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray]:
    km = np.array([params[f"CA_ROTOR{n}_KM"] for n in range(4)])
    ct = np.array([params[f"CA_ROTOR{n}_CT"] for n in range(4)])
    return km, ct


def _rotor_geometry(params: Mapping[str, float]) -> np.ndarray:
    """CA_ROTORn_PX/PY as rotor positions (m, body FRD, relative to the CoG; z 0)."""
    r = np.zeros((4, 3))
    for n in range(4):
        r[n, 0], r[n, 1] = params[f"CA_ROTOR{n}_PX"], params[f"CA_ROTOR{n}_PY"]
    return r


def adaptive_model(params: Mapping[str, float]) -> ControlModel:
    """The model the companion pushed: MQ_MASS, MQ_J*, CA_ROTORn_PX/PY (relative to the CoG)."""
    j = np.array(
        [
            [params["MQ_JXX"], params["MQ_JXY"], params["MQ_JXZ"]],
            [params["MQ_JXY"], params["MQ_JYY"], params["MQ_JYZ"]],
            [params["MQ_JXZ"], params["MQ_JYZ"], params["MQ_JZZ"]],
        ]
    )
    km, ct = _rotor_params(params)
    return _model("adaptive", params["MQ_MASS"], j, _rotor_geometry(params), km, ct)


def conventional_model(spec: VehicleSpec, params: Mapping[str, float]) -> ControlModel:
    """Fixed X geometry, CoG at the centre, nominal mass and inertia (no payload)."""
    mp = mass_properties(spec, X_CONFIG_RAD)
    r = rotor_positions_body_m(X_CONFIG_RAD, spec.body.width_m, spec.arm.length_m)
    km, ct = _rotor_params(params)
    return _model("conventional", spec.total_mass_kg, mp.inertia_body_kg_m2, r, km, ct)


def stock_model(spec: VehicleSpec, params: Mapping[str, float]) -> ControlModel:
    """Stock PX4: the allocation from CA_ROTORn_PX/PY/KM/CT, the nominal airframe's mass and inertia.

    PX4 knows no mass or inertia: its rate loop outputs a normalised torque whose gains were tuned
    on the nominal airframe (here: its inertia), and the hover-thrust estimator learns the
    collective (``MPC_USE_HTE``). Its allocator's effectiveness matrix is eq (4) of the CA_ROTOR*
    geometry (``ActuatorEffectivenessRotors::computeEffectivenessMatrix``).
    """
    mp = mass_properties(spec, X_CONFIG_RAD)
    km, ct = _rotor_params(params)
    return _model("stock", spec.total_mass_kg, mp.inertia_body_kg_m2, _rotor_geometry(params), km, ct)


def control_model(spec: VehicleSpec, params: Mapping[str, float]) -> ControlModel:
    """The model the firmware flies: stock PX4 (no ``MQ_CTRL_MODE``) its CA_ROTOR* allocation, the
    modified one as ``MQ_CTRL_MODE`` selects: 1 adaptive, 0 conventional (ValueError if it cannot be built)."""
    if "MQ_CTRL_MODE" not in params:
        return stock_model(spec, params)
    if int(params["MQ_CTRL_MODE"]) == 1:
        return adaptive_model(params)
    return conventional_model(spec, params)


def output_scale(model: ControlModel, max_thrust_n: float) -> list[float]:
    """Physical thrust per commanded newton: the motor gives max_thrust u^2 with u = sqrt(f / CT)."""
    return [max_thrust_n / ct for ct in model.thrust_full_n]


@dataclass(frozen=True)
class Limits:
    """The PX4 limits the position loop honours (m/s, m/s^2, rad)."""

    vel_xy: float
    vel_up: float
    vel_down: float
    acc_xy: float
    acc_up: float
    acc_down: float
    tilt_max_rad: float

    @staticmethod
    def from_params(params: Mapping[str, float]) -> Limits:
        return Limits(
            params["MPC_XY_VEL_MAX"],
            params["MPC_Z_VEL_MAX_UP"],
            params["MPC_Z_VEL_MAX_DN"],
            params["MPC_ACC_HOR"],
            params["MPC_ACC_UP_MAX"],
            params["MPC_ACC_DOWN_MAX"],
            math.radians(params["MPC_TILTMAX_AIR"]),
        )


def _approach_speed(error_m: float, v_max: float, a_max: float) -> float:
    """Signed speed toward a target ``error_m`` away that can still stop at a_max (and <= v_max)."""
    d = abs(error_m)
    speed = min(v_max, math.sqrt(2.0 * a_max * d), REFERENCE_APPROACH_1_S * d)
    return speed if error_m >= 0.0 else -speed


class Reference:
    """Speed- and acceleration-limited reference (position, velocity, acceleration) toward a target.

    A target axis given as NaN is velocity-controlled: the reference follows the commanded
    velocity, kept within :data:`VELOCITY_LEASH_M` of the vehicle.
    """

    def __init__(self) -> None:
        self.pos: list[float] = [0.0, 0.0, 0.0]
        self.vel: list[float] = [0.0, 0.0, 0.0]
        self.acc: list[float] = [0.0, 0.0, 0.0]

    def reset(self, pos: Vec3, vel: Vec3 = (0.0, 0.0, 0.0)) -> None:
        self.pos, self.vel, self.acc = list(pos), list(vel), [0.0, 0.0, 0.0]

    def update(
        self, target_pos: Vec3, target_vel: Vec3, pos_est: Vec3, lim: Limits, climb_max: float, dt_s: float
    ) -> None:
        """One step toward the target; ``climb_max`` caps the climb speed (e.g. MPC_TKO_SPEED)."""
        want = [0.0, 0.0, 0.0]
        for i in range(3):
            if i < 2:
                v_hi, v_lo, a = lim.vel_xy, lim.vel_xy, lim.acc_xy
            else:
                v_hi, v_lo, a = lim.vel_down, min(lim.vel_up, climb_max), min(lim.acc_up, lim.acc_down)
            t = target_pos[i]
            if math.isnan(t):
                w = target_vel[i]
            else:
                e = t - self.pos[i]
                w = _approach_speed(e, v_hi if e >= 0 else v_lo, a) + target_vel[i]
            want[i] = min(max(w, -v_lo), v_hi)
        # the horizontal speed limit applies to the vector
        h = math.hypot(want[0], want[1])
        if h > lim.vel_xy:
            want[0], want[1] = want[0] * lim.vel_xy / h, want[1] * lim.vel_xy / h
        dvx, dvy, dvz = want[0] - self.vel[0], want[1] - self.vel[1], want[2] - self.vel[2]
        dh = math.hypot(dvx, dvy)
        if dh > lim.acc_xy * dt_s:
            dvx, dvy = dvx * lim.acc_xy * dt_s / dh, dvy * lim.acc_xy * dt_s / dh
        dvz = min(max(dvz, -lim.acc_up * dt_s), lim.acc_down * dt_s)
        for i, dv in enumerate((dvx, dvy, dvz)):
            self.acc[i] = dv / dt_s
            self.vel[i] += dv
            self.pos[i] += self.vel[i] * dt_s
            if math.isnan(target_pos[i]):
                self.pos[i] = min(max(self.pos[i], pos_est[i] - VELOCITY_LEASH_M), pos_est[i] + VELOCITY_LEASH_M)


class FlightController:
    """Position, attitude and rate loops plus the saturated allocation.

    Call :meth:`reset` when the vehicle starts flying, then each tick :meth:`rate_step`, every
    :data:`ATTITUDE_EVERY` ticks :meth:`attitude_step` and every :data:`POSITION_EVERY` ticks
    :meth:`position_step` (the vehicle schedules them). ``frozen`` integrators (on the ground)
    hold their value; :meth:`reset` clears them.
    """

    def __init__(
        self, model: ControlModel, limits: Limits, *, gravity_m_s2: float, dt_s: float, gains: Gains = Gains()
    ) -> None:
        self._model = model
        self._f_max_n = min(model.thrust_full_n)
        self.limits = limits
        self.g = gravity_m_s2
        self.dt_s = dt_s
        self.gains = gains
        self.reference = Reference()
        self.frozen = True
        #: PX4's hover-thrust estimator (MPC_USE_HTE); off: eq (15) uses the model's mass
        self.hte = HoverThrustEstimator(model.mass_kg, dt_s * POSITION_EVERY)
        self.use_hte = True
        self._cos_tilt = 1.0
        # outputs kept for the next loop and for logging
        self.yaw_sp_rad = 0.0
        self.f_des_ned_n: Vec3 = (0.0, 0.0, -model.mass_kg * gravity_m_s2)
        self.q_des: Quat = QUAT_IDENTITY
        self.thrust_n = 0.0
        self.rate_sp_rad_s: Vec3 = (0.0, 0.0, 0.0)
        self.torque_des_n_m: Vec3 = (0.0, 0.0, 0.0)
        self.pos_err_ned_m: Vec3 = (0.0, 0.0, 0.0)
        self._pos_int = [0.0, 0.0, 0.0]
        self._rate_int = [0.0, 0.0, 0.0]
        self._rates_prev: Vec3 = (0.0, 0.0, 0.0)
        self._rate_d = [0.0, 0.0, 0.0]

    @property
    def model(self) -> ControlModel:
        """The airframe model in use; assigning one takes effect at the next tick."""
        return self._model

    @model.setter
    def model(self, model: ControlModel) -> None:
        if model.mass_kg != self._model.mass_kg:
            self.hte.reset(model.mass_kg)  # a new MQ_MASS: start the hover estimate there
        self._model = model
        self._f_max_n = min(model.thrust_full_n)

    @property
    def gains(self) -> Gains:
        """The gains in use; assigning new ones takes effect at the next tick.

        As PX4's rate controller on a parameter update (RateControl::setPidGains), the integrators
        keep their state: the integral is a sum of ki e dt, so a new ki changes only what is added
        from now on, and a new limit clamps it at the next integration in the air.
        """
        return self._gains

    @gains.setter
    def gains(self, gains: Gains) -> None:
        self._gains = gains
        tau_d = 1.0 / (2.0 * math.pi * gains.rate_d_cutoff_hz)
        self._d_alpha = self.dt_s / (self.dt_s + tau_d)

    @property
    def hover_mass_kg(self) -> float:
        """The mass eq (15) uses: the hover-thrust estimate with MPC_USE_HTE, else the model's."""
        return self.hte.mass_kg if self.use_hte else self.model.mass_kg

    def reset(self, pos_est: Vec3, vel_est: Vec3, yaw_rad: float) -> None:
        """Start flying from the estimated state: reference at the vehicle, integrators cleared."""
        self.reference.reset(pos_est, vel_est)
        self.yaw_sp_rad = yaw_rad
        self._pos_int = [0.0, 0.0, 0.0]
        self._rate_int = [0.0, 0.0, 0.0]
        self._rate_d = [0.0, 0.0, 0.0]
        self.hte.reset(self.model.mass_kg)
        self.f_des_ned_n = (0.0, 0.0, -self.model.mass_kg * self.g)
        self.thrust_n = 0.0
        self.rate_sp_rad_s = (0.0, 0.0, 0.0)
        self._rates_prev = (0.0, 0.0, 0.0)

    # --- 100 Hz -------------------------------------------------------------------------------
    def position_step(
        self, pos_est: Vec3, vel_est: Vec3, target_pos: Vec3, target_vel: Vec3, yaw_sp_rad: float, climb_max_m_s: float
    ) -> None:
        """Position PID -> desired force (eq 15) -> desired attitude (eq 16-17).

        With ``use_hte`` the mass in eq (15) is the hover-thrust estimate, which learns here (in
        the air) from the collective of the last attitude step.
        """
        dt = self.dt_s * POSITION_EVERY
        g = self.gains
        if self.use_hte and not self.frozen:
            m_before = self.hte.mass_kg
            self.hte.update(self.thrust_n, self._cos_tilt, vel_est[2], self.g)
            # as PX4's updateHoverThrust: move the z integral so the collective stays continuous,
            # m_old (I_z - g) = m_new (I_z' - g); the estimate takes over what the integral carried
            lim = g.pos_int_limit_m_s2[2]
            i_z = self.g + (m_before / self.hte.mass_kg) * (self._pos_int[2] - self.g)
            self._pos_int[2] = min(max(i_z, -lim), lim)
        ref = self.reference
        ref.update(target_pos, target_vel, pos_est, self.limits, climb_max_m_s, dt)
        if not math.isnan(yaw_sp_rad):
            self.yaw_sp_rad = yaw_sp_rad
        acc = [0.0, 0.0, 0.0]
        err = [0.0, 0.0, 0.0]
        for i in range(3):
            e = ref.pos[i] - pos_est[i]
            err[i] = e
            if not self.frozen:
                lim = g.pos_int_limit_m_s2[i]
                self._pos_int[i] = min(max(self._pos_int[i] + g.pos_ki_1_s3[i] * e * dt, -lim), lim)
            acc[i] = g.pos_kp_1_s2[i] * e + g.pos_kd_1_s[i] * (ref.vel[i] - vel_est[i]) + self._pos_int[i] + ref.acc[i]
        self.pos_err_ned_m = (err[0], err[1], err[2])
        m = self.hover_mass_kg
        f = desired_force_ned_n(m, (acc[0], acc[1], acc[2]), self.g)  # eq (15)
        f = limit_tilt(f, self.limits.tilt_max_rad, g.min_thrust_fraction * m * self.g)
        self.f_des_ned_n = f
        self.q_des = desired_attitude(f, self.yaw_sp_rad)  # eq (16)-(17)

    # --- 250 Hz -------------------------------------------------------------------------------
    def attitude_step(self, q_est: Quat) -> None:
        """Collective thrust (eq 18) and body-rate setpoint from the quaternion error (eq 19-20)."""
        self.thrust_n = max(0.0, collective_thrust_n(self.f_des_ned_n, q_est))  # eq (18)
        x, y = q_est[1], q_est[2]
        self._cos_tilt = 1.0 - 2.0 * (x * x + y * y)  # body z against the vertical
        q_err = attitude_error(q_est, self.q_des)  # eq (19)
        sp = rate_setpoint_rad_s(q_err, self.gains.att_k_1_s)  # eq (20)
        mx = self.gains.rate_max_rad_s
        self.rate_sp_rad_s = (
            min(max(sp[0], -mx[0]), mx[0]),
            min(max(sp[1], -mx[1]), mx[1]),
            min(max(sp[2], -mx[2]), mx[2]),
        )

    # --- 1 kHz --------------------------------------------------------------------------------
    def rate_step(self, rates_meas: Vec3) -> list[float]:
        """Rate PID with the inertia and gyroscopic terms (eq 21), then the allocation (eq 22).

        Written out per axis: this runs every 1 ms tick.
        """
        g = self.gains
        dt = self.dt_s
        spx, spy, spz = self.rate_sp_rad_s
        wx, wy, wz = rates_meas
        px, py, pz = self._rates_prev
        self._rates_prev = rates_meas
        da = self._d_alpha
        rd = self._rate_d
        # derivative on the measurement (no kick on setpoint steps), low-passed
        dx = rd[0] + ((px - wx) / dt - rd[0]) * da
        dy = rd[1] + ((py - wy) / dt - rd[1]) * da
        dz = rd[2] + ((pz - wz) / dt - rd[2]) * da
        rd[0], rd[1], rd[2] = dx, dy, dz
        ex, ey, ez = spx - wx, spy - wy, spz - wz
        ri = self._rate_int
        if not self.frozen:
            ki, lim = g.rate_ki_1_s2, g.rate_int_limit_rad_s2
            ix, iy, iz = ri[0] + ki[0] * ex * dt, ri[1] + ki[1] * ey * dt, ri[2] + ki[2] * ez * dt
            ri[0] = lim[0] if ix > lim[0] else (-lim[0] if ix < -lim[0] else ix)
            ri[1] = lim[1] if iy > lim[1] else (-lim[1] if iy < -lim[1] else iy)
            ri[2] = lim[2] if iz > lim[2] else (-lim[2] if iz < -lim[2] else iz)
        kp, kd = g.rate_kp_1_s, g.rate_kd
        ax, ay, az = kp[0] * ex + ri[0] + kd[0] * dx, kp[1] * ey + ri[1] + kd[1] * dy, kp[2] * ez + ri[2] + kd[2] * dz
        model = self._model
        tx, ty, tz = rate_control_torque_n_m(model.inertia_kg_m2, rates_meas, (ax, ay, az))  # eq (21)
        self.torque_des_n_m = (tx, ty, tz)
        return allocate_saturated_rows(model.a_inv_rows, [self.thrust_n, tx, ty, tz], 0.0, self._f_max_n)  # eq (22)
