"""The simulated stand's physics: a motor and prop on load cells, fed by a sagging supply.

The ESC signal maps to a commanded thrust (deadband, then a linear + quadratic curve to
``max_thrust_n`` at 2000 us); rotor thrust follows it with a first-order ESC/motor lag;
electrical power is ``gamma * f^1.5 + idle_w`` (eq 3 plus the ESC's idle draw); the supply sags,
``V = V0 - R I``, with ``V I = P``; torque = ``(kappa/mu) f``; rpm from ``f = mu w^2`` (eq 2); the
motor heats with ``I^2``. The load cell has an untared zero offset, a slow linear thermal drift,
creep toward a fraction of the load, and noise growing with thrust. The constants are
:class:`~bench.sim.stand.constants.StandSimParams`; the physical faults (noise bursts, a stuck
reading, over-current) act here.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field

from bench.sim.stand.constants import StandSimParams
from bench.sim.stand.faults import FaultState, SimFault


@dataclass
class StandPhysics:
    """The motor, prop, supply and sensors; :meth:`step` advances them, :meth:`read` measures."""

    params: StandSimParams = field(default_factory=StandSimParams)
    seed: int = 0
    faults: list[FaultState] = field(default_factory=list)
    t_s: float = 0.0
    thrust_n: float = 0.0  # true rotor thrust (lagged)
    creep_n: float = 0.0
    temp_c: float = math.nan
    current_a: float = 0.0
    voltage_v: float = 0.0
    thrust_tare_n: float = 0.0
    torque_tare_n_m: float = 0.0

    def __post_init__(self) -> None:
        self.rng = random.Random(self.seed)
        if math.isnan(self.temp_c):
            self.temp_c = self.params.ambient_c
        self._supply(0.0)

    def add_fault(self, fault: SimFault) -> None:
        """Inject ``fault`` (its ``at_s`` counts from t = 0)."""
        self.faults.append(FaultState(fault))

    def active_faults(self, kind: str, throttle_us: float) -> list[FaultState]:
        """The injected faults of ``kind`` active now."""
        return [f for f in self.faults if f.fault.kind == kind and f.active(self.t_s, throttle_us)]

    def _supply(self, extra_a: float) -> None:
        """Current and voltage for the present thrust: V I = P with V = V0 - R I."""
        pr = self.params
        power = pr.power_w(self.thrust_n)
        disc = pr.supply_v * pr.supply_v - 4.0 * pr.supply_r_ohm * power
        current = (pr.supply_v - math.sqrt(max(disc, 0.0))) / (2.0 * pr.supply_r_ohm)
        self.current_a = current + extra_a
        self.voltage_v = pr.supply_v - pr.supply_r_ohm * self.current_a

    def step(self, dt_s: float, throttle_us: float) -> None:
        """Advance ``dt_s`` seconds with the ESC at ``throttle_us`` (exact first-order updates)."""
        pr = self.params
        self.t_s += dt_s
        target = pr.thrust_command_n(throttle_us)
        self.thrust_n += (target - self.thrust_n) * (1.0 - math.exp(-dt_s / pr.esc_tau_s))
        self.creep_n += (pr.creep_frac * self.thrust_n - self.creep_n) * (1.0 - math.exp(-dt_s / pr.creep_tau_s))
        extra = sum(f.fault.magnitude for f in self.active_faults("overcurrent", throttle_us))
        self._supply(extra)
        hot = pr.ambient_c + pr.heat_c_per_a2 * self.current_a * self.current_a
        self.temp_c += (hot - self.temp_c) * (1.0 - math.exp(-dt_s / pr.thermal_tau_s))

    def raw_thrust_n(self) -> float:
        """The load cell's noise-free reading before tare."""
        pr = self.params
        return self.thrust_n + self.creep_n + pr.thrust_zero_offset_n + pr.drift_n_per_s * self.t_s

    def tare(self, n_average: int = 64) -> tuple[float, float]:
        """Zero both load cells on the mean of ``n_average`` readings; return the offsets."""
        pr = self.params
        k = 1.0 / math.sqrt(n_average)
        self.thrust_tare_n = self.raw_thrust_n() + self.rng.gauss(0.0, pr.thrust_noise_n * k)
        raw_torque = pr.torque_per_thrust_m * self.thrust_n + pr.torque_zero_offset_n_m
        self.torque_tare_n_m = raw_torque + self.rng.gauss(0.0, pr.torque_noise_n_m * k)
        return self.thrust_tare_n, self.torque_tare_n_m

    def read(self, throttle_us: float) -> dict[str, float]:
        """One noisy, tared measurement of every reading."""
        pr, g = self.params, self.rng.gauss
        noise = 1.0
        for f in self.active_faults("noise_burst", throttle_us):
            noise *= max(f.fault.magnitude, 1.0)
        thrust_sigma = (pr.thrust_noise_n + pr.thrust_noise_rel * self.thrust_n) * noise
        omega = math.sqrt(max(self.thrust_n, 0.0) / pr.mu_n_per_rad2_s2)  # eq (2)
        rpm = omega * 60.0 / (2.0 * math.pi)
        values = {
            "thrust_n": self.raw_thrust_n() - self.thrust_tare_n + g(0.0, thrust_sigma),
            "torque_n_m": pr.torque_per_thrust_m * self.thrust_n
            + pr.torque_zero_offset_n_m  # eq (2)
            - self.torque_tare_n_m
            + g(0.0, pr.torque_noise_n_m * noise),
            "voltage_v": self.voltage_v + g(0.0, pr.voltage_noise_v),
            "current_a": self.current_a + g(0.0, pr.current_noise_a),
            "rpm": max(0.0, rpm + g(0.0, pr.rpm_noise)) if rpm > 1.0 else 0.0,
            "motor_temp_c": self.temp_c + g(0.0, 0.05),
        }
        for f in self.active_faults("stuck", throttle_us):
            if f.frozen is None:
                f.frozen = values[f.fault.channel]
            values[f.fault.channel] = f.frozen
        return values
