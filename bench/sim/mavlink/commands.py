"""MAV_CMD handling of the simulated autopilot: COMMAND_LONG / COMMAND_INT -> vehicle calls.

Each handler returns a :class:`CommandOutcome`: the MAV_RESULT for the COMMAND_ACK, a reason
for a STATUSTEXT when the command was refused, and messages to send after the ack (the reply
to REQUEST_MESSAGE, GET_MESSAGE_INTERVAL). Anything not handled here is UNSUPPORTED, as PX4
answers unknown commands.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from bench.devices.vehicle.mavlink_dialect import mavlink as M
from bench.sim.mavlink.telemetry import DEFAULT_RATES_HZ, StreamSchedule, TelemetryPacker

if TYPE_CHECKING:
    from bench.sim.vehicle.vehicle import SimVehicle

#: COMPONENT_ARM_DISARM param2 that forces arming / disarming past the checks
FORCE_MAGIC = 21196
#: COMMAND_INT frames whose z is relative to home; the other global frames are AMSL
_RELATIVE_FRAMES = frozenset({M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})
ACCEPTED, DENIED, UNSUPPORTED = M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_DENIED, M.MAV_RESULT_UNSUPPORTED


@dataclass(frozen=True)
class Command:
    """A COMMAND_LONG or COMMAND_INT, normalised: params 1..7 as floats (x, y of COMMAND_INT as ints)."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    frame: int | None  # COMMAND_INT only
    source_system: int
    source_component: int

    @classmethod
    def from_message(cls, msg: Any) -> Command:
        p = (msg.param1, msg.param2, msg.param3, msg.param4)
        if msg.get_type() == "COMMAND_INT":
            return cls(
                msg.command,
                (*p, float(msg.x), float(msg.y), msg.z),
                msg.frame,
                msg.get_srcSystem(),
                msg.get_srcComponent(),
            )
        return cls(
            msg.command, (*p, msg.param5, msg.param6, msg.param7), None, msg.get_srcSystem(), msg.get_srcComponent()
        )

    def p(self, n: int) -> float:
        """Param ``n`` (1..7)."""
        return float(self.params[n - 1])


@dataclass
class CommandOutcome:
    """MAV_RESULT, an optional reason (-> STATUSTEXT) and replies to send after the ack."""

    result: int
    reason: str | None = None
    replies: list[Any] = field(default_factory=list)


def _from_vehicle(answer: tuple[Any, str]) -> CommandOutcome:
    """The vehicle's (CommandResult, reason) as an outcome (the reason only for a refusal)."""
    result, reason = answer
    value = int(result.value)
    return CommandOutcome(value, reason if (value != ACCEPTED and reason) else None)


def _as_int(value: float) -> int | None:
    """``value`` as an int if it is a finite whole number (MAVSDK sends small floats), else None."""
    if not math.isfinite(value) or value != round(value):
        return None
    return round(value)


