"""PX4's hover-thrust estimator (``MPC_USE_HTE``), kept as the mass the collective must carry.

PX4 estimates the normalised thrust that hovers the vehicle and scales the position loop's
collective by it, so an unmodelled payload is carried within seconds instead of waiting for the
velocity integrator. Our firmware's position loop works in newtons (eq 15, F = m (a - g e_3)),
so the same estimate is kept as a mass: the hover mass m_h with

    F_z,body cos(tilt) = m_h (g - a_down)       (vertical force balance, NED)

measured from the commanded collective, the tilt of the attitude estimate and the vertical
acceleration (a difference of the velocity estimate over :data:`ACC_BASELINE_S`), low-passed with
:data:`TAU_S`. As PX4 does, it only learns in the air and when the vehicle is not manoeuvring hard
(``HTE_ACC_GATE``, ``HTE_VZ_THR``). It starts from the controller model's mass (the analogue of
``MPC_THR_HOVER``) and restarts there whenever that mass changes: a companion that pushes
``MQ_MASS`` (the paper's adaptive controller) gives the position loop its mass back.
"""

from __future__ import annotations

import math
from collections import deque

#: time constant of the estimate (s): slower than the position loop (crossover ~3.5 rad/s)
TAU_S = 1.5
#: baseline of the velocity difference that measures the vertical acceleration (s)
ACC_BASELINE_S = 0.1
#: the estimate stays within these multiples of the model mass (PX4 clamps the hover thrust too)
MIN_RATIO, MAX_RATIO = 0.5, 3.0


class HoverThrustEstimator:
    """The hover mass m_h (kg) the position loop uses in eq (15) when ``MPC_USE_HTE`` = 1."""

    def __init__(self, model_mass_kg: float, dt_s: float, *, acc_gate_m_s2: float = 3.0, vz_gate_m_s: float = 2.0):
        self.dt_s = dt_s
        self.acc_gate_m_s2 = acc_gate_m_s2
        self.vz_gate_m_s = vz_gate_m_s
        self._window = max(1, round(ACC_BASELINE_S / dt_s))
        self._vz: deque[float] = deque(maxlen=self._window + 1)
        self.model_mass_kg = model_mass_kg
        self.mass_kg = model_mass_kg
        #: samples used since the last reset
        self.updates = 0

    def reset(self, model_mass_kg: float) -> None:
        """Start again from the model's mass (takeoff, or a new ``MQ_MASS``)."""
        self.model_mass_kg = model_mass_kg
        self.mass_kg = model_mass_kg
        self._vz.clear()
        self.updates = 0

    def update(self, collective_n: float, cos_tilt: float, vel_down_m_s: float, gravity_m_s2: float) -> None:
        """One position-loop step in the air: learn from the vertical force balance if not manoeuvring."""
        self._vz.append(vel_down_m_s)
        if len(self._vz) <= self._window:
            return
        a_down = (self._vz[-1] - self._vz[0]) / (self._window * self.dt_s)
        if abs(a_down) > self.acc_gate_m_s2 or abs(vel_down_m_s) > self.vz_gate_m_s or collective_n <= 0.0:
            return
        measured_kg = collective_n * cos_tilt / (gravity_m_s2 - a_down)
        if not math.isfinite(measured_kg):
            return
        alpha = self.dt_s / (TAU_S + self.dt_s)
        m = self.mass_kg + alpha * (measured_kg - self.mass_kg)
        lo, hi = MIN_RATIO * self.model_mass_kg, MAX_RATIO * self.model_mass_kg
        self.mass_kg = min(max(m, lo), hi)
        self.updates += 1
