"""Every constant of the simulated stand's motor, prop, supply and sensors: :class:`StandSimParams`."""

from __future__ import annotations

from dataclasses import dataclass

from bench.devices.stand.base import THROTTLE_MAX_US


@dataclass(frozen=True)
class StandSimParams:
    """Every constant of the simulated motor, prop, supply and sensors (SI units)."""

    gamma_w_per_n1_5: float = 8.9  # eq (3)/(23): P = gamma f^1.5
    idle_w: float = 3.0  # ESC + motor electronics, drawn at any throttle
    max_thrust_n: float = 20.0  # at 2000 us
    deadband_us: float = 1080.0  # the motor starts turning above this
    curve_linear_frac: float = 0.25  # f_cmd = f_max (k u + (1 - k) u^2)
    esc_tau_s: float = 0.04  # first-order lag of thrust behind the ESC signal
    mu_n_per_rad2_s2: float = 2.9e-6  # eq (2): f = mu w^2
    torque_per_thrust_m: float = 0.016  # kappa / mu
    supply_v: float = 25.2  # 6S, full
    supply_r_ohm: float = 0.04  # source resistance: V = V0 - R I
    thrust_noise_n: float = 0.02  # load-cell noise, 1 sigma, plus thrust_noise_rel * f
    thrust_noise_rel: float = 0.003
    torque_noise_n_m: float = 0.0005
    current_noise_a: float = 0.04
    voltage_noise_v: float = 0.01
    rpm_noise: float = 15.0
    thrust_zero_offset_n: float = 0.35  # load-cell reading at no load before any tare
    torque_zero_offset_n_m: float = 0.004
    drift_n_per_s: float = 0.001  # thermal drift of the load-cell zero
    creep_frac: float = 0.01  # the reading creeps toward (1 + creep_frac) f ...
    creep_tau_s: float = 30.0  # ... with this time constant, and back when unloaded
    ambient_c: float = 25.0
    heat_c_per_a2: float = 0.03  # steady temperature rise per A^2
    thermal_tau_s: float = 60.0

    def thrust_command_n(self, throttle_us: float) -> float:
        """Steady thrust the ESC signal asks for."""
        u = min(1.0, max(0.0, (throttle_us - self.deadband_us) / (THROTTLE_MAX_US - self.deadband_us)))
        k = self.curve_linear_frac
        return self.max_thrust_n * (k * u + (1.0 - k) * u * u)

    def power_w(self, thrust_n: float) -> float:
        """Electrical power at a rotor thrust, eq (3) plus the idle draw."""
        f_1_5: float = max(thrust_n, 0.0) ** 1.5
        return self.gamma_w_per_n1_5 * f_1_5 + self.idle_w  # eq (3)
