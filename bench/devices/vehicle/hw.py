"""The vehicle link for flight scripts: a thin asyncio layer over MAVSDK 4 (native binding).

::

    async with await VehicleLink.connect("udpin://0.0.0.0:14540") as link:
        await link.wait_healthy()
        async with link.flight_guard():          # on any error: land (or cut the motors)
            await link.arm()
            await link.takeoff(2.0)
            await link.start_offboard((1.0, 0.0, -2.0))
            await link.wait_position((1.0, 0.0, -2.0), tolerance_m=0.2)
            await link.stop_offboard()
            await link.land()

The same code flies the simulated autopilot (``bench sim``) and a Pixhawk. Safety lives here,
in our code: every takeoff altitude and position setpoint is checked against
:class:`FlightLimits` before anything is sent (:class:`bench.errors.FlightLimitExceeded`);
:meth:`VehicleLink.emergency_stop` cuts the motors at once (forced disarm, MAVSDK ``kill``);
:meth:`VehicleLink.flight_guard` lands on an exception or cancellation and cuts the motors if
landing cannot be commanded. Every wait has a deadline (:class:`bench.errors.DeviceTimeout`);
a refused command raises :class:`bench.errors.VehicleCommandFailed` with MAVSDK's reason.

``connect(url, recorder=rec)`` records every command to ``/vehicle/command`` and the telemetry to
``/vehicle/state``, ``/vehicle/rotors`` and ``/vehicle/mode`` while connected
(:mod:`bench.devices.vehicle.recording`). :class:`VehicleLink` is a :class:`bench.devices.vehicle.base.Vehicle`.
"""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import AsyncIterator, Awaitable, Callable, Sequence
from contextlib import AbstractAsyncContextManager, aclosing, nullcontext
from types import TracebackType
from typing import Any, Literal

from mavsdk import logging as mavsdk_logging
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk, MavsdkError
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.gripper import GripperAsync
from mavsdk.asyncio.plugins.mission_raw import MissionItem as RawMissionItem
from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync, PositionNedYaw
from mavsdk.asyncio.plugins.param import ParamAsync, ParamError, ParamResult
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

from bench.devices.uri import MAVLINK_SCHEMES, parse
from bench.devices.vehicle.base import FlightLimits, MissionItem, PositionSample, check_mission, guard_flight
from bench.devices.vehicle.recording import LinkRecording, gripper_args, position_args
from bench.errors import DeviceTimeout, VehicleCommandFailed
from bench.telemetry.recorder import Recorder

DEFAULT_URL = "udpin://0.0.0.0:14540"


def _sample(pv: Any) -> PositionSample:
    p, v = pv.position, pv.velocity
    return PositionSample((p.north_m, p.east_m, p.down_m), (v.north_m_s, v.east_m_s, v.down_m_s))


#: MAVSDK's own log (its C++ core, ``[12:00:00|Debug] MAVLink: info: Armed (system_impl.cpp:390)``)
#: goes to this Python logger, not to the terminal: ``bench --verbose`` shows it (bench/logs.py)
MAVSDK_LOG = logging.getLogger("mavsdk")
_MAVSDK_LEVELS = {
    mavsdk_logging.LogLevel.DEBUG: logging.DEBUG,
    mavsdk_logging.LogLevel.INFO: logging.INFO,
    mavsdk_logging.LogLevel.WARN: logging.WARNING,
    mavsdk_logging.LogLevel.ERROR: logging.ERROR,
}
_mavsdk_log_routed = False


def _to_python_log(level: mavsdk_logging.LogLevel, message: str, file: str | None, line: int) -> bool:
    where = f" ({file}:{line})" if file else ""
    MAVSDK_LOG.log(_MAVSDK_LEVELS.get(level, logging.INFO), "%s%s", message, where)
    return True  # handled: MAVSDK prints nothing itself


