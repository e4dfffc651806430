"""What the companion's decision object takes in from the arm servos: a plain sample, no I/O.

The shell (:mod:`bench.companion.shell`) fills it from the Dynamixel driver's
:class:`~bench.devices.arms.base.ArmsState`; the lockstep simulation fills it from the simulated
vehicle directly. Its flight-controller counterpart, :class:`~bench.devices.vehicle.flight_sample.FlightSample`,
is what the vehicle link returns and lives with it in the devices layer.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ArmsSample:
    """The arm servos at one poll (the Dynamixel driver's :class:`~bench.devices.arms.base.ArmsState`)."""

    time_s: float
    #: measured arm angles, rad, the paper's theta_i (last good reading for a silent servo)
    theta_meas_rad: tuple[float, float, float, float]
    moving: bool
    #: arms (1..4) whose servo faulted or went silent
    faulted_arms: tuple[int, ...] = ()
