"""Mass, CoG and inertia from the rotor thrusts in flight, with the rigid body's accelerations kept.

Eq (11)-(12) are the hover case of the rigid-body balance (``bench.model.estimation``). Keeping the
accelerations that the hover assumption drops, the same balance holds at every instant in the air
(frames as in ``bench.model.control``: world NED, body FRD, thrust along -z_b; rotor positions
r_i from the body centre by eq (1); the CoG c from the body centre, c_z = 0 as eq (13)'s parts):

Force along the vertical (eq (11) with the vertical acceleration kept; the bench's extension). The
brief's body-z form m (R^T (a - g e_3))_z = -T needs the whole attitude, yaw included, to carry the
horizontal acceleration into the body; a :class:`FlightSample` has roll and pitch only, so the same
balance is taken along the world's vertical, whose row of R needs no yaw::

    m (g - a_cog,z) = T n_z - c_d v_z,   n = e_3^T R = (-sin pitch, sin roll cos pitch,
                                                      cos roll cos pitch)                  # eq (11)+

(in hover a = 0, n_z = 1 and c_d v_z = 0: eq (11)). c_d is an optional linear drag coefficient of
the airframe, N per m/s (0: neglected, as the paper does). The companion knows the velocity of the
body centre o, not of the CoG: a_cog = a_o + R (alpha x c + w x (w x c)), so

    s = g - a_o,z - n . (alpha x c + w x (w x c)),    m s = T n_z - c_d v_z =: y

with c from the previous estimate (one fixed-point step; a few mm/s^2 for a rocking vehicle).

Moment about the CoG in body x, y (eq (12) with J dw/dt + w x J w kept; the bench's extension)::

    tau = J alpha + w x (J w)                        (Euler's equation about the CoG)
    tau_x = -sum (y_i - c_y) f_i,  tau_y = sum (x_i - c_x) f_i                         # eq (4)
    =>  c_x T = sum x_i f_i - tau_y,   c_y T = sum y_i f_i + tau_x                     # eq (12)+

(tau = 0 gives eq (12)). J is eq (13)'s for the current payload estimate (:func:`mass_properties`).

The arms may move, so the CoG is not one constant over a window: c(theta) = (m_d c_d(theta) + S) / m
with the drone's own m_d, c_d(theta) (eq 13's parts) and the payload's first moment S = m_p r_p
(eq 14: r_p = S / m_p), which is constant while the payload is. The moment rows are linear in S:

    (T / m) S_x = sum x_i f_i - tau_y - m_d c_d,x(theta) T / m                        # eq (12)+, (14)
    (T / m) S_y = sum y_i f_i + tau_x - m_d c_d,y(theta) T / m

Over a window of samples k the least-squares solutions are (the bench's; the paper averages)::

    m   = sum_k y_k s_k / sum_k s_k^2                                                  # eq (11)+
    S_x = sum_k u_k b_x,k / sum_k u_k^2,  u_k = T_k / m  (likewise S_y)                # eq (12)+
    m_p = m - m_d (eq 11-1),  r_p = S / m_p (eq 14),  c = (m_d c_d(theta) + S) / m,  J: eq (13)

Everything is vectorised over the window's samples (leading axis). No I/O, no state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from bench.model.estimation import MIN_PAYLOAD_KG, Estimate, estimate_from_mass_and_moment
from bench.model.geometry import FloatArray
from bench.model.mass import MassProperties, drone_only, mass_properties
from bench.model.vehicle import Payload, VehicleSpec


@dataclass(frozen=True)
class BalanceSamples:
    """The window's (filtered) signals, one row per sample; all arrays share the leading axis n.

    ``thrust_moment_n_m`` is (sum x_i f_i, sum y_i f_i) with r_i at that sample's arm angles.
    """

    thrust_n: FloatArray  # (n,) T = sum f_i
    #: T n_z: the thrust's vertical (up) part, N
    vertical_thrust_n: FloatArray  # (n,)
    thrust_moment_n_m: FloatArray  # (n, 2)
    #: vertical (NED down) acceleration and velocity of the body centre
    acc_down_m_s2: FloatArray  # (n,)
    vel_down_m_s: FloatArray  # (n,)
    #: n = e_3^T R: the body axes' down components (the third row of R), from roll and pitch
    down_row: FloatArray  # (n, 3)
    rates_body_rad_s: FloatArray  # (n, 3)
    ang_acc_body_rad_s2: FloatArray  # (n, 3)
    theta_rad: FloatArray  # (n, 4)


@dataclass(frozen=True)
class BalanceFit:
    """The window's least-squares solution and its residuals."""

    mass_kg: float
    #: payload first moment S = m_p r_p about the body centre, kg m (x, y)
    first_moment_kg_m: FloatArray
    #: per-sample residuals of the force row (N) and of the two moment rows (N m)
    force_residual_n: FloatArray
    moment_residual_n_m: FloatArray  # (n, 2)
    #: sum s^2 and sum u^2: the information of the force and of the moment rows
    force_info: float
    moment_info: float