class CommandHandler:
    """Runs MAV_CMDs against the vehicle; one per autopilot, shared by all endpoints.

    :param packer: builds the messages REQUEST_MESSAGE asks for
    """

    def __init__(self, vehicle: SimVehicle, packer: TelemetryPacker) -> None:
        self.vehicle = vehicle
        self.packer = packer
        self._handlers: dict[int, Callable[[Command, StreamSchedule, Any], CommandOutcome]] = {
            M.MAV_CMD_REQUEST_MESSAGE: self._request_message,
            M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._request_capabilities,
            M.MAV_CMD_SET_MESSAGE_INTERVAL: self._set_message_interval,
            M.MAV_CMD_GET_MESSAGE_INTERVAL: self._get_message_interval,
            M.MAV_CMD_COMPONENT_ARM_DISARM: self._arm_disarm,
            M.MAV_CMD_NAV_TAKEOFF: self._takeoff,
            M.MAV_CMD_NAV_LAND: self._land,
            M.MAV_CMD_DO_SET_MODE: self._set_mode,
            M.MAV_CMD_DO_GRIPPER: self._gripper,
            M.MAV_CMD_MISSION_START: self._mission_start,
            M.MAV_CMD_DO_SET_MISSION_CURRENT: self._set_mission_current,
            M.MAV_CMD_NAV_RETURN_TO_LAUNCH: self._return_to_launch,
            M.MAV_CMD_DO_FLIGHTTERMINATION: self._flight_termination,
        }

    def handle(self, cmd: Command, schedule: StreamSchedule, state: Any) -> CommandOutcome:
        """Run ``cmd``; ``schedule`` is the stream schedule of the endpoint it came in on."""
        handler = self._handlers.get(cmd.command)
        if handler is None:
            return CommandOutcome(UNSUPPORTED)
        return handler(cmd, schedule, state)

    # --- messages and streams -------------------------------------------------------------
    def _request_message(self, cmd: Command, _schedule: StreamSchedule, state: Any) -> CommandOutcome:
        msg_id = _as_int(cmd.p(1))
        reply = None if msg_id is None else self.packer.build(msg_id, state)
        if reply is None:
            return CommandOutcome(DENIED)
        return CommandOutcome(ACCEPTED, replies=[reply])

    def _request_capabilities(self, cmd: Command, _schedule: StreamSchedule, state: Any) -> CommandOutcome:
        if cmd.p(1) != 1:
            return CommandOutcome(ACCEPTED)
        return CommandOutcome(ACCEPTED, replies=[self.packer.autopilot_version()])

    def _set_message_interval(self, cmd: Command, schedule: StreamSchedule, state: Any) -> CommandOutcome:
        msg_id, interval_us = _as_int(cmd.p(1)), _as_int(cmd.p(2))
        if msg_id is None or msg_id not in DEFAULT_RATES_HZ or interval_us is None or interval_us < -1:
            return CommandOutcome(DENIED)
        schedule.set_interval(msg_id, interval_us, state.time_s)
        return CommandOutcome(ACCEPTED)

    def _get_message_interval(self, cmd: Command, schedule: StreamSchedule, state: Any) -> CommandOutcome:
        msg_id = _as_int(cmd.p(1))
        if msg_id is None or msg_id not in DEFAULT_RATES_HZ:
            return CommandOutcome(DENIED)
        reply = M.MAVLink_message_interval_message(msg_id, schedule.interval_us(msg_id))
        return CommandOutcome(ACCEPTED, replies=[reply])

    # --- flight -----------------------------------------------------------------------------
    def _arm_disarm(self, cmd: Command, _schedule: StreamSchedule, state: Any) -> CommandOutcome:
        force = _as_int(cmd.p(2)) == FORCE_MAGIC
        action = _as_int(cmd.p(1))
        if action == 1:
            return _from_vehicle(self.vehicle.arm(force=force))
        if action == 0:
            return _from_vehicle(self.vehicle.disarm(force=force))
        return CommandOutcome(DENIED, f"arm/disarm: param1 must be 0 or 1, got {cmd.p(1):g}")

    def _takeoff(self, cmd: Command, _schedule: StreamSchedule, state: Any) -> CommandOutcome:
        alt = cmd.p(7)
        if not math.isfinite(alt):
            return _from_vehicle(self.vehicle.takeoff(None))  # NaN: MIS_TAKEOFF_ALT
        relative_m = alt if cmd.frame in _RELATIVE_FRAMES else alt - self.packer.home_alt_m
        return _from_vehicle(self.vehicle.takeoff(relative_m))

    def _land(self, cmd: Command, _schedule: StreamSchedule, state: Any) -> CommandOutcome:
        return _from_vehicle(self.vehicle.land())

    def _flight_termination(self, cmd: Command, _schedule: StreamSchedule, state: Any) -> CommandOutcome:
        # PX4's Commander (VEHICLE_CMD_DO_FLIGHTTERMINATION): param1 > 0.5 terminates an armed vehicle
        # (NAVIGATION_STATE_TERMINATION: outputs to failsafe, the motors stop); anything else is DENIED
        engage = math.isfinite(cmd.p(1)) and cmd.p(1) > 0.5
        return _from_vehicle(self.vehicle.terminate(engage))

    def _set_mode(self, cmd: Command, _schedule: StreamSchedule, state: Any) -> CommandOutcome:
        base = _as_int(cmd.p(1))
        if base is None or not base & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return CommandOutcome(DENIED, "set mode: only PX4 custom modes are supported")
        main, sub = _as_int(cmd.p(2)), _as_int(cmd.p(3)) if math.isfinite(cmd.p(3)) else 0
        if main is None or sub is None or not 0 <= main <= 255 or not 0 <= sub <= 255:
            return CommandOutcome(DENIED, f"set mode: bad main/sub mode {cmd.p(2):g}/{cmd.p(3):g}")
        return _from_vehicle(self.vehicle.set_mode(main, sub))

    def _gripper(self, cmd: Command, _schedule: StreamSchedule, state: Any) -> CommandOutcome:
        action = _as_int(cmd.p(2))
        if action not in (M.GRIPPER_ACTION_RELEASE, M.GRIPPER_ACTION_GRAB):
            return CommandOutcome(DENIED, f"gripper: action must be 0 (release) or 1 (grab), got {cmd.p(2):g}")
        return _from_vehicle(self.vehicle.gripper(action == M.GRIPPER_ACTION_GRAB))

    # --- missions ---------------------------------------------------------------------------
    def _mission_start(self, cmd: Command, _schedule: StreamSchedule, state: Any) -> CommandOutcome:
        # PX4's Commander (VEHICLE_CMD_MISSION_START): p1 the first item (-1 / NaN: the current one),
        # AUTO.MISSION, then arm; DENIED without a valid mission
        first = _as_int(cmd.p(1)) if math.isfinite(cmd.p(1)) else None
        return _from_vehicle(self.vehicle.mission_start(first if first is not None and first >= 0 else None))

    def _set_mission_current(self, cmd: Command, _schedule: StreamSchedule, state: Any) -> CommandOutcome:
        seq = _as_int(cmd.p(1))
        if seq is None or not self.vehicle.set_mission_current(seq):
            return CommandOutcome(DENIED, f"set mission current: item {cmd.p(1):g} is not in the mission")
        return CommandOutcome(ACCEPTED)

    def _return_to_launch(self, cmd: Command, _schedule: StreamSchedule, state: Any) -> CommandOutcome:
        return _from_vehicle(self.vehicle.return_to_launch())
