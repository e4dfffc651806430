"""Mass properties of the vehicle as the arms move and a payload is carried, eq (13).

Reference mass model (the paper does not give one; see ``bench/vehicles/paper.toml``):
a uniform box body centred at the origin, four arms each a uniform thin rod from the body
corner plus a point mass (motor + prop) at the tip, and an optional payload cube of side d/2
centred in the body plane z = 0. The inertia tensor is about the combined CoG, with the
parallel-axis terms (eq 13):

    J = sum_k [ J_k + m_k (|c_k - CoG|^2 I - (c_k - CoG)(c_k - CoG)^T) ]          # eq (13)

Every part's centre lies in the plane z = 0, so the products J_xz, J_yz vanish and the sum is
taken component by component (the second moments about the body centre, shifted once to the
CoG: the same sum). Functions broadcast over leading batch dims of ``theta_rad``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from bench.model.geometry import FloatArray, arm_directions_xy, pivot_positions_body_m
from bench.model.vehicle import Payload, VehicleSpec

#: x @ _ARMS sums x over its last (arm) axis: a matrix-vector product, ~10x faster than
#: x.sum(axis=-1) on (N, 4) arrays, which matters for the solvers' grids
_ARMS = np.ones(4)


@dataclass(frozen=True)
class MassProperties:
    """Mass, CoG (body frame, from the body centre) and inertia about the CoG (body axes)."""

    mass_kg: float | FloatArray
    cog_body_m: FloatArray  # (..., 3)
    inertia_body_kg_m2: FloatArray  # (..., 3, 3), about the CoG


def _parallel_axis(mass_kg: npt.ArrayLike, r_m: npt.ArrayLike) -> FloatArray:
    """m (|r|^2 I - r r^T), the shift of a point mass's inertia by r (eq 13)."""
    r = np.asarray(r_m, dtype=float)
    rr = np.einsum("...i,...j->...ij", r, r)
    sq = np.einsum("...i,...i->...", r, r)[..., None, None]
    out: FloatArray = np.asarray(mass_kg, dtype=float)[..., None, None] * (sq * np.eye(3) - rr)
    return out


def box_inertia_kg_m2(mass_kg: float, width_m: float, depth_m: float, height_m: float) -> FloatArray:
    """Uniform box about its centre."""
    return (mass_kg / 12.0) * np.diag([depth_m**2 + height_m**2, width_m**2 + height_m**2, width_m**2 + depth_m**2])


def cube_inertia_kg_m2(mass_kg: float, side_m: float) -> FloatArray:
    """Uniform cube about its centre: m s^2 / 6 on the diagonal (the paper's payload)."""
    return (mass_kg * side_m**2 / 6.0) * np.eye(3)


class PlanarMoments(NamedTuple):
    """Mass, CoG (x, y) and the inertia components about the CoG; every part lies in z = 0, so
    the CoG's z and the products J_xz, J_yz are 0. Arrays of the batch shape (or floats)."""

    mass_kg: float
    cog_x_m: FloatArray
    cog_y_m: FloatArray
    jxx: FloatArray
    jyy: FloatArray
    jzz: FloatArray
    jxy: FloatArray

    def properties(self) -> MassProperties:
        """The same as a :class:`MassProperties` (3-vector CoG, 3 x 3 inertia)."""
        zero = np.zeros_like(self.jxx)
        cog = np.stack([self.cog_x_m, self.cog_y_m, zero], axis=-1)
        j = [self.jxx, self.jxy, zero, self.jxy, self.jyy, zero, zero, zero, self.jzz]
        return MassProperties(self.mass_kg, cog, np.stack(j, axis=-1).reshape((*zero.shape, 3, 3)))


