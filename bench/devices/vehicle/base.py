"""The vehicle device: what flight scripts use, whichever backend flies (MAVSDK link or a recording).

:class:`Vehicle` is satisfied by :class:`bench.devices.vehicle.hw.VehicleLink` (a live autopilot,
real or simulated, over MAVSDK) and :class:`bench.devices.vehicle.replay.ReplayVehicle` (a
recording). :func:`bench.devices.vehicle.open.open_vehicle` picks one from a connection string.
A script written against :class:`Vehicle` flies the sim, a Pixhawk and a replay unchanged::

    async with open_vehicle("sim://?seed=3") as vehicle:
        await vehicle.wait_healthy()
        async with vehicle.flight_guard():
            await vehicle.arm()
            await vehicle.takeoff(2.0)
            await vehicle.start_offboard((0.0, 0.0, -2.0))
            await vehicle.sleep(10.0)
            await vehicle.land()

Positions are NED in m from home, velocities m/s, yaw in degrees (as MAVSDK's offboard plugin).
Every wait has a deadline (:class:`bench.errors.DeviceTimeout`); the geofence
(:class:`FlightLimits`) is checked in our code before anything is sent.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import AsyncIterator, Sequence
from contextlib import AbstractAsyncContextManager, asynccontextmanager
from dataclasses import dataclass
from types import TracebackType
from typing import TYPE_CHECKING, Literal, Protocol, TypeVar, runtime_checkable

from bench.errors import FlightLimitExceeded

if TYPE_CHECKING:
    from mavsdk.asyncio.plugins.telemetry import FlightMode


@dataclass(frozen=True)
class FlightLimits:
    """A geofence around home, enforced before any setpoint leaves the script (m, NED)."""

    max_altitude_m: float = 10.0
    max_horizontal_m: float = 20.0

    def check_altitude(self, alt_m: float) -> None:
        if not (math.isfinite(alt_m) and 0.0 < alt_m <= self.max_altitude_m):
            raise FlightLimitExceeded(f"altitude {alt_m:g} m is outside 0..{self.max_altitude_m:g} m", field="alt")

    def check_position(self, pos_ned_m: Sequence[float]) -> None:
        north, east, down = (float(v) for v in pos_ned_m)
        if not all(math.isfinite(v) for v in (north, east, down)):
            raise FlightLimitExceeded(f"setpoint {tuple(pos_ned_m)} is not finite", field="pos")
        if math.hypot(north, east) > self.max_horizontal_m:
            raise FlightLimitExceeded(
                f"setpoint ({north:g}, {east:g}) m is more than {self.max_horizontal_m:g} m from home", field="pos"
            )
        self.check_altitude(-down)


@dataclass(frozen=True)
class PositionSample:
    """One LOCAL_POSITION_NED sample (m, m/s)."""

    pos_ned_m: tuple[float, float, float]
    vel_ned_m_s: tuple[float, float, float]


@dataclass(frozen=True)
class MissionItem:
    """One item of a mission as a flight script writes it (NED m from home; the backends convert).

    ``takeoff``: climb to ``-pos_ned_m[2]`` above home where the vehicle is; ``waypoint``: fly to
    ``pos_ned_m``, reached within ``acceptance_m`` (0: the autopilot's default), then hold ``hold_s``;
    ``gripper``: grab (``grab``) or release (MAV_CMD_DO_GRIPPER); ``land``: land here; ``rtl``: return
    to launch and land. On MAVLink they are MISSION_ITEM_INTs (MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    MAV_FRAME_MISSION for the DO items), one per item, so item ``i`` is mission seq ``i``.
    """

    kind: Literal["takeoff", "waypoint", "gripper", "land", "rtl"]
    pos_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    hold_s: float = 0.0
    acceptance_m: float = 0.0
    grab: bool = False


@runtime_checkable
class Vehicle(Protocol):
    """One autopilot as a flight script sees it. Use as an async context manager."""

    #: the geofence every takeoff altitude and setpoint is checked against
    limits: FlightLimits

    async def close(self) -> None:
        """End the session (a live vehicle keeps doing what it was told last)."""
        ...

    async def __aenter__(self) -> Vehicle: ...

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None: ...

    # --- state -----------------------------------------------------------------------------
    async def wait_healthy(self, timeout_s: float = 20.0) -> None:
        """Wait until global position, home and the pre-arm checks are OK."""
        ...

    async def position(self, timeout_s: float = 2.0) -> PositionSample:
        """The next position sample."""
        ...

    async def wait_position(
        self, pos_ned_m: Sequence[float], *, tolerance_m: float = 0.2, timeout_s: float = 20.0
    ) -> PositionSample:
        """Wait until the vehicle is within ``tolerance_m`` of ``pos_ned_m``."""
        ...

    async def wait_flight_mode(self, mode: FlightMode, timeout_s: float = 5.0) -> None:
        """Wait until the autopilot reports ``mode`` (MAVSDK's ``telemetry.FlightMode``)."""
        ...

    async def wait_disarmed(self, timeout_s: float = 30.0) -> None:
        """Wait until the vehicle is disarmed."""
        ...

    async def sleep(self, duration_s: float) -> None:
        """Let ``duration_s`` seconds of flight pass (wall time live; recorded time in a replay)."""
        ...

    # --- commands --------------------------------------------------------------------------
    async def arm(self) -> None: ...

    async def disarm(self) -> None: ...

    async def emergency_stop(self) -> None:
        """Cut the motors now (forced disarm, also in the air)."""
        ...

    async def terminate(self) -> None:
        """Flight termination (MAV_CMD_DO_FLIGHTTERMINATION): the autopilot stops the motors, in the
        air too, and latches (PX4: until a reboot). The e-stop asked twice."""
        ...

    async def takeoff(self, alt_m: float | None = None, *, tolerance_m: float = 0.2, timeout_s: float = 30.0) -> None:
        """Take off to ``alt_m`` above home (None: MIS_TAKEOFF_ALT) and wait until there."""
        ...

    async def set_position(self, pos_ned_m: Sequence[float], yaw_deg: float = 0.0) -> None:
        """Update the offboard position setpoint."""
        ...

    async def start_offboard(self, pos_ned_m: Sequence[float], yaw_deg: float = 0.0) -> None:
        """Set a first setpoint, then switch to OFFBOARD."""
        ...

    async def stop_offboard(self) -> None:
        """Leave OFFBOARD (the autopilot holds position)."""
        ...

    async def land(self, *, wait_disarmed: bool = True, timeout_s: float = 60.0) -> None:
        """Land here; by default wait for the auto-disarm."""
        ...

    async def gripper(self, grab: bool, instance: int = 1) -> None:
        """Grab or release."""
        ...

    async def upload_mission(self, items: Sequence[MissionItem]) -> None:
        """Replace the vehicle's mission (checked against the geofence first)."""
        ...

    async def start_mission(self) -> None:
        """Fly the mission (AUTO.MISSION; arm first)."""
        ...

    async def wait_mission_current(self, seq: int, timeout_s: float = 60.0) -> int:
        """Wait until the mission's current item is ``seq`` or later (or the mission is done); the current seq."""
        ...

    async def get_param(self, name: str) -> float:
        """A parameter's value (``VehicleCommandFailed`` if the vehicle has none)."""
        ...

    async def set_param(self, name: str, value: float) -> None:
        """Set a parameter, confirmed by the vehicle."""
        ...

    def flight_guard(self, *, land_timeout_s: float = 60.0) -> AbstractAsyncContextManager[Vehicle]:
        """On an exception or cancellation inside: land and wait for disarm; if that fails, cut the motors."""
        ...


def check_mission(limits: FlightLimits, items: Sequence[MissionItem]) -> None:
    """Every position of ``items`` inside the geofence (FlightLimitExceeded before anything is sent)."""
    for item in items:
        if item.kind == "waypoint":
            limits.check_position(item.pos_ned_m)
        elif item.kind == "takeoff":
            limits.check_altitude(-float(item.pos_ned_m[2]))


V = TypeVar("V", bound=Vehicle)


@asynccontextmanager
async def guard_flight(vehicle: V, *, land_timeout_s: float = 60.0) -> AsyncIterator[V]:
    """Every backend's flight guard: on an exception or cancellation inside, land and wait for the
    disarm (at most ``land_timeout_s``); if that fails in any way, cut the motors. Re-raises."""
    try:
        yield vehicle
    except BaseException:
        try:
            async with asyncio.timeout(land_timeout_s):
                await vehicle.land(wait_disarmed=True, timeout_s=land_timeout_s)
        except BaseException:
            await vehicle.emergency_stop()
        raise
