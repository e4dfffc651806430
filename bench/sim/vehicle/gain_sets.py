"""The rate-loop gains as PX4 firmware parameters, the airframe scale, and the two named gain sets.

PX4's rate controller (``src/modules/mc_rate_control``; parameters in
``mc_rate_control_params.c``, gains set in ``MulticopterRateControl::parameters_updated``, the
PID in ``src/lib/rate_control/rate_control.cpp``) outputs a *normalized* torque::

    torque_norm = K (P e + I integral(e) dt + D d(-omega)/dt)      (per axis; K the ideal-form gain)
    |integral term| <= INT_LIM                                      (normalized torque, not scaled by K)

The bench's rate loop (eq 21) outputs an angular acceleration ``alpha`` that it multiplies by the
model inertia. One **airframe scale** per axis, ``S`` (rad/s^2 per unit of normalized torque),
maps one onto the other: ``kp = S K P``, ``ki = S K I``, ``kd = S K D``, ``int_limit = S INT_LIM``.

Derivation of ``S`` (:func:`airframe_rate_scale`) on the nominal vehicle (2 kg, X, no payload):
PX4's allocator (``ControlAllocationPseudoInverse.cpp``) takes the pseudo-inverse of the
effectiveness matrix B (per unit actuator output: roll ``-CT y_i``, pitch ``CT x_i``, yaw
``CT km_i``) and normalizes its columns: roll and pitch by ``sqrt(max |col|^2 / (n/2))``, yaw by the
column's largest entry. For the X (``|x_i| = |y_i| = a``, n = 4) a unit roll or pitch command then
moves each actuator by ``+-sqrt(2)/2`` and a unit yaw command by ``+-1``, so a full normalized
command gives the torque::

    tau_rp = 4 CT a sqrt(2)/2 = 2 sqrt(2) CT a = 2 x 1.41421 x 20 N x 0.154752 m = 8.7541 N m
    tau_y  = 4 CT km             = 4 x 20 N x 0.016 m                          = 1.2800 N m

(``a = d/2 + l cos 45 deg = 0.06 + 0.134 x 0.70711`` m, ``CT`` = ``CA_ROTORn_CT`` = 20 N the thrust at
full output, ``km`` = ``CA_ROTORn_KM``; PX4 with a thrust-linear actuator, THR_MDL_FAC for the
quadratic motor). Divided by the nominal inertia (eq 13: Jxx = Jyy = 0.0114589, Jzz = 0.0219939
kg m^2)::

    S_roll = S_pitch = 8.7541 / 0.0114589 = 763.955 rad/s^2      S_yaw = 1.28 / 0.0219939 = 58.198 rad/s^2

The scale is the nominal airframe's, fixed: PX4's parameters are in fixed units, and what the
airframe carries (mass, CoG, inertia) reaches the loop through eq (21)'s model inertia instead.

The parameters are REAL32 (about 7 significant digits); the mapped gains are rounded to
:data:`GAIN_DIGITS` significant digits so that the ``bench`` set's parameters (its gains divided by
S) give back exactly 25, 150, 0.3 ... rad/s^2, also after a float32 trip through a .params file.

Named sets (:func:`gain_set`):

- ``bench``: the bench's own gains (the :class:`~bench.sim.vehicle.flight_controller.Gains`
  defaults, the firmware's default parameters). Its roll/pitch integral, 150 rad/s^2 per rad/s
  (:data:`BENCH_RP_INTEGRAL_1_S2`), was raised from 50 to stop tip-overs at takeoff with 1 kg at
  0.15 m: the integral must build the payload's torque before the vehicle tips on its feet.
- ``bench-i50``: the bench's gains with the roll/pitch integral at its earlier 50
  (:data:`EARLY_RP_INTEGRAL_1_S2`, PX4 units 0.0654). With it the fixed X carrying 1 kg unknown to
  the firmware tips over at take-off at 20 cm from the centre and not at 15 cm: the paper's result
  for the conventional quadrotor (``docs/results.md``).
- ``px4``: PX4's published defaults (:data:`PX4_DEFAULTS`), mapped by the same scale. PX4's roll
  I (0.2) gives 152.8 rad/s^2 per rad/s, close to the bench's 150: the set keeps it (it is PX4's
  value; substituting the bench's earlier 50 would make it neither set). PX4's P and D give a rate
  loop about 4.6x (P) and 7.6x (D) stiffer than the bench's on this airframe, whose control
  authority per inertia is high.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType
from typing import Literal, get_args

import numpy as np

from bench.model.geometry import X_CONFIG_RAD, rotor_positions_body_m
from bench.model.mass import mass_properties
from bench.model.vehicle import VehicleSpec

Vec3 = tuple[float, float, float]

#: the names of the named gain sets (``sim_spec(gains=...)``, ``bench sim --gains``, ``sim://?gains=``)
GainSet = Literal["bench", "bench-i50", "px4"]
GAIN_SETS: tuple[GainSet, ...] = get_args(GainSet)
#: per axis: (P, I, D, K, integrator limit) parameter names, roll, pitch, yaw
AXIS_PARAMS = (
    ("MC_ROLLRATE_P", "MC_ROLLRATE_I", "MC_ROLLRATE_D", "MC_ROLLRATE_K", "MC_RR_INT_LIM"),
    ("MC_PITCHRATE_P", "MC_PITCHRATE_I", "MC_PITCHRATE_D", "MC_PITCHRATE_K", "MC_PR_INT_LIM"),
    ("MC_YAWRATE_P", "MC_YAWRATE_I", "MC_YAWRATE_D", "MC_YAWRATE_K", "MC_YR_INT_LIM"),
)
RATE_PARAMS = tuple(name for axis in AXIS_PARAMS for name in axis)
#: significant digits of a mapped gain (REAL32 parameters carry about 7)
GAIN_DIGITS = 6

#: PX4's defaults (PX4-Autopilot, src/modules/mc_rate_control/mc_rate_control_params.c)
PX4_DEFAULTS: Mapping[str, float] = MappingProxyType(
    {
        "MC_ROLLRATE_P": 0.15,
        "MC_ROLLRATE_I": 0.2,
        "MC_ROLLRATE_D": 0.003,
        "MC_ROLLRATE_K": 1.0,
        "MC_RR_INT_LIM": 0.30,
        "MC_PITCHRATE_P": 0.15,
        "MC_PITCHRATE_I": 0.2,
        "MC_PITCHRATE_D": 0.003,
        "MC_PITCHRATE_K": 1.0,
        "MC_PR_INT_LIM": 0.30,
        "MC_YAWRATE_P": 0.2,
        "MC_YAWRATE_I": 0.1,
        "MC_YAWRATE_D": 0.0,
        "MC_YAWRATE_K": 1.0,
        "MC_YR_INT_LIM": 0.30,
    }
)

#: the bench's roll/pitch rate integral (rad/s^2 per rad/s): raised from 50 to stop tip-overs at
#: takeoff with 1 kg at 0.15 m (50 tipped one seed in four past 60 deg; 150 keeps all under 26 deg)
BENCH_RP_INTEGRAL_1_S2 = 150.0
#: ... and its earlier value, the ``bench-i50`` set
EARLY_RP_INTEGRAL_1_S2 = 50.0
#: the bench's rate gains in its own units (the flight controller's Gains defaults), roll, pitch, yaw
BENCH_RATE_KP_1_S: Vec3 = (25.0, 25.0, 10.0)
BENCH_RATE_KI_1_S2: Vec3 = (BENCH_RP_INTEGRAL_1_S2, BENCH_RP_INTEGRAL_1_S2, 10.0)
BENCH_RATE_KD: Vec3 = (0.3, 0.3, 0.0)
BENCH_RATE_INT_LIMIT_RAD_S2: Vec3 = (150.0, 150.0, 40.0)


def airframe_rate_scale(spec: VehicleSpec) -> Vec3:
    """S per axis (rad/s^2 per unit of PX4 normalized torque) of ``spec``'s nominal X (module docstring).

    The full normalized torque through PX4's normalized pseudo-inverse allocation of the X,
    divided by the nominal inertia (eq 13).
    """
    mp = mass_properties(spec, X_CONFIG_RAD)
    r = rotor_positions_body_m(X_CONFIG_RAD, spec.body.width_m, spec.arm.length_m) - mp.cog_body_m  # eq (1)
    ct = spec.rotor.max_thrust_n
    b = np.vstack([-ct * r[:, 1], ct * r[:, 0], ct * np.asarray(spec.rotor.yaw_coeff_m, dtype=float)])
    mix = np.linalg.pinv(b)  # 4 x 3: actuator per unit torque
    n = mix.shape[0]
    rp_scale = math.sqrt(max(float(mix[:, 0] @ mix[:, 0]), float(mix[:, 1] @ mix[:, 1])) / (n / 2.0))
    yaw_scale = float(mix[:, 2].max())
    j = mp.inertia_body_kg_m2
    # a full normalized command gives 1 / scale N m (the column normalization's inverse)
    return (1.0 / rp_scale / float(j[0, 0]), 1.0 / rp_scale / float(j[1, 1]), 1.0 / yaw_scale / float(j[2, 2]))


def _round_gain(x: float) -> float:
    if x == 0.0 or not math.isfinite(x):
        return x
    return round(x, GAIN_DIGITS - 1 - math.floor(math.log10(abs(x))))


def rate_gains(params: Mapping[str, float], scale: Vec3) -> tuple[Vec3, Vec3, Vec3, Vec3]:
    """(kp 1/s, ki 1/s^2, kd -, integral limit rad/s^2) per axis from the MC_* parameters and S."""
    kp, ki, kd, lim = [], [], [], []
    for (p, i, d, k, int_lim), s in zip(AXIS_PARAMS, scale, strict=True):
        gain = s * params[k]
        kp.append(_round_gain(gain * params[p]))
        ki.append(_round_gain(gain * params[i]))
        kd.append(_round_gain(gain * params[d]))
        lim.append(_round_gain(s * params[int_lim]))  # PX4: the limit is not scaled by K
    return (kp[0], kp[1], kp[2]), (ki[0], ki[1], ki[2]), (kd[0], kd[1], kd[2]), (lim[0], lim[1], lim[2])


def gain_set(name: str, spec: VehicleSpec) -> dict[str, float]:
    """The MC_* parameter values of the named set (:data:`GAIN_SETS`) on ``spec``; ValueError otherwise."""
    if name == "px4":
        return dict(PX4_DEFAULTS)
    if name not in ("bench", "bench-i50"):
        raise ValueError(f"gain set must be one of {', '.join(GAIN_SETS)}, got {name!r}")
    ki_1_s2 = BENCH_RATE_KI_1_S2
    if name == "bench-i50":
        ki_1_s2 = (EARLY_RP_INTEGRAL_1_S2, EARLY_RP_INTEGRAL_1_S2, BENCH_RATE_KI_1_S2[2])
    out: dict[str, float] = {}
    scale = airframe_rate_scale(spec)
    for axis, (p, i, d, k, int_lim) in enumerate(AXIS_PARAMS):
        s = scale[axis]
        out[p], out[i], out[d] = BENCH_RATE_KP_1_S[axis] / s, ki_1_s2[axis] / s, BENCH_RATE_KD[axis] / s
        out[k], out[int_lim] = 1.0, BENCH_RATE_INT_LIMIT_RAD_S2[axis] / s
    return out
