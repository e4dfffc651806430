"""The vehicle link of a lockstep flight: the flight scripts' :class:`~bench.devices.vehicle.base.Vehicle`
on a :class:`~bench.sim.vehicle.vehicle.SimVehicle` stepped by the script's own waits.

::

    link = LockstepVehicle(sim.vehicle, hooks=[(20, companion.poll)], recorder=rec)
    async with link.flight_guard():
        await link.arm()
        await link.takeoff(2.0)             # steps the simulator until 2 m up (or a timeout in sim time)
        await link.sleep(10.0)              # 10 000 ticks of 1 ms, as fast as the machine goes
        await link.land()

A MAVSDK link lets time pass on the wall clock while the autopilot runs on its own; here nothing
runs between the script's awaits, so every wait *is* the simulation: it steps the vehicle tick by
tick, calling each hook (the companion, the trial's monitor) before every tick, writing a snapshot
of every topic :class:`~bench.sim.lockstep.SnapshotRecorder` knows every ``record_every`` ticks and
the commands to ``/vehicle/command`` as the MAVSDK link records them. What MAVSDK does behind the
script's back is done here too: the offboard setpoint is streamed at :data:`SETPOINT_HZ` (PX4 drops
out of OFFBOARD after ``COM_OF_LOSS_T`` without one) and ``stop_offboard`` stops the stream and
switches to AUTO.LOITER, as MAVSDK does (``src/mavsdk/plugins/offboard/offboard_impl.cpp``,
``OffboardImpl::stop``: ``stop_sending_setpoints()``, then ``set_flight_mode(FlightMode::Hold)``,
PX4's AUTO_LOITER). Timeouts count simulated seconds.

A hook stops the flight by cancelling the script's task (the trial's abort does): the waits check for
a pending cancellation after every tick, so it lands within a millisecond of simulated time.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Callable, Sequence
from contextlib import AbstractAsyncContextManager, nullcontext
from types import TracebackType
from typing import TYPE_CHECKING, Any

from bench.devices.vehicle.base import FlightLimits, MissionItem, PositionSample, check_mission, guard_flight
from bench.devices.vehicle.recording import gripper_args, position_args, recorded_command
from bench.errors import DeviceTimeout, VehicleCommandFailed
from bench.sim.lockstep import SnapshotRecorder
from bench.sim.vehicle.commander import MAIN_AUTO, MAIN_OFFBOARD, SUB_LOITER, SUB_MISSION, CommandResult
from bench.sim.vehicle.mission import PlanItem
from bench.telemetry.recorder import Recorder

if TYPE_CHECKING:
    from bench.sim.vehicle.vehicle import SimVehicle

Hook = Callable[["SimVehicle"], object]
#: MAVSDK's offboard plugin re-sends the last setpoint at 20 Hz
SETPOINT_HZ = 20.0
#: the position waits look at the estimate this often (LOCAL_POSITION_NED's rate on the MAVLink face)
POSITION_HZ = 50.0


class LockstepVehicle:
    """A :class:`~bench.devices.vehicle.base.Vehicle` whose waits step ``vehicle`` (see the module docstring).

    :param hooks: ``(every, hook)``: ``hook(vehicle)`` is called before every ``every``-th 1 ms tick
        (from the first), in order
    :param recorder: where the snapshots and commands go (None: not recorded)
    :param record_every: a snapshot every this many ticks (10: 100 Hz)
    :param t0_ns: log time of simulated t = 0 (default: now)
    """

    def __init__(
        self,
        vehicle: SimVehicle,
        *,
        limits: FlightLimits = FlightLimits(),
        hooks: Sequence[tuple[int, Hook]] = (),
        recorder: Recorder | None = None,
        record_every: int = 10,
        t0_ns: int | None = None,
    ) -> None:
        self.sim = vehicle
        self.limits = limits
        self.hooks = [(max(1, int(every)), hook) for every, hook in hooks]
        self.recorder = recorder
        self.record_every = int(record_every)
        self.t0_ns = time.time_ns() if t0_ns is None else int(t0_ns)
        self._snapshots = SnapshotRecorder(recorder) if recorder is not None else None
        self._tick = 0
        self._setpoint: tuple[tuple[float, float, float], float] | None = None
        self._setpoint_every = max(1, round(1.0 / (SETPOINT_HZ * vehicle.dt_s)))
        self._position_every = max(1, round(1.0 / (POSITION_HZ * vehicle.dt_s)))
        self._cancels_seen = 0
        self._closed = False

    # --- the clock --------------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        """Simulated time (s)."""
        return self.sim.time_s

    def log_time_ns(self) -> int:
        """The recording's log time of now: ``t0_ns`` plus the simulated time."""
        return self.t0_ns + round(self.sim.time_s * 1e9)

    async def _step(self, ticks: int) -> None:
        """Run ``ticks`` ticks (hooks, snapshot, setpoint stream, physics); a pending cancel is raised here."""
        v, hooks, task = self.sim, self.hooks, asyncio.current_task()
        for _ in range(ticks):
            for every, hook in hooks:
                if self._tick % every == 0:
                    hook(v)
            if self._snapshots is not None and self._tick % self.record_every == 0:
                self._snapshots.write(v.state, self.log_time_ns())
            if self._setpoint is not None and self._tick % self._setpoint_every == 0:
                pos, yaw_deg = self._setpoint
                v.set_position_setpoint(pos, math.radians(yaw_deg))
            v.step(1)
            self._tick += 1
            if task is not None and task.cancelling() > self._cancels_seen:
                # asked to stop (a hook aborted the flight): give the loop a turn, which raises the
                # CancelledError here, once per request
                self._cancels_seen = task.cancelling()
                await asyncio.sleep(0)

    async def _until(self, what: str, done: Callable[[], bool], timeout_s: float) -> None:
        """Step until ``done()`` (checked at :data:`POSITION_HZ`), else DeviceTimeout after ``timeout_s`` simulated."""
        deadline = self.sim.time_s + timeout_s
        while not done():
            if self.sim.time_s >= deadline:
                raise DeviceTimeout(f"{what} not reached within {timeout_s:g} s")
            await self._step(self._position_every)

    # --- Vehicle: the session -------------------------------------------------------------------
    async def close(self) -> None:
        """Write a last snapshot (the state the flight ended in); the simulator is the caller's."""
        if self._snapshots is not None and not self._closed and self._tick % self.record_every != 0:
            self._snapshots.write(self.sim.state, self.log_time_ns())
        self._closed = True

    async def __aenter__(self) -> LockstepVehicle:
        return self

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        await self.close()

    # --- Vehicle: state --------------------------------------------------------------------------
    async def wait_healthy(self, timeout_s: float = 20.0) -> None:
        """The simulated estimator is healthy from the first tick (as SITL reports once it has run a tick)."""
        await self._step(1)

    async def position(self, timeout_s: float = 2.0) -> PositionSample:
        """The next position sample (the estimate, one :data:`POSITION_HZ` period on)."""
        await self._step(self._position_every)
        s = self.sim.state
        return PositionSample(tuple(s.pos_ned_m), tuple(s.vel_ned_m_s))  # type: ignore[arg-type]

    async def wait_position(
        self, pos_ned_m: Sequence[float], *, tolerance_m: float = 0.2, timeout_s: float = 20.0
    ) -> PositionSample:
        """Step until the estimate is within ``tolerance_m`` of ``pos_ned_m``."""
        target = tuple(float(v) for v in pos_ned_m)
        await self._until(
            f"position {target}", lambda: math.dist(self.sim.state.pos_ned_m, target) <= tolerance_m, timeout_s
        )
        s = self.sim.state
        return PositionSample(tuple(s.pos_ned_m), tuple(s.vel_ned_m_s))  # type: ignore[arg-type]

    async def wait_flight_mode(self, mode: Any, timeout_s: float = 5.0) -> None:
        """Step until the vehicle is in ``mode`` (a MAVSDK ``FlightMode``)."""
        from bench.devices.vehicle.recording import flight_mode_of

        def there() -> bool:
            s = self.sim.state
            return bool(flight_mode_of(s.main_mode, s.sub_mode) == mode)

        await self._until(f"flight mode {getattr(mode, 'name', mode)}", there, timeout_s)

    async def wait_disarmed(self, timeout_s: float = 30.0) -> None:
        await self._until("disarmed", lambda: not self.sim.state.armed, timeout_s)

    async def sleep(self, duration_s: float) -> None:
        """Let ``duration_s`` simulated seconds pass."""
        await self._step(round(duration_s / self.sim.dt_s))

    # --- Vehicle: commands -----------------------------------------------------------------------
    def _recorded(self, name: str, args: Sequence[float] = (), text: str = "") -> AbstractAsyncContextManager[None]:
        """Record the command sent inside the block to ``/vehicle/command`` with its outcome (if recording)."""
        if self.recorder is None:
            return nullcontext()
        return recorded_command(self.recorder.write, name, args, text, self.log_time_ns())

    @staticmethod
    def _accepted(what: str, reply: tuple[CommandResult, str]) -> None:
        result, text = reply
        if result != CommandResult.ACCEPTED:
            raise VehicleCommandFailed(f"{what} failed: {text or result.name}")

    async def arm(self) -> None:
        async with self._recorded("arm"):
            self._accepted("arm", self.sim.arm())

    async def disarm(self) -> None:
        async with self._recorded("disarm"):
            self._accepted("disarm", self.sim.disarm())

    async def emergency_stop(self) -> None:
        """Cut the motors now (forced disarm, also in the air)."""
        async with self._recorded("kill"):
            self._setpoint = None
            self._accepted("emergency stop", self.sim.disarm(force=True))

    async def terminate(self) -> None:
        """Flight termination: the motors stop, latched (the simulator's MAV_CMD_DO_FLIGHTTERMINATION)."""
        async with self._recorded("terminate"):
            self._setpoint = None
            self._accepted("flight termination", self.sim.terminate())

    async def takeoff(self, alt_m: float | None = None, *, tolerance_m: float = 0.2, timeout_s: float = 30.0) -> None:
        """Take off to ``alt_m`` above home (None: MIS_TAKEOFF_ALT) and step until there."""
        target_m = float(alt_m) if alt_m is not None else float(self.sim.get_param("MIS_TAKEOFF_ALT") or 2.5)
        self.limits.check_altitude(target_m)
        async with self._recorded("takeoff", () if alt_m is None else (target_m,)):
            self._accepted("takeoff", self.sim.takeoff(target_m))
        home_down_m = self.sim.state.home_pos_ned_m[2]
        await self._until(
            f"takeoff altitude {target_m:g} m",
            lambda: abs(home_down_m - self.sim.state.pos_ned_m[2] - target_m) <= tolerance_m,
            timeout_s,
        )

    async def set_position(self, pos_ned_m: Sequence[float], yaw_deg: float = 0.0) -> None:
        """Update the offboard position setpoint (streamed at :data:`SETPOINT_HZ`)."""
        self.limits.check_position(pos_ned_m)
        async with self._recorded("setpoint", position_args(pos_ned_m, yaw_deg)):
            self._send_setpoint(pos_ned_m, yaw_deg)

    def _send_setpoint(self, pos_ned_m: Sequence[float], yaw_deg: float) -> None:
        north, east, down = (float(v) for v in pos_ned_m)
        if not self.sim.set_position_setpoint((north, east, down), math.radians(yaw_deg)):
            raise VehicleCommandFailed(f"offboard setpoint ({north:g}, {east:g}, {down:g}) m refused")
        self._setpoint = ((north, east, down), float(yaw_deg))

    async def start_offboard(self, pos_ned_m: Sequence[float], yaw_deg: float = 0.0) -> None:
        """Set a first setpoint, then switch to OFFBOARD."""
        self.limits.check_position(pos_ned_m)
        async with self._recorded("offboard_start", position_args(pos_ned_m, yaw_deg)):
            self._send_setpoint(pos_ned_m, yaw_deg)
            self._accepted("start offboard", self.sim.set_mode(MAIN_OFFBOARD))

    async def stop_offboard(self) -> None:
        """Stop streaming and hold (AUTO.LOITER), as MAVSDK's ``Offboard::stop`` asks PX4 for HOLD."""
        async with self._recorded("offboard_stop"):
            self._setpoint = None
            self._accepted("stop offboard", self.sim.set_mode(MAIN_AUTO, SUB_LOITER))

    async def land(self, *, wait_disarmed: bool = True, timeout_s: float = 60.0) -> None:
        """Land here; by default step until the auto-disarm (COM_DISARM_LAND)."""
        async with self._recorded("land"):
            self._setpoint = None
            self._accepted("land", self.sim.land())
        if wait_disarmed:
            await self.wait_disarmed(timeout_s)

    async def gripper(self, grab: bool, instance: int = 1) -> None:
        """Grab (the object within reach) or release."""
        async with self._recorded("gripper", gripper_args(grab, instance)):
            self._accepted("gripper grab" if grab else "gripper release", self.sim.gripper(grab))

    # --- Vehicle: missions (the plan handed to the simulator, no MAVLink in between) ------------------
    async def upload_mission(self, items: Sequence[MissionItem]) -> None:
        """The plan as the MAVLink face would make it: x, y as given, altitudes above home."""
        check_mission(self.limits, items)
        home_down_m = float(self.sim.state.home_pos_ned_m[2])
        plan = [_plan_item(item, home_down_m) for item in items]
        async with self._recorded("mission_upload", (float(len(plan)),)):
            self.sim.upload_mission(plan)

    async def start_mission(self) -> None:
        """AUTO.MISSION (MAVSDK's ``start_mission`` sets the Mission flight mode)."""
        async with self._recorded("mission_start"):
            self._setpoint = None
            self._accepted("start mission", self.sim.set_mode(MAIN_AUTO, SUB_MISSION))

    async def wait_mission_current(self, seq: int, timeout_s: float = 60.0) -> int:
        """Step until the current item is ``seq`` or later, or the mission is done (checked at 100 Hz,
        the commander's rate, so a phase starts within 10 ms of its item)."""
        deadline = self.sim.time_s + timeout_s
        while True:
            status = self.sim.mission_status()
            if status.current >= seq or status.finished:
                return status.current
            if self.sim.time_s >= deadline:
                raise DeviceTimeout(f"mission item {seq} not reached within {timeout_s:g} s")
            await self._step(10)

    async def get_param(self, name: str) -> float:
        value = self.sim.get_param(name)
        if value is None:
            raise VehicleCommandFailed(f"get parameter {name} failed: the vehicle has no such parameter")
        return float(value)

    async def set_param(self, name: str, value: float) -> None:
        async with self._recorded("set_param", (float(value),), name):
            if not self.sim.set_param(name, float(value)):
                raise VehicleCommandFailed(f"set parameter {name} failed: refused")

    def flight_guard(self, *, land_timeout_s: float = 60.0) -> AbstractAsyncContextManager[LockstepVehicle]:
        """On an exception or cancellation inside: land and step until disarmed; if that fails, cut the motors."""
        return guard_flight(self, land_timeout_s=land_timeout_s)


def _plan_item(item: MissionItem, home_down_m: float) -> PlanItem:
    """A script's mission item as the simulator's plan item (altitudes above home, as on MAVLink)."""
    north, east, down = (float(v) for v in item.pos_ned_m)
    if item.kind == "takeoff":
        return PlanItem("takeoff", (math.nan, math.nan, home_down_m + down))
    if item.kind == "waypoint":
        pos = (north, east, home_down_m + down)
        return PlanItem("waypoint", pos, hold_s=item.hold_s, acceptance_m=item.acceptance_m)
    if item.kind == "gripper":
        return PlanItem("gripper", grab=item.grab)
    if item.kind == "land":
        return PlanItem("land")
    return PlanItem("rtl")