def route_mavsdk_log() -> None:
    """Send MAVSDK's log to :data:`MAVSDK_LOG` from now on (once per process; its callback is global)."""
    global _mavsdk_log_routed
    if not _mavsdk_log_routed:
        mavsdk_logging.log_subscribe(_to_python_log)
        _mavsdk_log_routed = True


class VehicleLink:
    """A MAVSDK session with one autopilot. Build it with :meth:`connect`."""

    def __init__(
        self,
        mavsdk: Mavsdk,
        system: Any,
        *,
        limits: FlightLimits,
        command_timeout_s: float,
        recording: LinkRecording | None = None,
    ) -> None:
        self._mavsdk = mavsdk
        self._recording = recording
        self.system = system
        self.limits = limits
        self.command_timeout_s = command_timeout_s
        self.action = ActionAsync(system)
        self.telemetry = TelemetryAsync(system)
        self.offboard = OffboardAsync(system)
        self.param = ParamAsync(system)
        self.gripper_plugin = GripperAsync(system)
        self.mission_raw = MissionRawAsync(system)

    @classmethod
    async def connect(
        cls,
        url: str = DEFAULT_URL,
        *,
        timeout_s: float = 10.0,
        component: Literal["gcs", "companion"] = "gcs",
        limits: FlightLimits = FlightLimits(),
        command_timeout_s: float = 10.0,
        recorder: Recorder | None = None,
    ) -> VehicleLink:
        """Open ``url`` and wait at most ``timeout_s`` for an autopilot (DeviceTimeout if none).

        With a ``recorder``, the commands and the telemetry are recorded until :meth:`close`.
        """
        kind = ComponentType.GROUND_STATION if component == "gcs" else ComponentType.COMPANION_COMPUTER
        route_mavsdk_log()
        mavsdk = Mavsdk(Configuration.create_with_component_type(kind))
        try:
            await mavsdk.add_any_connection(parse(url, allowed=MAVLINK_SCHEMES).mavsdk_address())
            system = await mavsdk.first_autopilot(timeout_s=timeout_s)
        except BaseException:
            mavsdk.destroy()
            raise
        if system is None:
            mavsdk.destroy()
            raise DeviceTimeout(f"no autopilot on {url} within {timeout_s:g} s")
        recording = LinkRecording(recorder) if recorder is not None else None
        link = cls(mavsdk, system, limits=limits, command_timeout_s=command_timeout_s, recording=recording)
        if recording is not None:
            recording.start(link.telemetry)
        return link

    async def __aenter__(self) -> VehicleLink:
        return self

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        await self.close()

    async def close(self) -> None:
        """End the MAVSDK session (the vehicle keeps doing what it was told last)."""
        if self._recording is not None:
            await self._recording.stop()
        self._mavsdk.destroy()

    def _recorded(self, name: str, args: Sequence[float] = (), text: str = "") -> AbstractAsyncContextManager[Any]:
        """Record the command sent inside the block to ``/vehicle/command`` (if recording)."""
        if self._recording is None:
            return nullcontext()
        return self._recording.command(name, args, text)

    async def _command(self, what: str, call: Callable[[], Any]) -> Any:
        try:
            async with asyncio.timeout(self.command_timeout_s):
                return await call()
        except TimeoutError:
            raise DeviceTimeout(f"{what}: no answer within {self.command_timeout_s:g} s") from None
        except MavsdkError as exc:
            raise VehicleCommandFailed(f"{what} failed: {exc}") from None

    async def _wait_for(
        self, what: str, stream: AsyncIterator[Any], done: Callable[[Any], bool], timeout_s: float
    ) -> Any:
        try:
            async with asyncio.timeout(timeout_s), aclosing(stream) as items:  # type: ignore[type-var]
                async for item in items:
                    if done(item):
                        return item
        except TimeoutError:
            raise DeviceTimeout(f"{what} not reached within {timeout_s:g} s") from None
        raise DeviceTimeout(f"{what}: telemetry stream ended")

    # --- state --------------------------------------------------------------------------------
    async def wait_healthy(self, timeout_s: float = 20.0) -> None:
        """Wait until global position, home and the pre-arm checks are OK (SYS_STATUS, HOME_POSITION)."""
        await self._wait_for(
            "health (global position, home, armable)",
            self.telemetry.subscribe_health(),
            lambda h: h.is_global_position_ok and h.is_home_position_ok and h.is_armable,
            timeout_s,
        )

    async def position(self, timeout_s: float = 2.0) -> PositionSample:
        """The next LOCAL_POSITION_NED sample."""
        return _sample(
            await self._wait_for(
                "a position sample", self.telemetry.subscribe_position_velocity_ned(), lambda _pv: True, timeout_s
            )
        )

    async def wait_position(
        self, pos_ned_m: Sequence[float], *, tolerance_m: float = 0.2, timeout_s: float = 20.0
    ) -> PositionSample:
        """Wait until the vehicle is within ``tolerance_m`` of ``pos_ned_m``."""
        target = tuple(float(v) for v in pos_ned_m)

        def near(pv: Any) -> bool:
            p = pv.position
            return math.dist((p.north_m, p.east_m, p.down_m), target) <= tolerance_m

        return _sample(
            await self._wait_for(
                f"position {target}", self.telemetry.subscribe_position_velocity_ned(), near, timeout_s
            )
        )

    async def wait_flight_mode(self, mode: Any, timeout_s: float = 5.0) -> None:
        """Wait until the heartbeat shows ``mode`` (a ``mavsdk...telemetry.FlightMode``)."""
        await self._wait_for(
            f"flight mode {mode.name}", self.telemetry.subscribe_flight_mode(), lambda m: m == mode, timeout_s
        )

    async def wait_disarmed(self, timeout_s: float = 30.0) -> None:
        await self._wait_for("disarmed", self.telemetry.subscribe_armed(), lambda armed: not armed, timeout_s)

    async def sleep(self, duration_s: float) -> None:
        """Let ``duration_s`` seconds pass (the vehicle keeps flying its last command)."""
        await asyncio.sleep(duration_s)

    # --- commands -----------------------------------------------------------------------------
    async def arm(self) -> None:
        async with self._recorded("arm"):
            await self._command("arm", self.action.arm)

    async def disarm(self) -> None:
        async with self._recorded("disarm"):
            await self._command("disarm", self.action.disarm)

    async def emergency_stop(self) -> None:
        """Cut the motors now (forced disarm, also in the air). Tries three times; never waits long."""
        await self._stop_motors(
            "kill", self.action.kill, "emergency stop: the autopilot did not acknowledge the kill command"
        )

    async def terminate(self) -> None:
        """Flight termination (MAVSDK ``terminate``: MAV_CMD_DO_FLIGHTTERMINATION, param1 1): the motors
        stop, latched until the autopilot reboots. Tries three times; never waits long."""
        await self._stop_motors(
            "terminate", self.action.terminate, "flight termination: the autopilot did not acknowledge it"
        )

    async def _stop_motors(self, name: str, call: Callable[[], Awaitable[object]], unanswered: str) -> None:
        """``call`` recorded as ``name``, up to three tries of 2 s each; :class:`VehicleCommandFailed`
        saying ``unanswered`` when none is acknowledged."""
        async with self._recorded(name):
            for _ in range(3):
                try:
                    async with asyncio.timeout(2.0):
                        await call()
                    return
                except (TimeoutError, MavsdkError):
                    continue
            raise VehicleCommandFailed(unanswered)

    async def takeoff(self, alt_m: float | None = None, *, tolerance_m: float = 0.2, timeout_s: float = 30.0) -> None:
        """Take off (to ``alt_m`` above home, else MIS_TAKEOFF_ALT) and wait until there."""
        target_m = (
            float(alt_m)
            if alt_m is not None
            else await self._command("get takeoff altitude", self.action.get_takeoff_altitude)
        )
        self.limits.check_altitude(target_m)
        async with self._recorded("takeoff", () if alt_m is None else (target_m,)):
            if alt_m is not None:
                await self._command("set takeoff altitude", lambda: self.action.set_takeoff_altitude(target_m))
            await self._command("takeoff", self.action.takeoff)
        await self._wait_for(
            f"takeoff altitude {target_m:g} m",
            self.telemetry.subscribe_position_velocity_ned(),
            lambda pv: abs(-pv.position.down_m - target_m) <= tolerance_m,
            timeout_s,
        )

    async def set_position(self, pos_ned_m: Sequence[float], yaw_deg: float = 0.0) -> None:
        """Update the offboard position setpoint (MAVSDK streams it at 20 Hz)."""
        self.limits.check_position(pos_ned_m)
        async with self._recorded("setpoint", position_args(pos_ned_m, yaw_deg)):
            await self._send_setpoint(pos_ned_m, yaw_deg)

    async def _send_setpoint(self, pos_ned_m: Sequence[float], yaw_deg: float) -> None:
        north, east, down = (float(v) for v in pos_ned_m)
        await self._command(
            "offboard setpoint",
            lambda: self.offboard.set_position_ned(PositionNedYaw(north, east, down, float(yaw_deg))),
        )

    async def start_offboard(self, pos_ned_m: Sequence[float], yaw_deg: float = 0.0) -> None:
        """Set a first setpoint, then switch to OFFBOARD (PX4 needs setpoints before the switch)."""
        self.limits.check_position(pos_ned_m)
        async with self._recorded("offboard_start", position_args(pos_ned_m, yaw_deg)):
            await self._send_setpoint(pos_ned_m, yaw_deg)
            await self._command("start offboard", self.offboard.start)

    async def stop_offboard(self) -> None:
        """Leave OFFBOARD (PX4 holds position)."""
        async with self._recorded("offboard_stop"):
            await self._command("stop offboard", self.offboard.stop)

    async def land(self, *, wait_disarmed: bool = True, timeout_s: float = 60.0) -> None:
        """Land here; by default wait for the auto-disarm (COM_DISARM_LAND)."""
        async with self._recorded("land"):
            await self._command("land", self.action.land)
        if wait_disarmed:
            await self.wait_disarmed(timeout_s)

    async def gripper(self, grab: bool, instance: int = 1) -> None:
        """Grab or release (MAV_CMD_DO_GRIPPER through MAVSDK's gripper plugin)."""
        async with self._recorded("gripper", gripper_args(grab, instance)):
            if grab:
                await self._command("gripper grab", lambda: self.gripper_plugin.grab(instance))
            else:
                await self._command("gripper release", lambda: self.gripper_plugin.release(instance))

    # --- missions (MAVSDK's MissionRaw: MISSION_ITEM_INT with any command, so DO_GRIPPER too) ---------
    async def upload_mission(self, items: Sequence[MissionItem]) -> None:
        """Upload ``items`` as MISSION_ITEM_INTs about the vehicle's home (HOME_POSITION)."""
        check_mission(self.limits, items)
        home = await self._wait_for("home position", self.telemetry.subscribe_home(), lambda _h: True, 10.0)
        raw = [_raw_item(i, item, home.latitude_deg, home.longitude_deg) for i, item in enumerate(items)]
        async with self._recorded("mission_upload", (float(len(raw)),)):
            await self._command("upload mission", lambda: self.mission_raw.upload_mission(raw))

    async def start_mission(self) -> None:
        """AUTO.MISSION (MAVSDK sets the Mission flight mode)."""
        async with self._recorded("mission_start"):
            await self._command("start mission", self.mission_raw.start_mission)

    async def wait_mission_current(self, seq: int, timeout_s: float = 60.0) -> int:
        """Wait until MISSION_CURRENT is ``seq`` or later (MAVSDK's mission progress)."""
        progress = await self._wait_for(
            f"mission item {seq}",
            self.mission_raw.subscribe_mission_progress(),
            lambda p: p.current >= seq or (p.total > 0 and p.current >= p.total),
            timeout_s,
        )
        return int(progress.current)

    # --- parameters ---------------------------------------------------------------------------
    async def get_param(self, name: str) -> float:
        """A parameter's value, REAL32 or INT32 (VehicleCommandFailed if the vehicle has none)."""
        try:
            return float(await self._raw_param(lambda: self.param.get_param_float(name)))
        except ParamError as exc:
            if exc.result != ParamResult.WRONG_TYPE:
                raise VehicleCommandFailed(f"get parameter {name} failed: {exc.result.name}") from None
        try:
            return float(await self._raw_param(lambda: self.param.get_param_int(name)))
        except ParamError as exc:
            raise VehicleCommandFailed(f"get parameter {name} failed: {exc.result.name}") from None

    async def set_param(self, name: str, value: float) -> None:
        """Set a parameter (its type as the vehicle reports it), confirmed by MAVSDK's echo check."""
        async with self._recorded("set_param", (float(value),), name):
            await self._set_param(name, value)

    async def _set_param(self, name: str, value: float) -> None:
        try:
            await self._raw_param(lambda: self.param.set_param_float(name, float(value)))
            return
        except ParamError as exc:
            if exc.result != ParamResult.WRONG_TYPE:
                raise VehicleCommandFailed(f"set parameter {name} failed: {exc.result.name}") from None
        if value != int(value):
            raise VehicleCommandFailed(f"set parameter {name}: it is an integer, got {value:g}")
        try:
            await self._raw_param(lambda: self.param.set_param_int(name, int(value)))
        except ParamError as exc:
            raise VehicleCommandFailed(f"set parameter {name} failed: {exc.result.name}") from None

    async def _raw_param(self, call: Callable[[], Any]) -> Any:
        try:
            async with asyncio.timeout(self.command_timeout_s):
                return await call()
        except TimeoutError:
            raise DeviceTimeout(f"parameter request: no answer within {self.command_timeout_s:g} s") from None

    # --- safety -------------------------------------------------------------------------------
    def flight_guard(self, *, land_timeout_s: float = 60.0) -> AbstractAsyncContextManager[VehicleLink]:
        """On an exception or cancellation inside: land and wait for disarm; if that fails, cut the motors."""
        return guard_flight(self, land_timeout_s=land_timeout_s)


