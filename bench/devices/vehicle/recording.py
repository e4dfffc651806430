"""Record a vehicle link: every command it sends, and the telemetry it receives.

``VehicleLink.connect(url, recorder=rec)`` attaches a :class:`LinkRecording`:

- each command goes to ``/vehicle/command`` (:class:`~bench.telemetry.messages.VehicleCommand`:
  name, numeric args, text, outcome), stamped with the time it was issued;
- a telemetry task follows MAVSDK's telemetry subscriptions while connected and writes
  ``/vehicle/state`` (position / velocity NED, attitude, body rates, armed, landed) on each
  position sample, thinned to at most ``max_rate_hz``; ``/vehicle/rotors`` (the normalised
  motor outputs of ACTUATOR_OUTPUT_STATUS, for which it asks ``rotor_rate_hz``); and
  ``/vehicle/mode`` (PX4 main / sub mode, armed, landed state) on every change and about 1 Hz.

MAVSDK reports neither the allocator's thrust commands nor rpm or PWM: ``/vehicle/rotors`` from a
link carries ``actuator_output`` only (thrust = CA_ROTORn_CT * u^2 needs the parameters, which a
recording made with :func:`bench.telemetry.metadata.standard_metadata` has attached).

:class:`~bench.devices.vehicle.replay.ReplayVehicle` reads exactly these topics back. Writing
never stops a flight: a failing recorder is logged once and counted in :attr:`LinkRecording.errors`.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import AsyncIterator, Callable, Sequence
from contextlib import AbstractAsyncContextManager, aclosing, asynccontextmanager
from typing import Any

from google.protobuf.message import Message
from mavsdk.asyncio.plugins.telemetry import FlightMode as MavsdkFlightMode
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

from bench.errors import DeviceTimeout, VehicleCommandFailed
from bench.telemetry.messages import FlightMode, RotorState, VehicleCommand, VehicleState
from bench.telemetry.recorder import Recorder

log = logging.getLogger(__name__)

COMMAND_TOPIC = "/vehicle/command"
STATE_TOPIC = "/vehicle/state"
MODE_TOPIC = "/vehicle/mode"
ROTORS_TOPIC = "/vehicle/rotors"
#: every command name ``/vehicle/command`` carries
COMMAND_NAMES = (
    "arm",
    "disarm",
    "takeoff",
    "offboard_start",
    "setpoint",
    "offboard_stop",
    "land",
    "gripper",
    "set_param",
    "kill",
    "terminate",
)
OK = "ok"
#: at most this many /vehicle/state and /vehicle/rotors messages per second
DEFAULT_MAX_RATE_HZ = 50.0
#: ACTUATOR_OUTPUT_STATUS rate asked of the autopilot while recording
DEFAULT_ROTOR_RATE_HZ = 25.0
#: /vehicle/mode is written on change and at least this often (s)
MODE_PERIOD_S = 1.0
#: a stream sample that comes this much early is still written (jitter of a stream at max_rate_hz)
_RATE_SLACK = 0.8

#: MAVSDK flight mode -> (PX4 main mode, sub mode, name as the simulator spells it)
PX4_MODES: dict[MavsdkFlightMode, tuple[int, int, str]] = {
    MavsdkFlightMode.UNKNOWN: (0, 0, "UNKNOWN"),
    MavsdkFlightMode.MANUAL: (1, 0, "MANUAL"),
    MavsdkFlightMode.ALTCTL: (2, 0, "ALTCTL"),
    MavsdkFlightMode.POSCTL: (3, 0, "POSCTL"),
    MavsdkFlightMode.READY: (4, 1, "AUTO.READY"),
    MavsdkFlightMode.TAKEOFF: (4, 2, "AUTO.TAKEOFF"),
    MavsdkFlightMode.HOLD: (4, 3, "AUTO.LOITER"),
    MavsdkFlightMode.MISSION: (4, 4, "AUTO.MISSION"),
    MavsdkFlightMode.RETURN_TO_LAUNCH: (4, 5, "AUTO.RTL"),
    MavsdkFlightMode.LAND: (4, 6, "AUTO.LAND"),
    MavsdkFlightMode.FOLLOW_ME: (4, 8, "AUTO.FOLLOW_TARGET"),
    MavsdkFlightMode.ACRO: (5, 0, "ACRO"),
    MavsdkFlightMode.OFFBOARD: (6, 0, "OFFBOARD"),
    MavsdkFlightMode.STABILIZED: (7, 0, "STABILIZED"),
    MavsdkFlightMode.RATTITUDE: (8, 0, "RATTITUDE"),
}
_BY_PX4 = {(main, sub): mode for mode, (main, sub, _name) in PX4_MODES.items()}


def flight_mode_of(main_mode: int, sub_mode: int) -> MavsdkFlightMode:
    """The MAVSDK flight mode of a PX4 main / sub mode (UNKNOWN if MAVSDK has none)."""
    return _BY_PX4.get((int(main_mode), int(sub_mode) if int(main_mode) == 4 else 0), MavsdkFlightMode.UNKNOWN)


# --- /vehicle/command ----------------------------------------------------------------------
def command_message(
    name: str, args: Sequence[float] = (), text: str = "", result: str = "", t_ns: int | None = None
) -> VehicleCommand:
    """A ``/vehicle/command`` message (``t_ns``: when it was issued, default now)."""
    if name not in COMMAND_NAMES:
        raise ValueError(f"unknown vehicle command {name!r}")
    msg = VehicleCommand(name=name, args=[float(a) for a in args], text=text, result=result)
    msg.timestamp.FromNanoseconds(time.time_ns() if t_ns is None else t_ns)
    return msg


@asynccontextmanager
async def recorded_command(
    write: Callable[[str, Message, int], object],
    name: str,
    args: Sequence[float] = (),
    text: str = "",
    t_ns: int | None = None,
) -> AsyncIterator[None]:
    """Write the command sent inside the block to ``/vehicle/command`` with its outcome, stamped
    ``t_ns`` (default: now, when the block begins), through ``write(topic, message, log_time_ns)``."""
    t = time.time_ns() if t_ns is None else t_ns
    exc: BaseException | None = None
    try:
        yield
    except BaseException as e:
        exc = e
        raise
    finally:
        write(COMMAND_TOPIC, command_message(name, args, text, outcome(exc), t), t)


def position_args(pos_ned_m: Sequence[float], yaw_deg: float) -> tuple[float, float, float, float]:
    """The args of ``offboard_start`` and ``setpoint``: north, east, down (m), yaw (deg)."""
    north, east, down = (float(v) for v in pos_ned_m)
    return north, east, down, float(yaw_deg)


def gripper_args(grab: bool, instance: int) -> tuple[float, float]:
    """The args of ``gripper``: 1 grab / 0 release, the gripper instance."""
    return 1.0 if grab else 0.0, float(instance)


def outcome(exc: BaseException | None) -> str:
    """The ``result`` text of a command that raised ``exc`` (None: it succeeded)."""
    if exc is None:
        return OK
    if isinstance(exc, DeviceTimeout):
        return f"timeout: {exc}"
    if isinstance(exc, VehicleCommandFailed):
        return f"failed: {exc}"
    if isinstance(exc, asyncio.CancelledError):
        return "cancelled"
    return f"error: {type(exc).__name__}: {exc}"


def raise_outcome(result: str) -> None:
    """Raise what a command with this recorded ``result`` raised live (nothing for "ok" or "")."""
    kind, _, detail = result.partition(": ")
    if kind == "timeout":
        raise DeviceTimeout(f"{detail} (recorded)")
    if kind in ("failed", "error"):
        raise VehicleCommandFailed(f"{detail} (recorded)")
    if kind == "cancelled":
        raise VehicleCommandFailed("the recorded command was cancelled")


# --- the recording ---------------------------------------------------------------------------
class LinkRecording:
    """Writes a vehicle link's commands and telemetry to a :class:`Recorder` (see the module docstring).

    :param max_rate_hz: at most this many ``/vehicle/state`` / ``/vehicle/rotors`` messages a second
    :param rotor_rate_hz: ACTUATOR_OUTPUT_STATUS rate to ask for (0: leave the autopilot's)
    """

    def __init__(
        self,
        recorder: Recorder,
        *,
        max_rate_hz: float = DEFAULT_MAX_RATE_HZ,
        rotor_rate_hz: float = DEFAULT_ROTOR_RATE_HZ,
    ) -> None:
        if not max_rate_hz > 0 or not rotor_rate_hz >= 0:
            raise ValueError(f"rates must be > 0 (max) and >= 0 (rotors), got {max_rate_hz}, {rotor_rate_hz}")
        self.recorder = recorder
        self._min_period_ns = round(_RATE_SLACK * 1e9 / max_rate_hz)
        self._rotor_rate_hz = rotor_rate_hz
        self._task: asyncio.Task[None] | None = None
        #: writes that failed (the flight went on)
        self.errors = 0
        self._q_wxyz: tuple[float, float, float, float] | None = None
        self._rates: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._armed = False
        self._landed_state = 0
        self._mode = MavsdkFlightMode.UNKNOWN
        self._mode_key: tuple[MavsdkFlightMode, bool, int] | None = None
        self._next_mode_ns = 0
        self._last_state_ns = 0
        self._last_rotors_ns = 0

    # --- commands ----------------------------------------------------------------------------
    def command(self, name: str, args: Sequence[float] = (), text: str = "") -> AbstractAsyncContextManager[None]:
        """Record the command sent inside the block, with its outcome, stamped with the time it began."""
        return recorded_command(self._write, name, args, text)

    # --- telemetry ---------------------------------------------------------------------------
    def start(self, telemetry: TelemetryAsync) -> None:
        """Start the telemetry task (in the running event loop); it runs until :meth:`stop`."""
        if self._task is None:
            self._task = asyncio.get_running_loop().create_task(self._run(telemetry), name="vehicle-telemetry")

    async def stop(self, timeout_s: float = 2.0) -> None:
        """Cancel the telemetry task and wait at most ``timeout_s`` for it to close its subscriptions."""
        task, self._task = self._task, None
        if task is not None:
            task.cancel()
            await asyncio.wait({task}, timeout=timeout_s)

    async def _run(self, telemetry: TelemetryAsync) -> None:
        if self._rotor_rate_hz > 0:
            try:
                async with asyncio.timeout(3.0):
                    await telemetry.set_rate_actuator_output_status(self._rotor_rate_hz)
            except Exception as exc:
                log.info(
                    "ACTUATOR_OUTPUT_STATUS at %g Hz not set (%s); recording its default rate", self._rotor_rate_hz, exc
                )
        try:
            async with asyncio.TaskGroup() as tg:
                tg.create_task(self._follow(telemetry.subscribe_attitude_quaternion(), self._on_attitude))
                tg.create_task(self._follow(telemetry.subscribe_attitude_angular_velocity_body(), self._on_rates))
                tg.create_task(self._follow(telemetry.subscribe_armed(), self._on_armed))
                tg.create_task(self._follow(telemetry.subscribe_landed_state(), self._on_landed_state))
                tg.create_task(self._follow(telemetry.subscribe_flight_mode(), self._on_flight_mode))
                tg.create_task(self._follow(telemetry.subscribe_actuator_output_status(), self._on_actuators))
                tg.create_task(self._follow(telemetry.subscribe_position_velocity_ned(), self._on_position))
        except Exception:
            self.errors += 1
            log.exception("recording the vehicle telemetry stopped")

    @staticmethod
    async def _follow(stream: AsyncIterator[Any], handle: Callable[[Any], None]) -> None:
        async with aclosing(stream) as items:  # type: ignore[type-var]
            async for item in items:
                handle(item)

    def _on_attitude(self, q: Any) -> None:
        self._q_wxyz = (q.w, q.x, q.y, q.z)

    def _on_rates(self, w: Any) -> None:
        self._rates = (w.roll_rad_s, w.pitch_rad_s, w.yaw_rad_s)

    def _on_armed(self, armed: bool) -> None:
        self._armed = bool(armed)
        self._write_mode(time.time_ns())

    def _on_landed_state(self, state: Any) -> None:
        self._landed_state = int(state)
        self._write_mode(time.time_ns())

    def _on_flight_mode(self, mode: MavsdkFlightMode) -> None:
        self._mode = mode
        self._write_mode(time.time_ns())

    def _on_position(self, pv: Any) -> None:
        t_ns = time.time_ns()
        if self._q_wxyz is None or t_ns - self._last_state_ns < self._min_period_ns:
            return
        self._last_state_ns = t_ns
        p, v = pv.position, pv.velocity
        msg = VehicleState(armed=self._armed, landed=self._landed_state == 1)
        msg.timestamp.FromNanoseconds(t_ns)
        msg.pos_ned_m.x, msg.pos_ned_m.y, msg.pos_ned_m.z = p.north_m, p.east_m, p.down_m
        msg.vel_ned_m_s.x, msg.vel_ned_m_s.y, msg.vel_ned_m_s.z = v.north_m_s, v.east_m_s, v.down_m_s
        msg.q_wxyz.w, msg.q_wxyz.x, msg.q_wxyz.y, msg.q_wxyz.z = self._q_wxyz
        msg.rates_body_rad_s.x, msg.rates_body_rad_s.y, msg.rates_body_rad_s.z = self._rates
        self._write(STATE_TOPIC, msg, t_ns)
        if t_ns >= self._next_mode_ns:
            self._write_mode(t_ns, force=True)

    def _on_actuators(self, status: Any) -> None:
        t_ns = time.time_ns()
        if t_ns - self._last_rotors_ns < self._min_period_ns:
            return
        self._last_rotors_ns = t_ns
        msg = RotorState(actuator_output=[float(u) for u in status.actuator[:4]], thrust_measured=False)
        msg.timestamp.FromNanoseconds(t_ns)
        self._write(ROTORS_TOPIC, msg, t_ns)

    def _write_mode(self, t_ns: int, force: bool = False) -> None:
        key = (self._mode, self._armed, self._landed_state)
        if key == self._mode_key and not force:
            return
        self._mode_key = key
        self._next_mode_ns = t_ns + round(MODE_PERIOD_S * 1e9)
        main, sub, name = PX4_MODES.get(self._mode, PX4_MODES[MavsdkFlightMode.UNKNOWN])
        msg = FlightMode(
            px4_main_mode=main, px4_sub_mode=sub, name=name, armed=self._armed, landed_state=self._landed_state
        )
        msg.timestamp.FromNanoseconds(t_ns)
        self._write(MODE_TOPIC, msg, t_ns)

    def _write(self, topic: str, msg: Message, t_ns: int) -> None:
        try:
            self.recorder.write(topic, msg, t_ns)
        except Exception:
            self.errors += 1
            if self.errors == 1:
                log.exception("recording the vehicle link failed; flying on without")
