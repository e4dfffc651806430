"""The vehicle from a recording: recorded telemetry, commands checked against ``/vehicle/command``.

``replay://run.mcap?timing=fast`` gives a :class:`ReplayVehicle`, a
:class:`~bench.devices.vehicle.base.Vehicle` with the same async API as
:class:`~bench.devices.vehicle.hw.VehicleLink`, so a flight script runs on a recording unchanged::

    async with open_vehicle("replay://recordings/hover.mcap") as vehicle:
        await fly_hover(vehicle, plan)
    print(vehicle.commands.report())

Playback: the recorded ``/vehicle/state`` and ``/vehicle/mode`` messages form one timeline and
a cursor moves along it. With ``timing="fast"`` the cursor moves only as the script waits: each
wait (``wait_position``, ``takeoff``, ``land``, ``wait_disarmed``, ``wait_flight_mode``,
``sleep``) consumes recorded messages until its condition holds, as fast as the reader goes;
its timeout counts recorded time. With ``timing="recorded"`` the messages play at their
recorded times (scaled by ``speed``), and a wait, like a fresh MAVSDK subscription, starts
from the message playing now.

Commands: each is built exactly as the live link records it and checked against the next
recorded ``/vehicle/command`` (:class:`~bench.telemetry.replay.CommandLog`; the outcome and the
timestamp are not compared). A command that matches takes effect at its recorded time (the
cursor moves there) and has its recorded outcome: one that failed live raises the same error
class again. A command that differs is collected in :attr:`ReplayVehicle.commands` (or raises
``ReplayDivergence`` with ``strict``); the recording plays on regardless, so a wait that
depended on it may then time out. The geofence is checked in our code exactly as live.
Parameters read back what the script set during the replay, else the ``.params`` file
attached to the recording.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import AsyncIterator, Callable, Sequence
from contextlib import asynccontextmanager
from types import TracebackType
from typing import NamedTuple

from google.protobuf.message import Message
from mavsdk.asyncio.plugins.telemetry import FlightMode as MavsdkFlightMode

from bench.devices.vehicle.base import FlightLimits, MissionItem, PositionSample
from bench.devices.vehicle.params_file import parse_params
from bench.devices.vehicle.recording import (
    COMMAND_TOPIC,
    MODE_TOPIC,
    STATE_TOPIC,
    command_message,
    flight_mode_of,
    gripper_args,
    position_args,
    raise_outcome,
)
from bench.errors import DeviceError, DeviceTimeout, ReplayDivergence, VehicleCommandFailed
from bench.telemetry.messages import FlightMode, VehicleCommand, VehicleState
from bench.telemetry.metadata import PARAMS_MEDIA_TYPE
from bench.telemetry.reader import Recording
from bench.telemetry.replay import CommandLog, ReplayClock, Timing, same_command


class _Event(NamedTuple):
    t_ns: int
    msg: Message


def same_request(expected: Message, got: Message) -> bool:
    """Two ``/vehicle/command`` messages ask for the same thing (outcome and timestamp ignored)."""
    if not (isinstance(expected, VehicleCommand) and isinstance(got, VehicleCommand)):
        return same_command(expected, got)
    e, g = VehicleCommand(), VehicleCommand()
    e.CopyFrom(expected)
    g.CopyFrom(got)
    e.result = g.result = ""
    return same_command(e, g)


class ReplayVehicle:
    """A :class:`~bench.devices.vehicle.base.Vehicle` playing back a recording (see the module docstring).

    :param timing: ``"fast"`` (default) or ``"recorded"``
    :param speed: playback speed with ``timing="recorded"`` (2.0: twice as fast)
    :param strict: raise ``ReplayDivergence`` at the first command that differs
    :param limits: the geofence, checked as the live link checks it
    """

    def __init__(
        self,
        recording: Recording,
        *,
        timing: Timing = "fast",
        speed: float = 1.0,
        strict: bool = False,
        limits: FlightLimits = FlightLimits(),
    ) -> None:
        if timing not in ("recorded", "fast"):
            raise DeviceError(f"timing must be 'recorded' or 'fast', got {timing!r}", field="timing")
        if not (math.isfinite(speed) and speed > 0):
            raise DeviceError(f"replay speed must be a number > 0, got {speed!r}", field="speed")
        self.recording, self.timing, self.limits = recording, timing, limits
        self._events = [_Event(t, msg) for _, t, msg in recording.messages([STATE_TOPIC, MODE_TOPIC])]
        if not any(isinstance(e.msg, VehicleState) for e in self._events):
            raise DeviceError(f"{recording.path}: no {STATE_TOPIC} in this recording", field="connect")
        #: the recorded commands and every divergence from them
        self.commands = CommandLog(recording, COMMAND_TOPIC, compare=same_request, strict=strict)
        self._index = -1
        self._cursor_ns = self._events[0].t_ns
        self._state: VehicleState | None = None
        self._mode: FlightMode | None = None
        self._armed = False
        self._states_seen = 0
        self._params: dict[str, float] = {}
        self._file_params: dict[str, float] | None = None
        self._clock = ReplayClock(self._events[0].t_ns, speed)
        self._clock.start()

    # --- playback ------------------------------------------------------------------------------
    @property
    def time_ns(self) -> int:
        """The recorded log time playing now."""
        return self._clock.now_ns() if self.timing == "recorded" else self._cursor_ns

    @property
    def state(self) -> VehicleState | None:
        """The latest ``/vehicle/state`` played (None before the first)."""
        return self._state

    @property
    def armed(self) -> bool:
        """Armed, as last played (``/vehicle/state`` or ``/vehicle/mode``, whichever is newer)."""
        return self._armed

    @property
    def at_end(self) -> bool:
        """Every recorded state and mode message has been played."""
        return self._index >= len(self._events) - 1

    def _consume(self, index: int) -> None:
        event = self._events[index]
        self._index = index
        self._cursor_ns = max(self._cursor_ns, event.t_ns)
        if isinstance(event.msg, VehicleState):
            self._state = event.msg
            self._armed = event.msg.armed
            self._states_seen += 1
        else:
            self._mode = event.msg  # type: ignore[assignment]
            self._armed = self._mode.armed  # type: ignore[union-attr]

    def _play_until(self, t_ns: int) -> None:
        """Consume every message logged at or before ``t_ns``."""
        while self._index + 1 < len(self._events) and self._events[self._index + 1].t_ns <= t_ns:
            self._consume(self._index + 1)
        self._cursor_ns = max(self._cursor_ns, t_ns)

    def _catch_up(self) -> None:
        if self.timing == "recorded":
            self._play_until(self._clock.now_ns())

    async def _advance(self, deadline_ns: int) -> bool:
        """Play the next message if it is logged by ``deadline_ns``; False (time at the deadline) if not."""
        nxt = self._index + 1
        if nxt >= len(self._events):
            return False
        due_ns = self._events[nxt].t_ns
        if due_ns > deadline_ns:
            if self.timing == "recorded":
                await asyncio.sleep(self._clock.delay_s(deadline_ns))
            self._cursor_ns = max(self._cursor_ns, deadline_ns)
            return False
        if self.timing == "recorded":
            await asyncio.sleep(self._clock.delay_s(due_ns))
        self._consume(nxt)
        return True

    async def _wait(self, what: str, done: Callable[[], bool], timeout_s: float) -> None:
        self._catch_up()
        deadline_ns = self.time_ns + round(timeout_s * 1e9)
        while not done():
            if not await self._advance(deadline_ns):
                if self.at_end:
                    raise DeviceTimeout(f"{what} not reached before the recording ended")
                raise DeviceTimeout(f"{what} not reached within {timeout_s:g} s (recorded time)")

    async def _align(self, t_ns: int) -> None:
        """A matched command took effect at ``t_ns`` in the recording: play up to there."""
        if self.timing == "recorded":
            await asyncio.sleep(self._clock.delay_s(t_ns))
            self._catch_up()
        else:
            self._play_until(t_ns)

    async def _command(self, name: str, args: Sequence[float] = (), text: str = "") -> None:
        diverged = len(self.commands.divergences)
        expected = self.commands.check(command_message(name, args, text, "", t_ns=self.time_ns))
        if expected is None or len(self.commands.divergences) > diverged:
            return  # not as recorded: accepted, logged, the recording plays on
        assert isinstance(expected, VehicleCommand)
        await self._align(expected.timestamp.ToNanoseconds())
        raise_outcome(expected.result)

    def _sample(self) -> PositionSample:
        s = self._state
        assert s is not None
        return PositionSample(
            (s.pos_ned_m.x, s.pos_ned_m.y, s.pos_ned_m.z), (s.vel_ned_m_s.x, s.vel_ned_m_s.y, s.vel_ned_m_s.z)
        )

    # --- session -------------------------------------------------------------------------------
    async def close(self) -> None:
        """Nothing to close."""

    async def __aenter__(self) -> ReplayVehicle:
        return self

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        await self.close()

    # --- state ---------------------------------------------------------------------------------
    async def wait_healthy(self, timeout_s: float = 20.0) -> None:
        """The recording was made connected: healthy once the first state plays."""
        await self._wait("the first recorded state", lambda: self._state is not None, timeout_s)

    async def position(self, timeout_s: float = 2.0) -> PositionSample:
        self._catch_up()
        seen = self._states_seen
        await self._wait("a position sample", lambda: self._states_seen > seen, timeout_s)
        return self._sample()

    async def wait_position(
        self, pos_ned_m: Sequence[float], *, tolerance_m: float = 0.2, timeout_s: float = 20.0
    ) -> PositionSample:
        target = tuple(float(v) for v in pos_ned_m)

        def near() -> bool:
            s = self._state
            return s is not None and math.dist((s.pos_ned_m.x, s.pos_ned_m.y, s.pos_ned_m.z), target) <= tolerance_m

        await self._wait(f"position {target}", near, timeout_s)
        return self._sample()

    async def wait_flight_mode(self, mode: MavsdkFlightMode, timeout_s: float = 5.0) -> None:
        def current() -> bool:
            m = self._mode
            return m is not None and flight_mode_of(m.px4_main_mode, m.px4_sub_mode) == mode

        await self._wait(f"flight mode {mode.name}", current, timeout_s)

    async def wait_disarmed(self, timeout_s: float = 30.0) -> None:
        await self._wait("disarmed", lambda: self._state is not None and not self._armed, timeout_s)

    async def sleep(self, duration_s: float) -> None:
        """Let ``duration_s`` of recorded time pass (at once with ``timing="fast"``)."""
        if self.timing == "recorded":
            await asyncio.sleep(max(0.0, duration_s) / self._clock.speed)
            self._catch_up()
        else:
            self._play_until(self._cursor_ns + round(max(0.0, duration_s) * 1e9))

    # --- commands ------------------------------------------------------------------------------
    async def arm(self) -> None:
        await self._command("arm")

    async def disarm(self) -> None:
        await self._command("disarm")

    async def emergency_stop(self) -> None:
        """Logged and compared like any command, but never raises: nothing can spin in a replay."""
        # the divergence is in self.commands; a recorded failure changes nothing here
        with contextlib.suppress(ReplayDivergence, VehicleCommandFailed, DeviceTimeout):
            await self._command("kill")

    async def terminate(self) -> None:
        """As :meth:`emergency_stop`: compared like any command, never raises."""
        with contextlib.suppress(ReplayDivergence, VehicleCommandFailed, DeviceTimeout):
            await self._command("terminate")

    async def takeoff(self, alt_m: float | None = None, *, tolerance_m: float = 0.2, timeout_s: float = 30.0) -> None:
        if alt_m is not None:
            self.limits.check_altitude(alt_m)
        target_m = float(alt_m) if alt_m is not None else await self.get_param("MIS_TAKEOFF_ALT")
        self.limits.check_altitude(target_m)
        await self._command("takeoff", () if alt_m is None else (float(alt_m),))

        def there() -> bool:
            s = self._state
            return s is not None and abs(-s.pos_ned_m.z - target_m) <= tolerance_m

        await self._wait(f"takeoff altitude {target_m:g} m", there, timeout_s)

    async def set_position(self, pos_ned_m: Sequence[float], yaw_deg: float = 0.0) -> None:
        self.limits.check_position(pos_ned_m)
        await self._command("setpoint", position_args(pos_ned_m, yaw_deg))

    async def start_offboard(self, pos_ned_m: Sequence[float], yaw_deg: float = 0.0) -> None:
        self.limits.check_position(pos_ned_m)
        await self._command("offboard_start", position_args(pos_ned_m, yaw_deg))

    async def stop_offboard(self) -> None:
        await self._command("offboard_stop")

    async def land(self, *, wait_disarmed: bool = True, timeout_s: float = 60.0) -> None:
        await self._command("land")
        if wait_disarmed:
            await self.wait_disarmed(timeout_s)

    async def gripper(self, grab: bool, instance: int = 1) -> None:
        await self._command("gripper", gripper_args(grab, instance))

    # --- parameters ----------------------------------------------------------------------------
    async def upload_mission(self, items: Sequence[MissionItem]) -> None:
        raise VehicleCommandFailed("a replay cannot fly a mission: the recordings hold offboard commands only")

    async def start_mission(self) -> None:
        raise VehicleCommandFailed("a replay cannot fly a mission: the recordings hold offboard commands only")

    async def wait_mission_current(self, seq: int, timeout_s: float = 60.0) -> int:
        raise VehicleCommandFailed("a replay cannot fly a mission: the recordings hold offboard commands only")

    async def get_param(self, name: str) -> float:
        """What the script set during this replay, else the value in the attached ``.params`` file."""
        if name in self._params:
            return self._params[name]
        value = self._attached_params().get(name)
        if value is None:
            raise VehicleCommandFailed(
                f"get parameter {name} failed: not set in this replay and not in the recording's parameter file"
            )
        return value

    async def set_param(self, name: str, value: float) -> None:
        await self._command("set_param", (float(value),), name)
        self._params[name] = float(value)

    def _attached_params(self) -> dict[str, float]:
        if self._file_params is None:
            self._file_params = {}
            for name, (media_type, blob) in self.recording.attachments.items():
                if media_type == PARAMS_MEDIA_TYPE or name.endswith(".params"):
                    entries = parse_params(blob.decode("utf-8", "replace"), source=f"{self.recording.path}:{name}")
                    self._file_params.update({e.name: float(e.value) for e in entries})
        return self._file_params

    # --- safety --------------------------------------------------------------------------------
    @asynccontextmanager
    async def flight_guard(self, *, land_timeout_s: float = 60.0) -> AsyncIterator[ReplayVehicle]:
        """As the live guard: on an exception inside, land (and wait for disarm), else e-stop."""
        try:
            yield self
        except BaseException:
            try:
                await self._command("land")
                await self.wait_disarmed(land_timeout_s)
            except BaseException:
                await self.emergency_stop()
            raise