def planar_moments(spec: VehicleSpec, ux: FloatArray, uy: FloatArray, payload: Payload | None) -> PlanarMoments:
    """Eq (13) for arm directions (ux, uy) of shape (..., 4) (``geometry.arm_directions_xy``)."""
    piv = pivot_positions_body_m(spec.body.width_m)
    l, mr, mt = spec.arm.length_m, spec.arm.rod_mass_kg, spec.arm.tip_mass_kg
    d = spec.body.width_m
    own = box_inertia_kg_m2(spec.body_mass_kg, d, d, spec.body.height_m)
    rod = mr * l * l / 12.0  # thin rod about its centre: m l^2 / 12 (I - u u^T)
    # point parts: rod centres (pivot + l u / 2) and tips (pivot + l u), each in z = 0
    rx, ry = piv[:, 0] + 0.5 * l * ux, piv[:, 1] + 0.5 * l * uy
    tx, ty = piv[:, 0] + l * ux, piv[:, 1] + l * uy
    mass = spec.total_mass_kg
    sx = (mr * rx + mt * tx) @ _ARMS  # first moments; the body sits at the origin
    sy = (mr * ry + mt * ty) @ _ARMS
    sxx = (mr * rx * rx + mt * tx * tx) @ _ARMS  # second moments about the body centre
    syy = (mr * ry * ry + mt * ty * ty) @ _ARMS
    sxy = (mr * rx * ry + mt * tx * ty) @ _ARMS
    jxx = own[0, 0] + rod * (4.0 - (ux * ux) @ _ARMS) + syy
    jyy = own[1, 1] + rod * (4.0 - (uy * uy) @ _ARMS) + sxx
    jzz = own[2, 2] + 4.0 * rod + sxx + syy
    jxy = -rod * ((ux * uy) @ _ARMS) - sxy
    if payload is not None and payload.mass_kg > 0:
        mp, (px, py) = payload.mass_kg, payload.pos_body_m
        cube = cube_inertia_kg_m2(mp, spec.payload.cube_side_m)[0, 0]
        mass += mp
        sx, sy = sx + mp * px, sy + mp * py
        jxx, jyy, jzz = jxx + cube + mp * py * py, jyy + cube + mp * px * px, jzz + cube + mp * (px * px + py * py)
        jxy = jxy - mp * px * py
    cx, cy = sx / mass, sy / mass
    # eq (13): from the body centre to the CoG, J_cog = J_centre - M (|c|^2 I - c c^T)
    return PlanarMoments(
        mass, cx, cy, jxx - mass * cy * cy, jyy - mass * cx * cx, jzz - mass * (cx * cx + cy * cy), jxy + mass * cx * cy
    )


def mass_properties(spec: VehicleSpec, theta_rad: npt.ArrayLike, payload: Payload | None = None) -> MassProperties:
    """Mass, CoG and inertia about the CoG of vehicle + payload at arm angles ``theta_rad``, eq (13).

    A payload whose spec hangs it off the arm plane (``spec.payload.cog_z_m``, a simulated plant's)
    is added in 3-D (:func:`combine_with_payload`): the CoG drops and J gains its z terms. The
    model's payload lies in z = 0 (:func:`planar_moments`, what the optimiser and estimator use).
    """
    z = spec.payload.cog_z_m
    if payload is not None and payload.mass_kg > 0 and z != 0.0:
        drone = planar_moments(spec, *arm_directions_xy(theta_rad), None).properties()
        return combine_with_payload(drone, payload.mass_kg, payload.pos_body_m, spec.payload.cube_side_m, cog_z_m=z)
    return planar_moments(spec, *arm_directions_xy(theta_rad), payload).properties()


def drone_only(spec: VehicleSpec, theta_rad: npt.ArrayLike) -> MassProperties:
    """Mass properties of the vehicle without payload."""
    return mass_properties(spec, theta_rad, None)


def combine_with_payload(
    drone: MassProperties,
    payload_mass_kg: float,
    payload_pos_body_m: npt.ArrayLike,
    cube_side_m: float,
    cog_z_m: float | None = None,
) -> MassProperties:
    """Add a payload cube to known drone mass properties (eq 13), e.g. from estimates.

    ``cog_z_m`` pins the payload's z (default: the drone's own CoG z, as the estimator assumes).
    """
    xy = np.asarray(payload_pos_body_m, dtype=float)
    p = np.array([xy[0], xy[1], drone.cog_body_m[2] if cog_z_m is None else cog_z_m], dtype=float)
    m_d = float(drone.mass_kg)
    m = m_d + payload_mass_kg
    cog = (m_d * drone.cog_body_m + payload_mass_kg * p) / m
    j = (
        drone.inertia_body_kg_m2
        + _parallel_axis(m_d, drone.cog_body_m - cog)
        + cube_inertia_kg_m2(payload_mass_kg, cube_side_m)
        + _parallel_axis(payload_mass_kg, p - cog)
    )  # eq (13)
    return MassProperties(mass_kg=m, cog_body_m=cog, inertia_body_kg_m2=j)