def rigid_body_torque_n_m(inertia_kg_m2: npt.ArrayLike, rates: npt.ArrayLike, ang_acc: npt.ArrayLike) -> FloatArray:
    """tau = J alpha + w x (J w), batched over the leading axis (Euler's equation about the CoG)."""
    j = np.asarray(inertia_kg_m2, dtype=float)
    w = np.asarray(rates, dtype=float)
    jw = np.einsum("...ij,...j->...i", j, w)
    out: FloatArray = np.einsum("...ij,...j->...i", j, np.asarray(ang_acc, dtype=float)) + _cross(w, jw)
    return out


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """a x b over the last axis: numpy.cross's own products and differences, without its axis handling."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def down_row(roll_rad: float, pitch_rad: float) -> FloatArray:
    """n = e_3^T R(roll, pitch, yaw): the third row of the rotation, free of yaw."""
    cp = math.cos(pitch_rad)
    return np.array([-math.sin(pitch_rad), math.sin(roll_rad) * cp, math.cos(roll_rad) * cp])


def cog_specific_force_m_s2(gravity_m_s2: float, samples: BalanceSamples, cog_body_m: npt.ArrayLike) -> FloatArray:
    """s = g - a_cog,z: the body centre's vertical acceleration carried to the CoG c (body, m)."""
    c = np.broadcast_to(np.asarray(cog_body_m, dtype=float), samples.rates_body_rad_s.shape)
    a, w = samples.ang_acc_body_rad_s2, samples.rates_body_rad_s
    rel = _cross(a, c) + _cross(w, _cross(w, c))  # a_cog - a_o in the body
    out: FloatArray = gravity_m_s2 - samples.acc_down_m_s2 - np.einsum("ij,ij->i", samples.down_row, rel)
    return out


class _Rows(NamedTuple):
    y: FloatArray  # force row's left side, N
    s: FloatArray  # force row's regressor, m/s^2
    b0: FloatArray  # (n, 2) moment rows without the drone's own CoG term, N m
    own: FloatArray  # (n, 2) m_d c_d(theta) T, N m: divided by m, it joins b
    thrust_n: FloatArray


def mass_at_samples(
    spec: VehicleSpec, theta_rad: npt.ArrayLike, prior: Payload | None
) -> tuple[MassProperties, MassProperties]:
    """Eq (13) at each sample's arms with the ``prior`` payload, and the drone alone (what the rows use)."""
    return mass_properties(spec, theta_rad, prior), drone_only(spec, theta_rad)


def _rows(spec: VehicleSpec, samples: BalanceSamples, prior: Payload | None, drag_n_s_m: float) -> _Rows:
    mp, drone = mass_at_samples(spec, samples.theta_rad, prior)
    s = cog_specific_force_m_s2(spec.gravity_m_s2, samples, mp.cog_body_m)
    y = samples.vertical_thrust_n - drag_n_s_m * samples.vel_down_m_s
    tau = rigid_body_torque_n_m(mp.inertia_body_kg_m2, samples.rates_body_rad_s, samples.ang_acc_body_rad_s2)
    # eq (12)+: c T = sum r_i f_i + (-tau_y, tau_x), with c = (m_d c_d + S) / m
    b0 = samples.thrust_moment_n_m + np.stack([-tau[:, 1], tau[:, 0]], axis=-1)
    own = float(spec.total_mass_kg) * drone.cog_body_m[:, :2] * samples.thrust_n[:, None]
    return _Rows(y, s, b0, own, samples.thrust_n)


def fit_balance(
    spec: VehicleSpec, samples: BalanceSamples, prior: Payload | None, drag_n_s_m: float = 0.0
) -> BalanceFit:
    """One fixed-point step of eq (11)+, (12)+ over a window, J and c from the ``prior`` payload."""
    r = _rows(spec, samples, prior, drag_n_s_m)
    force_info = float(r.s @ r.s)
    m = float(r.y @ r.s / force_info)  # eq (11)+
    u = r.thrust_n / m
    b = r.b0 - r.own / m
    moment_info = float(u @ u)
    first_moment = np.asarray((u @ b) / moment_info, dtype=float)  # eq (12)+, (14)
    return BalanceFit(
        mass_kg=m,
        first_moment_kg_m=first_moment,
        force_residual_n=r.y - m * r.s,
        moment_residual_n_m=b - u[:, None] * first_moment,
        force_info=force_info,
        moment_info=moment_info,
    )


def balance_residuals(
    spec: VehicleSpec,
    samples: BalanceSamples,
    prior: Payload | None,
    mass_kg: float,
    first_moment_kg_m: npt.ArrayLike,
    drag_n_s_m: float = 0.0,
) -> tuple[FloatArray, FloatArray]:
    """Residuals (N; N m, (n, 2)) of the samples' balance rows at a given solution (m, S)."""
    r = _rows(spec, samples, prior, drag_n_s_m)
    u = r.thrust_n / mass_kg
    moment: FloatArray = r.b0 - r.own / mass_kg - u[:, None] * np.asarray(first_moment_kg_m, dtype=float)
    force: FloatArray = r.y - mass_kg * r.s
    return force, moment


def estimate_from_balance(
    spec: VehicleSpec, theta_rad: npt.ArrayLike, mass_kg: float, first_moment_kg_m: npt.ArrayLike
) -> Estimate:
    """The companion's :class:`Estimate` at arm angles ``theta_rad`` from m and S (eq 11-1, 13, 14)."""
    return estimate_from_mass_and_moment(spec, theta_rad, mass_kg, first_moment_kg_m)


def payload_of(estimate: Estimate) -> Payload | None:
    """The estimate's payload as eq (13) takes it (None below :data:`MIN_PAYLOAD_KG`)."""
    if estimate.payload_mass_kg <= MIN_PAYLOAD_KG or not all(math.isfinite(v) for v in estimate.payload_pos_body_m):
        return None
    p = estimate.payload_pos_body_m
    return Payload(float(estimate.payload_mass_kg), (float(p[0]), float(p[1])))
