"""What the model expects of the grid: the X configuration's hover power against the optimum's.

With the CoG at r_c from the body centre, the X configuration (rotors at R from the centre)
carries the weight W on unequal thrusts: on an axis f = W/4 (1 +- sqrt(2) r_c/R), on a diagonal
f = W/4 (1 +- 2 r_c/R) for the two rotors on it and W/4 for the other two. With P = gamma f^1.5
(eq 3) and (1 + e)^1.5 + (1 - e)^1.5 = 2 + 3/4 e^2 + O(e^4), both give

    P_X / P_equal = 1 + 3/4 (r_c / R)^2 + O((r_c / R)^4)

and where the morphing vehicle can reach equal thrusts (the CoG under the rotor centroid) its
hover power is P_equal, so t_morph / t_X is that ratio, less the avionics' share of the power.
:func:`expected` gives the formula, the model's exact figures (:func:`bench.model.metrics.evaluate`
at X, :func:`bench.model.morphology.optimal_morphology`) and the flight-time ratio with the
avionics, for one payload.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bench.model.geometry import X_CONFIG_RAD, rotor_positions_body_m
from bench.model.metrics import evaluate, flight_time_min
from bench.model.morphology import optimal_morphology
from bench.model.rotor import power_w
from bench.model.vehicle import Payload, VehicleSpec


@dataclass(frozen=True)
class Expected:
    """The model's figures for one payload, X against the optimal morphology."""

    cog_offset_m: float  # r_c: the CoG's distance from the body centre at X
    rotor_radius_m: float  # R: the rotors' distance from the centre at X
    #: 1 + 3/4 (r_c / R)^2
    formula_power_ratio: float
    #: hover power at X and at the optimum, sum of eq (3), W
    power_x_w: float
    power_opt_w: float
    #: four equal thrusts carrying the weight: 4 gamma (W/4)^1.5, the least any morphology needs, W
    power_equal_w: float
    #: flight time at X and at the optimum (avionics included), min
    flight_time_x_min: float
    flight_time_opt_min: float
    thrust_x_n: tuple[float, float, float, float]
    equal_thrust_reachable: bool

    @property
    def power_ratio(self) -> float:
        """P_X / P_opt of the model (the formula's exact counterpart)."""
        return self.power_x_w / self.power_opt_w

    @property
    def flight_time_ratio(self) -> float:
        """t_opt / t_X of the model, avionics included."""
        return self.flight_time_opt_min / self.flight_time_x_min


def expected(spec: VehicleSpec, payload: Payload) -> Expected:
    """The model's figures for ``payload`` (see the module docstring)."""
    x = evaluate(spec, np.asarray(X_CONFIG_RAD), payload)
    best = optimal_morphology(spec, payload)
    r_c = float(np.hypot(*np.asarray(x.mass.cog_body_m)[:2]))
    rotors = rotor_positions_body_m(np.asarray(X_CONFIG_RAD), spec.body.width_m, spec.arm.length_m)
    radius = float(np.hypot(rotors[0, 0], rotors[0, 1]))
    p_x, p_opt = float(x.power_w), float(best.figures.power_w)
    weight_n = (spec.total_mass_kg + payload.mass_kg) * spec.gravity_m_s2
    p_equal = 4.0 * float(power_w(weight_n / 4.0, spec.rotor.gamma_w_per_n1_5))  # eq (3), four equal rotors
    f = [float(v) for v in x.thrust_n]
    return Expected(
        cog_offset_m=r_c,
        rotor_radius_m=radius,
        formula_power_ratio=1.0 + 0.75 * (r_c / radius) ** 2,
        power_x_w=p_x,
        power_opt_w=p_opt,
        power_equal_w=p_equal,
        flight_time_x_min=float(flight_time_min(spec, p_x)),
        flight_time_opt_min=float(flight_time_min(spec, p_opt)),
        thrust_x_n=(f[0], f[1], f[2], f[3]),
        equal_thrust_reachable=bool(best.equal_thrust_reachable),
    )


def formula_flight_time_ratio(spec: VehicleSpec, e: Expected) -> float:
    """t_morph / t_X by the formula, with the avionics: (P_eq (1 + 3/4 (r_c/R)^2) + P_av) / (P_eq + P_av)."""
    p_av = spec.battery.avionics_power_w
    return (e.power_equal_w * e.formula_power_ratio + p_av) / (e.power_equal_w + p_av)
