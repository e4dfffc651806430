"""In-flight estimation of mass, CoG and inertia from the rotor thrusts, eq (11)-(14).

In a steady hover the thrusts carry the weight and produce no moment about the CoG:

    m_hat = sum f_i / g                                                    # eq (11)
    m_p   = m_hat - m_drone                                                # eq (11-1)
    CoG_hat = sum f_i r_i / sum f_i   (x, y; z taken as the drone's own)   # eq (12)
    r_p   = (m_hat CoG_hat - m_drone CoG_drone(theta)) / m_p               # eq (14)
    J_hat = J_drone(theta) + cube(m_p) + parallel-axis terms               # eq (13)

r_i are rotor positions from eq (1) measured from the body centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from bench.model.geometry import rotor_positions_body_m
from bench.model.mass import MassProperties, combine_with_payload, drone_only
from bench.model.vehicle import VehicleSpec

#: below this estimated payload mass the payload position is not observable; report none
MIN_PAYLOAD_KG = 0.02


@dataclass(frozen=True)
class Estimate:
    """The companion's estimate; ``mass`` is the rebuilt total (drone + payload) properties."""

    mass_kg: float
    cog_body_m: np.ndarray
    payload_mass_kg: float
    payload_pos_body_m: np.ndarray  # (2,), zeros when no payload
    mass: MassProperties


def estimate_from_thrusts(spec: VehicleSpec, theta_rad: np.ndarray, thrust_n: np.ndarray) -> Estimate:
    """Mass, CoG, payload and inertia from steady-hover rotor thrusts at arm angles ``theta_rad``."""
    f = np.asarray(thrust_n, dtype=float)
    theta = np.asarray(theta_rad, dtype=float)
    total_f = float(f.sum())
    m_hat = total_f / spec.gravity_m_s2  # eq (11)
    r = rotor_positions_body_m(theta, spec.body.width_m, spec.arm.length_m)
    drone = drone_only(spec, theta)
    cog_xy = np.array([f @ r[:, 0] / total_f, f @ r[:, 1] / total_f])  # eq (12)
    # the payload's first moment about the body centre: m cog - m_d cog_d (eq 14's numerator)
    return estimate_from_mass_and_moment(
        spec, theta, m_hat, m_hat * cog_xy - float(drone.mass_kg) * drone.cog_body_m[:2]
    )


def estimate_from_mass_and_moment(
    spec: VehicleSpec, theta_rad: npt.ArrayLike, mass_kg: float, first_moment_kg_m: npt.ArrayLike
) -> Estimate:
    """The :class:`Estimate` from the total mass and the payload's first moment S = m_p r_p (kg m, body
    x, y) at arm angles ``theta_rad``: the CoG (m_d c_d + S) / m, the payload by eq (11-1) and (14),
    the inertia by eq (13). Both estimators end here."""
    theta = np.asarray(theta_rad, dtype=float)
    drone = drone_only(spec, theta)
    m_d = float(drone.mass_kg)
    s = np.asarray(first_moment_kg_m, dtype=float)
    cog = np.array([*(m_d * drone.cog_body_m[:2] + s) / mass_kg, drone.cog_body_m[2]])
    m_p = mass_kg - m_d  # eq (11-1)
    if m_p > MIN_PAYLOAD_KG:
        p_xy = s / m_p  # eq (14)
        rebuilt = combine_with_payload(drone, m_p, p_xy, spec.payload.cube_side_m)  # eq (13)
        mass = MassProperties(mass_kg, cog, rebuilt.inertia_body_kg_m2)
    else:
        p_xy = np.zeros(2)
        mass = MassProperties(mass_kg, cog, drone.inertia_body_kg_m2)
    return Estimate(mass_kg=mass_kg, cog_body_m=cog, payload_mass_kg=max(m_p, 0.0), payload_pos_body_m=p_xy, mass=mass)
