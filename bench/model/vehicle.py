"""The vehicle description the maths runs on: small frozen dataclasses, no I/O.

Loaded from TOML by :func:`bench.vehicles.load_vehicle`; every number carries its unit.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from bench.model.rotor import FloatArray, power_w


@dataclass(frozen=True)
class BodySpec:
    width_m: float  # d
    height_m: float


@dataclass(frozen=True)
class ArmSpec:
    length_m: float  # l
    rod_mass_kg: float
    tip_mass_kg: float
    theta_min_deg: float = 0.0
    theta_max_deg: float = 90.0

    @property
    def mass_kg(self) -> float:
        return self.rod_mass_kg + self.tip_mass_kg


@dataclass(frozen=True)
class RotorSpec:
    disk_radius_m: float
    air_density_kg_m3: float
    gamma_w_per_n1_5: float  # eq (3): P = gamma sqrt(f^3)
    torque_per_thrust_m: float  # kappa / mu
    spin_signs: tuple[int, int, int, int]
    mu_n_per_rad2_s2: float  # eq (2): f = mu w^2
    max_thrust_n: float
    time_constant_s: float
    prop: str = ""
    #: k of P = gamma f^k; the paper's eq (3) is 1.5 (a plant may differ; the optimiser keeps 1.5)
    power_exponent: float = 1.5
    #: each rotor's thrust for the thrust the firmware asks of it (1: as the model says); a plant's
    #: fixed rotor-to-rotor spread, on top of the simulator's seeded one
    thrust_scale: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)

    @property
    def disk_area_m2(self) -> float:
        return float(np.pi * self.disk_radius_m**2)

    @property
    def yaw_coeff_m(self) -> np.ndarray:
        """Signed kappa/mu per rotor: the last row of the allocation matrix A, eq (4)."""
        coeff: np.ndarray = self.torque_per_thrust_m * np.asarray(self.spin_signs, dtype=float)
        return coeff

    def power_w(self, thrust_n: npt.ArrayLike) -> FloatArray:
        """Electrical power per rotor by this rotor's law, P = gamma f^k (eq 3 with k = 1.5)."""
        return power_w(thrust_n, self.gamma_w_per_n1_5, self.power_exponent)


@dataclass(frozen=True)
class PayloadSpec:
    cube_side_m: float
    grasp_mass_kg: float
    grasp_at_body_m: tuple[float, float]
    #: the carried payload's centre below (+, body z is down) the arm plane, m. The model's is 0
    #: (the estimator and the optimiser take every part in z = 0); a plant may hang it lower
    cog_z_m: float = 0.0


@dataclass(frozen=True)
class ServoSpec:
    model: str
    max_speed_rad_s: float


@dataclass(frozen=True)
class BatterySpec:
    cells: int
    capacity_mah: float
    nominal_voltage_v: float
    usable_fraction: float
    avionics_power_w: float

    @property
    def usable_energy_wh(self) -> float:
        return self.nominal_voltage_v * self.capacity_mah / 1000.0 * self.usable_fraction


@dataclass(frozen=True)
class VehicleSpec:
    """The whole vehicle. ``with_gamma`` / ``without_spacing`` give modified copies."""

    name: str
    body: BodySpec
    total_mass_kg: float
    arm: ArmSpec
    rotor: RotorSpec
    payload: PayloadSpec
    servo: ServoSpec
    battery: BatterySpec
    min_rotor_spacing_m: float | None  # None: no spacing constraint
    gravity_m_s2: float = 9.81

    @property
    def body_mass_kg(self) -> float:
        return self.total_mass_kg - 4.0 * self.arm.mass_kg

    @property
    def theta_bounds_rad(self) -> tuple[float, float]:
        return math.radians(self.arm.theta_min_deg), math.radians(self.arm.theta_max_deg)

    def with_gamma(self, gamma_w_per_n1_5: float) -> VehicleSpec:
        """A copy whose rotor power law uses a calibrated gamma."""
        return dataclasses.replace(self, rotor=dataclasses.replace(self.rotor, gamma_w_per_n1_5=gamma_w_per_n1_5))

    def without_spacing(self) -> VehicleSpec:
        """A copy without the rotor-spacing constraint (the paper's problem, `--no-spacing`)."""
        return dataclasses.replace(self, min_rotor_spacing_m=None)


@dataclass(frozen=True)
class Payload:
    """A carried object: a uniform cube (side from the spec) centred at ``pos_body_m`` in z = 0."""

    mass_kg: float
    pos_body_m: tuple[float, float]

    @staticmethod
    def none() -> Payload:
        return Payload(0.0, (0.0, 0.0))