#: MAVLink ids the raw items use (common.xml)
_FRAME_MISSION, _FRAME_GLOBAL_RELATIVE_ALT_INT = 2, 6
_CMD = {"waypoint": 16, "rtl": 20, "land": 21, "takeoff": 22, "gripper": 211}
EARTH_RADIUS_M = 6_378_137.0


def _raw_item(seq: int, item: MissionItem, home_lat_deg: float, home_lon_deg: float) -> RawMissionItem:
    """``item`` as a MISSION_ITEM_INT: positions to lat/lon about home (flat earth, as the sim's telemetry),
    altitudes relative to home; DO items in MAV_FRAME_MISSION."""
    north, east, down = (float(v) for v in item.pos_ned_m)
    lat = home_lat_deg + math.degrees(north / EARTH_RADIUS_M)
    lon = home_lon_deg + math.degrees(east / (EARTH_RADIUS_M * math.cos(math.radians(home_lat_deg))))
    common = {"seq": seq, "command": _CMD[item.kind], "current": int(seq == 0), "autocontinue": 1}
    if item.kind == "gripper":
        return RawMissionItem(frame=_FRAME_MISSION, param1=1.0, param2=1.0 if item.grab else 0.0, **common)
    if item.kind == "rtl":
        return RawMissionItem(frame=_FRAME_MISSION, **common)
    x, y = (0, 0) if item.kind in ("takeoff", "land") else (round(lat * 1e7), round(lon * 1e7))
    return RawMissionItem(
        frame=_FRAME_GLOBAL_RELATIVE_ALT_INT,
        param1=item.hold_s,
        param2=item.acceptance_m,
        x=x,
        y=y,
        z=-down if item.kind != "land" else 0.0,
        **common,
    )
