"""What the vehicle link reads of the flight controller for the companion: plain samples, no I/O.

:class:`~.companion_link.CompanionLink` fills a :class:`FlightSample` from MAVLink; the lockstep
simulation (:mod:`bench.companion.lockstep`) fills one from the simulated vehicle directly; the
companion's decision object (:mod:`bench.companion.decision`) takes them in.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from bench.model.rotor import thrust_from_output_n


def thrust_from_outputs(outputs: Sequence[float], ct_n: Sequence[float]) -> tuple[float, float, float, float]:
    """Rotor thrust from PX4's normalised motor outputs u_i: f_i = CA_ROTORn_CT u_i^2 (N, u clamped to 0..1)."""
    f = [float(v) for v in thrust_from_output_n(outputs[:4], ct_n[:4])]
    return (f[0], f[1], f[2], f[3])


@dataclass(frozen=True)
class FlightSample:
    """The flight controller's state at one instant (MAVLink: ACTUATOR_OUTPUT_STATUS, ATTITUDE,
    LOCAL_POSITION_NED, EXTENDED_SYS_STATE)."""

    #: seconds on the companion's clock
    time_s: float
    #: per-rotor thrust, N (paper rotor i = index i - 1), from the outputs through the rotor model
    rotor_thrust_n: tuple[float, float, float, float]
    #: roll, pitch (rad, the autopilot's estimate)
    roll_rad: float
    pitch_rad: float
    #: body rates p, q, r (rad/s)
    rates_body_rad_s: tuple[float, float, float]
    #: velocity, NED (m/s)
    vel_ned_m_s: tuple[float, float, float]
    #: in the air (MAV_LANDED_STATE_IN_AIR) and armed
    airborne: bool
    #: armed (HEARTBEAT's MAV_MODE_FLAG_SAFETY_ARMED), in the air or not
    armed: bool = False

    @property
    def tilt_rad(self) -> float:
        """Angle between the body z axis and the vertical."""
        return math.acos(max(-1.0, min(1.0, math.cos(self.roll_rad) * math.cos(self.pitch_rad))))
