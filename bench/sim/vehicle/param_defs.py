"""The simulated firmware's parameters: every name the flight controller and commander read.

This table is the single source of the names, defaults, ranges and types: the firmware's
``.params`` file (``firmware_params/morphing_quad.params``) is checked against
:data:`DEFAULT_PARAMS` and :data:`INT_PARAMS`.

Custom ``MQ_*`` set (what the companion pushes, paper §IV-C):

- ``MQ_CTRL_MODE`` 0 conventional (fixed X geometry, CoG at the centre, nominal mass and
  inertia), 1 adaptive (the model below);
- ``MQ_MASS`` (kg), ``MQ_COG_X``/``MQ_COG_Y`` (m, body FRD, from the body centre), the inertia
  about the CoG ``MQ_JXX`` .. ``MQ_JYZ`` (kg m^2, body axes);
- ``MQ_ARMn_DEG`` (n = 1..4): the arm angles the firmware believes.

PX4 geometry ``CA_ROTORn_PX``/``PY`` (n = 0..3; paper rotor i = ``CA_ROTOR{i-1}``) are rotor
positions relative to the CoG (m, body FRD); ``CA_ROTORn_KM`` the signed torque/thrust ratio
(m, + for CCW), ``CA_ROTORn_CT`` the thrust at full output (N, thrust = CT u^2).

Derived rule (a modified firmware recomputing its geometry): setting any ``MQ_ARMn_DEG`` or
``MQ_COG_X/Y`` rewrites all ``CA_ROTORn_PX/PY`` from eq (1) minus the CoG. Setting a
``CA_ROTORn_P*`` directly overrides that until the next ``MQ_ARM``/``MQ_COG`` change: the
allocation (eq 22) always reads ``CA_ROTORn_PX/PY``.

Two firmware personalities (:data:`bench.devices.vehicle.firmware.FIRMWARES`): ``modified``, the
PX4 with the ``MQ_*`` set above (``firmware_params/README.md``), and ``stock``, PX4 as it ships:
the same table without any
``MQ_*`` name (:func:`param_table`), whose allocator takes ``CA_ROTORn_PX/PY`` only while disarmed
(:class:`bench.sim.vehicle.vehicle.SimVehicle` holds a change made while armed back until the
disarm, as PX4's ``ControlAllocator::Run`` does).

Rate-loop gains, PX4's own names, ranges and units (PX4-Autopilot
``src/modules/mc_rate_control/mc_rate_control_params.c``): ``MC_ROLLRATE_P/I/D/K``,
``MC_PITCHRATE_P/I/D/K``, ``MC_YAWRATE_P/I/D/K`` (normalized torque per rad/s, per rad, per
rad/s^2; K the ideal-form multiplier of P, I and D) and ``MC_RR_INT_LIM``/``MC_PR_INT_LIM``/
``MC_YR_INT_LIM`` (normalized torque). The bench maps them to its angular-acceleration gains with
one airframe scale per axis, 763.955 rad/s^2 (roll, pitch) and 58.198 rad/s^2 (yaw) per unit of
normalized torque: :mod:`bench.sim.vehicle.gain_sets` derives it. Their defaults are the ``bench``
gain set (the flight controller's :class:`~bench.sim.vehicle.flight_controller.Gains`); a range
without an upper end is PX4's (no ``@max``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from bench.devices.vehicle.firmware import MODIFIED_PREFIX, Firmware
from bench.errors import ParamError
from bench.model.geometry import X_CONFIG_RAD, rotor_positions_body_m
from bench.model.mass import mass_properties
from bench.model.vehicle import VehicleSpec
from bench.sim.vehicle.gain_sets import gain_set
from bench.vehicles import load_vehicle


@dataclass(frozen=True)
class ParamDef:
    """One parameter: default, allowed range (inclusive) and whether PX4 stores it as INT32."""

    default: float
    min: float
    max: float
    is_int: bool = False


def param_table(spec: VehicleSpec, firmware: Firmware = "modified") -> dict[str, ParamDef]:
    """Every parameter of ``firmware`` with its default for ``spec`` in the X configuration without payload."""
    x = X_CONFIG_RAD
    mp = mass_properties(spec, x)
    j = mp.inertia_body_kg_m2
    rotors = rotor_positions_body_m(x, spec.body.width_m, spec.arm.length_m) - mp.cog_body_m
    km = spec.rotor.yaw_coeff_m
    t: dict[str, ParamDef] = {
        "MQ_CTRL_MODE": ParamDef(1, 0, 1, is_int=True),
        "MQ_MASS": ParamDef(float(mp.mass_kg), 0.1, 50.0),
        "MQ_COG_X": ParamDef(float(mp.cog_body_m[0]), -1.0, 1.0),
        "MQ_COG_Y": ParamDef(float(mp.cog_body_m[1]), -1.0, 1.0),
        "MQ_JXX": ParamDef(float(j[0, 0]), 1e-5, 10.0),
        "MQ_JYY": ParamDef(float(j[1, 1]), 1e-5, 10.0),
        "MQ_JZZ": ParamDef(float(j[2, 2]), 1e-5, 10.0),
        "MQ_JXY": ParamDef(float(j[0, 1]), -10.0, 10.0),
        "MQ_JXZ": ParamDef(float(j[0, 2]), -10.0, 10.0),
        "MQ_JYZ": ParamDef(float(j[1, 2]), -10.0, 10.0),
    }
    lo_deg, hi_deg = spec.arm.theta_min_deg, spec.arm.theta_max_deg
    for n in range(4):
        t[f"MQ_ARM{n + 1}_DEG"] = ParamDef(float(np.degrees(x[n])), lo_deg, hi_deg)
    for n in range(4):
        t[f"CA_ROTOR{n}_PX"] = ParamDef(float(rotors[n, 0]), -2.0, 2.0)
        t[f"CA_ROTOR{n}_PY"] = ParamDef(float(rotors[n, 1]), -2.0, 2.0)
        t[f"CA_ROTOR{n}_KM"] = ParamDef(float(km[n]), -1.0, 1.0)
        t[f"CA_ROTOR{n}_CT"] = ParamDef(spec.rotor.max_thrust_n, 0.1, 200.0)
    t.update(
        {
            "MIS_TAKEOFF_ALT": ParamDef(2.5, 0.5, 100.0),  # m above home
            # AUTO.RTL (src/modules/navigator/rtl_params.c): PX4's defaults are 60 m and 30 m, for fields;
            # the bench flies in a lab (10 m geofence), so its airframe returns at 3 m and descends to 2 m
            "RTL_RETURN_ALT": ParamDef(3.0, 0.0, 150.0),  # m above home: climb to this, then fly home
            "RTL_DESCEND_ALT": ParamDef(2.0, 0.0, 100.0),  # m above home: descend to this over home, then land
            "MPC_TKO_SPEED": ParamDef(1.5, 0.1, 5.0),  # m/s climb in AUTO.TAKEOFF
            "MPC_USE_HTE": ParamDef(1, 0, 1, is_int=True),  # hover-thrust estimator (PX4's default: on)
            "MPC_XY_VEL_MAX": ParamDef(12.0, 0.1, 20.0),  # m/s
            "MPC_Z_VEL_MAX_UP": ParamDef(3.0, 0.1, 8.0),  # m/s
            "MPC_Z_VEL_MAX_DN": ParamDef(1.5, 0.1, 4.0),  # m/s
            "MPC_ACC_HOR": ParamDef(3.0, 0.5, 15.0),  # m/s^2
            "MPC_ACC_UP_MAX": ParamDef(4.0, 0.5, 15.0),  # m/s^2
            "MPC_ACC_DOWN_MAX": ParamDef(3.0, 0.5, 15.0),  # m/s^2
            "MPC_TILTMAX_AIR": ParamDef(45.0, 20.0, 89.0),  # deg
            "MPC_LAND_SPEED": ParamDef(0.7, 0.2, 3.0),  # m/s
            "COM_OF_LOSS_T": ParamDef(1.0, 0.0, 60.0),  # s without offboard setpoints -> hold
            "COM_DL_LOSS_T": ParamDef(10, 5, 300, is_int=True),  # s without GCS heartbeat -> land
            "COM_DISARM_LAND": ParamDef(2.0, -1.0, 20.0),  # s on the ground after landing -> disarm (<= 0: never)
            "BAT_LOW_THR": ParamDef(0.15, 0.12, 0.5),  # remaining fraction: warning
            "BAT_CRIT_THR": ParamDef(0.07, 0.05, 0.25),  # remaining fraction: land; arming denied
        }
    )
    t.update(_rate_gain_defs(spec))
    if firmware == "stock":
        return {k: v for k, v in t.items() if not k.startswith(MODIFIED_PREFIX)}
    return t


#: PX4's range of each rate-loop parameter (mc_rate_control_params.c; inf: PX4 gives no @max)
_RATE_RANGES: Mapping[str, tuple[float, float]] = MappingProxyType(
    {
        "MC_ROLLRATE_P": (0.01, 0.5),
        "MC_ROLLRATE_I": (0.0, math.inf),
        "MC_ROLLRATE_D": (0.0, 0.01),
        "MC_ROLLRATE_K": (0.01, 5.0),
        "MC_RR_INT_LIM": (0.0, math.inf),
        "MC_PITCHRATE_P": (0.01, 0.6),
        "MC_PITCHRATE_I": (0.0, math.inf),
        "MC_PITCHRATE_D": (0.0, math.inf),
        "MC_PITCHRATE_K": (0.01, 5.0),
        "MC_PR_INT_LIM": (0.0, math.inf),
        "MC_YAWRATE_P": (0.0, 0.6),
        "MC_YAWRATE_I": (0.0, math.inf),
        "MC_YAWRATE_D": (0.0, math.inf),
        "MC_YAWRATE_K": (0.01, 5.0),
        "MC_YR_INT_LIM": (0.0, math.inf),
    }
)


def _rate_gain_defs(spec: VehicleSpec) -> dict[str, ParamDef]:
    """The MC_* rate-loop parameters: PX4's ranges, the ``bench`` gain set as defaults."""
    return {name: ParamDef(value, *_RATE_RANGES[name]) for name, value in gain_set("bench", spec).items()}


