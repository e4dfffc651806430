"""The simulated vehicle's battery: energy drawn by the rotors (eq 3) and the avionics, the pack's sag."""

from __future__ import annotations

import math
from collections.abc import Sequence

from bench.model.vehicle import VehicleSpec

#: 6S from 4.2 V/cell full to 3.5 V/cell at the usable limit
CELL_FULL_V, CELL_EMPTY_V = 4.2, 3.5
#: the pack's internal resistance
PACK_RESISTANCE_OHM = 0.03


class Battery:
    """Energy drawn from P = sum gamma f^k + avionics (the vehicle's rotor law: k = 1.5 in eq 3);
    open-circuit voltage linear in the charge."""

    def __init__(self, spec: VehicleSpec) -> None:
        self._usable_j = spec.battery.usable_energy_wh * 3600.0
        self._cells = spec.battery.cells
        self._gamma = spec.rotor.gamma_w_per_n1_5
        self._k = spec.rotor.power_exponent
        self._avionics_w = spec.battery.avionics_power_w
        self.remaining = 1.0
        self.voltage_v = self._cells * CELL_FULL_V
        self.current_a = 0.0

    def set_remaining(self, fraction: float) -> None:
        self.remaining = min(max(fraction, 0.0), 1.0)
        self.voltage_v = self._ocv()

    def _ocv(self) -> float:
        return self._cells * (CELL_EMPTY_V + (CELL_FULL_V - CELL_EMPTY_V) * self.remaining)

    def update(self, rotor_thrust_n: Sequence[float], dt_s: float) -> None:
        if self._k == 1.5:
            rotors = sum(f * math.sqrt(f) for f in rotor_thrust_n if f > 0.0)  # eq (3)
        else:
            rotors = sum(f**self._k for f in rotor_thrust_n if f > 0.0)
        power = self._avionics_w + self._gamma * rotors
        self.remaining = max(0.0, self.remaining - power * dt_s / self._usable_j)
        ocv = self._ocv()
        disc = ocv * ocv - 4.0 * power * PACK_RESISTANCE_OHM
        # V = OCV - I R with I = P / V
        self.voltage_v = 0.5 * (ocv + math.sqrt(disc)) if disc > 0 else 0.5 * ocv
        self.current_a = power / self.voltage_v
