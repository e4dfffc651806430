"""The arms from a recording: recorded /arms/state and /arms/servos, commands checked against /arms/command.

``replay://run.mcap`` gives a :class:`ReplayArms`. Each :meth:`ReplayArms.poll` returns the
recorded state playing now (``timing="recorded"``, paced by the recorded log times) or the
next recorded state (``timing="fast"``). Each :meth:`ReplayArms.move` is clamped exactly as the
hardware driver clamps it and checked against the next recorded ``/arms/command``: a goal or
clamp flag that differs is a divergence, collected in :attr:`ReplayArms.commands` (or raised
as ``ReplayDivergence`` with ``strict``). Torque, hold and reboot do nothing to a recording.

Recorded ``/arms/servos`` entries keep only the total of communication errors; it appears as
``CommCounters.timeouts``.
"""

from __future__ import annotations

import bisect
import time
from collections.abc import Sequence

from bench.devices.arms.base import ArmsState, CommCounters, MoveResult, ServoReading, clamp_goals
from bench.devices.arms.calibration import ArmsCalibration, load_calibration
from bench.devices.arms.messages import command_message
from bench.devices.arms.xm430 import hardware_error_text
from bench.errors import DeviceError, DeviceTimeout, ServoFault, ServoHardwareError, ServoSilent
from bench.model.vehicle import VehicleSpec
from bench.telemetry.messages import ArmState, ServoStatus
from bench.telemetry.reader import Recording
from bench.telemetry.replay import CommandLog, ReplayClock, Timing
from bench.vehicles import load_vehicle