#: parameters of the reference vehicle (``bench/vehicles/paper.toml``)
PARAM_TABLE: Mapping[str, ParamDef] = MappingProxyType(param_table(load_vehicle()))
#: name -> default value: the names the simulated firmware reads
DEFAULT_PARAMS: Mapping[str, float] = MappingProxyType({k: float(v.default) for k, v in PARAM_TABLE.items()})
#: parameters PX4 stores as INT32 (MAV_PARAM_TYPE 6); the rest are REAL32 (9)
INT_PARAMS: frozenset[str] = frozenset(k for k, v in PARAM_TABLE.items() if v.is_int)

_GEOMETRY_SOURCES = frozenset({"MQ_COG_X", "MQ_COG_Y"} | {f"MQ_ARM{n}_DEG" for n in range(1, 5)})


class ParamStore:
    """The firmware's live parameters: validated sets, the derived geometry rule, a change counter.

    :param spec: the vehicle whose geometry (d, l) the derived rule uses and whose defaults apply
    :param overrides: values replacing the defaults (e.g. from a .params file); unknown names or
        bad values raise :class:`bench.errors.ParamError`
    :param firmware: whose parameter set (``stock`` has no ``MQ_*``, so no derived geometry either)
    """

    def __init__(
        self, spec: VehicleSpec, overrides: Mapping[str, float] | None = None, *, firmware: Firmware = "modified"
    ) -> None:
        self._spec = spec
        self.firmware: Firmware = firmware
        self._defs = param_table(spec, firmware)
        self._values: dict[str, float] = {k: float(v.default) for k, v in self._defs.items()}
        self.view: Mapping[str, float] = MappingProxyType(self._values)
        #: incremented on every accepted change (the flight controller rebuilds its model on change)
        self.version = 0
        for name, value in (overrides or {}).items():
            if name not in self._defs:
                raise ParamError(f"unknown parameter {name} (the simulated {firmware} firmware has no such parameter)")
            reason = self._invalid(name, value)
            if reason:
                raise ParamError(f"{name}: {reason}")
            self._values[name] = float(value)

    def get(self, name: str) -> float | None:
        """Current value, or None for an unknown name."""
        return self._values.get(name)

    def set(self, name: str, value: float) -> bool:
        """Set a parameter; False (nothing changes) for an unknown name or a value out of range."""
        if name not in self._defs or self._invalid(name, value):
            return False
        self._values[name] = float(value)
        if name in _GEOMETRY_SOURCES:
            self._derive_geometry()
        self.version += 1
        return True

    def why_invalid(self, name: str, value: float) -> str | None:
        """A reason the value would be refused, or None if :meth:`set` would accept it."""
        if name not in self._defs:
            return "unknown parameter"
        return self._invalid(name, value)

    def _invalid(self, name: str, value: float) -> str | None:
        d = self._defs[name]
        try:
            v = float(value)
        except (TypeError, ValueError):
            return f"not a number: {value!r}"
        if not math.isfinite(v):
            return f"must be finite, got {v}"
        if d.max == math.inf and v < d.min:
            return f"{v:g} below the minimum {d.min:g}"
        if not d.min <= v <= d.max:
            return f"{v:g} outside [{d.min:g}, {d.max:g}]"
        if d.is_int and v != round(v):
            return f"must be an integer, got {v:g}"
        return None

    def _derive_geometry(self) -> None:
        """CA_ROTORn_PX/PY from MQ_ARMn_DEG (eq 1) relative to MQ_COG_X/Y."""
        theta = np.radians([self._values[f"MQ_ARM{n}_DEG"] for n in range(1, 5)])
        r = rotor_positions_body_m(theta, self._spec.body.width_m, self._spec.arm.length_m)  # eq (1)
        cx, cy = self._values["MQ_COG_X"], self._values["MQ_COG_Y"]
        for n in range(4):
            self._values[f"CA_ROTOR{n}_PX"] = float(r[n, 0] - cx)
            self._values[f"CA_ROTOR{n}_PY"] = float(r[n, 1] - cy)
