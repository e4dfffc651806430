"""Rotor thrust, torque and power, eq (2)-(3).

    f_i = mu w_i^2,   tau_i = kappa w_i^2 = (kappa/mu) f_i               # eq (2)
    P_i = gamma_paper sqrt(f_i^3 / (2 rho S))                             # eq (3), as printed
    P_i = 8.9 sqrt(f_i^3)                                                 # eq (23), the paper's fit

The bench carries the *combined* coefficient of eq (23), ``gamma_w_per_n1_5`` = gamma_paper /
sqrt(2 rho S) (W/N^1.5: the 8.9 of eq 23, or the stand's fit), and computes P = gamma f^1.5 with it.
Eq (3)'s own gamma is the loss factor over momentum theory's ideal rotor: for the 7-inch disk
(S = pi 0.0889^2 m^2, rho = 1.225 kg/m^3) 1 / sqrt(2 rho S) = 4.055 W/N^1.5, so the paper's 8.9 is
gamma_paper = 2.195, a figure of merit of 0.456 (``docs/model.md``, ``scripts/departures.py``).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


def thrust_n(omega_rad_s: npt.ArrayLike, mu_n_per_rad2_s2: float) -> FloatArray:
    """Rotor thrust from its speed, eq (2)."""
    out: FloatArray = mu_n_per_rad2_s2 * np.square(np.asarray(omega_rad_s, dtype=float))  # eq (2)
    return out


def thrust_from_output_n(output: npt.ArrayLike, ct_n: npt.ArrayLike) -> FloatArray:
    """Rotor thrust from PX4's normalised motor output u (eq 2 with w proportional to u): f = CA_ROTORn_CT u^2,
    u clamped to 0..1 (N)."""
    u = np.clip(np.asarray(output, dtype=float), 0.0, 1.0)
    out: FloatArray = np.asarray(ct_n, dtype=float) * np.square(u)  # eq (2)
    return out


def omega_rad_s(thrust_n_: npt.ArrayLike, mu_n_per_rad2_s2: float) -> FloatArray:
    """Rotor speed that gives a thrust (inverse of eq 2); negative thrust clips to 0."""
    out: FloatArray = np.sqrt(np.clip(np.asarray(thrust_n_, dtype=float), 0.0, None) / mu_n_per_rad2_s2)
    return out


def yaw_torque_n_m(thrust_n_: npt.ArrayLike, yaw_coeff_m: npt.ArrayLike) -> FloatArray:
    """Reaction torque about body z per rotor: signed (kappa/mu) f_i, eq (2)."""
    out: FloatArray = np.asarray(yaw_coeff_m, dtype=float) * np.asarray(thrust_n_, dtype=float)  # eq (2)
    return out


def power_w(thrust_n_: npt.ArrayLike, gamma_w_per_n1_5: float, exponent: float = 1.5) -> FloatArray:
    """Electrical power per rotor, P = gamma sqrt(f^3) with the combined coefficient of eq (23) (eq 3
    with gamma / sqrt(2 rho S) folded into one number); negative thrust counts as 0.

    ``exponent`` k generalises the law to P = gamma f^k (a simulated plant's rotors may follow another)."""
    f = np.clip(np.asarray(thrust_n_, dtype=float), 0.0, None)
    if exponent == 1.5:
        out: FloatArray = gamma_w_per_n1_5 * f * np.sqrt(f)  # eq (3): f sqrt(f) = sqrt(f^3)
    else:
        out = gamma_w_per_n1_5 * np.power(f, exponent)
    return out


def ideal_gamma(air_density_kg_m3: float, disk_area_m2: float) -> float:
    """Momentum-theory gamma, 1/sqrt(2 rho S): the lower bound any real rotor exceeds."""
    return float(1.0 / np.sqrt(2.0 * air_density_kg_m3 * disk_area_m2))