class ReplayArms:
    """An :class:`~bench.devices.arms.base.ArmSet` playing back a recording."""

    def __init__(
        self,
        recording: Recording,
        *,
        spec: VehicleSpec | None = None,
        calibration: ArmsCalibration | None = None,
        timing: Timing = "fast",
        speed: float = 1.0,
        strict: bool = False,
    ) -> None:
        if timing not in ("recorded", "fast"):
            raise DeviceError(f"timing must be 'recorded' or 'fast', got {timing!r}", field="timing")
        self.spec = spec if spec is not None else load_vehicle()
        self.calibration = calibration if calibration is not None else load_calibration()
        self.recording, self.timing = recording, timing
        states: list[tuple[int, ArmState]] = []
        self._servo_msgs: list[tuple[int, ServoStatus]] = []
        for topic, t_ns, msg in recording.messages(["/arms/state", "/arms/servos"]):
            if topic == "/arms/state":
                states.append((t_ns, msg))  # type: ignore[arg-type]
            else:
                self._servo_msgs.append((t_ns, msg))  # type: ignore[arg-type]
        if not states:
            raise DeviceError(f"{recording.path}: no /arms/state in this recording", field="connect")
        self._states = states
        self._state_times = [t for t, _ in states]
        self._servo_times = [t for t, _ in self._servo_msgs]
        #: the recorded commands and every divergence from them
        self.commands = CommandLog(recording, "/arms/command", strict=strict)
        self._clock = ReplayClock(states[0][0], speed)
        self._clock.start()
        self._index = -1
        self._latest: ArmsState | None = None

    @property
    def servo_ids(self) -> tuple[int, ...]:
        return self.calibration.servo_ids

    @property
    def faulted(self) -> bool:
        return self.state().faulted

    @property
    def faults(self) -> tuple[ServoFault, ...]:
        return self.state().faults

    @property
    def at_end(self) -> bool:
        """The last recorded state is playing."""
        return self._index >= len(self._states) - 1

    def move(self, theta_rad: Sequence[float]) -> MoveResult:
        lo, hi = self.spec.theta_bounds_rad
        result = clamp_goals(theta_rad, lo, hi)
        state = self.state()
        if state.faulted:
            raise state.faults[0]
        self.commands.check(command_message(result, time.time_ns()))
        return result

    def poll(self) -> ArmsState:
        if self.timing == "fast":
            self._index = min(self._index + 1, len(self._states) - 1)
        else:
            self._index = max(0, bisect.bisect_right(self._state_times, self._clock.now_ns()) - 1)
        self._latest = self._build(self._index)
        return self._latest

    def state(self) -> ArmsState:
        return self._latest if self._latest is not None else self.poll()

    def wait_until_reached(self, tolerance_rad: float = 0.01, timeout_s: float = 5.0) -> ArmsState:
        deadline = time.monotonic() + timeout_s
        while True:
            state = self.poll()
            if state.faulted:
                raise state.faults[0]
            if all(abs(m - c) <= tolerance_rad for m, c in zip(state.theta_meas_rad, state.theta_cmd_rad, strict=True)):
                return state
            if self.at_end or time.monotonic() >= deadline:
                raise DeviceTimeout(
                    "the recorded arms did not reach their goals"
                    + (" before the recording ended" if self.at_end else f" within {timeout_s:g} s")
                )
            if self.timing == "recorded":
                time.sleep(0.01)

    def hold(self) -> tuple[float, ...]:
        return self.state().theta_meas_rad

    def torque_on(self) -> None:
        """Nothing to do on a recording."""

    def torque_off(self) -> tuple[int, ...]:
        return ()

    def reboot(self, servo_id: int) -> None:
        """Nothing to do on a recording."""

    def clear_faults(self) -> tuple[ServoFault, ...]:
        return self.faults

    def start_polling(self, rate_hz: float = 50.0) -> None:
        """The recording's own timing paces a replay; nothing to start."""

    def stop_polling(self) -> None:
        """Nothing to stop."""

    def close(self) -> None:
        """Nothing to close."""

    def __enter__(self) -> ReplayArms:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _build(self, index: int) -> ArmsState:
        t_ns, msg = self._states[index]
        k = bisect.bisect_right(self._servo_times, t_ns) - 1
        entries = {e.id: e for e in self._servo_msgs[k][1].servos} if k >= 0 else {}
        readings: list[ServoReading] = []
        faults: list[ServoFault] = []
        for i, cal in enumerate(self.calibration.arms):
            e = entries.get(cal.servo_id)
            theta = e.position_rad if e is not None else msg.theta_meas_rad[i]
            goal = msg.theta_cmd_rad[i]
            bits = e.hardware_error if e is not None else 0
            readings.append(
                ServoReading(
                    servo_id=cal.servo_id,
                    arm=cal.arm,
                    responding=not (e is not None and e.silent),
                    position_ticks=round(cal.ticks_exact(theta)),
                    goal_ticks=round(cal.ticks_exact(goal)),
                    theta_rad=theta,
                    velocity_rad_s=e.velocity_rad_s if e else 0.0,
                    current_a=e.current_a if e else 0.0,
                    input_voltage_v=e.input_voltage_v if e else 0.0,
                    temperature_c=e.temperature_c if e else 0.0,
                    moving=msg.moving,
                    hardware_error=bits,
                    torque_enabled=e.torque_enabled if e else False,
                    comm=CommCounters(retries=e.comm_retries if e else 0, timeouts=e.comm_errors if e else 0),
                )
            )
            if bits:
                faults.append(
                    ServoHardwareError(
                        cal.servo_id, bits, f"(arm {cal.arm}) hardware error {hardware_error_text(bits)} (recorded)"
                    )
                )
            elif e is not None and e.silent:
                faults.append(ServoSilent(cal.servo_id, f"(arm {cal.arm}) stopped answering (recorded)"))
        if msg.faulted and not faults:
            # recordings older than ServoEntry.silent cannot name the silent servo
            faults.append(ServoFault(0, "unknown servo: the arm set was faulted in the recording"))
        return ArmsState(
            t_ns=t_ns,
            theta_cmd_rad=tuple(msg.theta_cmd_rad),
            theta_meas_rad=tuple(msg.theta_meas_rad),
            moving=msg.moving,
            faulted=msg.faulted or bool(faults),
            faults=tuple(faults),
            servos=tuple(readings),
        )
