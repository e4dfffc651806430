"""The arms driver: four XM430-W350 servos on one Protocol 2.0 bus, through dynamixel-sdk.

::

    with DxlArms("/dev/ttyUSB0", baud=1_000_000, spec=load_vehicle()) as arms:
        arms.torque_on()
        arms.move([0.6, 0.7, 0.8, 0.9])   # rad, arms 1..4; clamped to the travel first
        arms.wait_until_reached()

Every call to the bus goes through dynamixel-sdk (``PacketHandler``, ``GroupSyncRead``,
``GroupSyncWrite``) on a :class:`DxlPort`, the SDK's ``PortHandler`` that also lowers the
USB latency timer where the device has one (a pty does not; see docs/arms.md).

- **Poll** (:meth:`DxlArms.poll`): one sync read of addresses 116..146 of all four servos
  (goal read-back, moving, current, velocity, position, voltage, temperature). The alert bit
  (0x80) of a status packet's error byte triggers a read of 64..70 (torque enable, hardware
  error status) for that servo only.
- **Move** (:meth:`DxlArms.move`): clamp to the travel (in angle, then in ticks, rounded
  inward), one sync write of the four goal positions, then a poll whose goal read-back
  verifies it; a goal that did not arrive is re-sent (counted as a resend).
- **Faults**: timeouts, CRC/length errors and a servo reporting our packet damaged are retried
  up to ``retries`` times and counted per servo. A servo failing ``silent_after`` polls in a
  row is :class:`~bench.errors.ServoSilent`; hardware-error bits become
  :class:`~bench.errors.ServoHardwareError` naming the bits. Either marks the set faulted,
  calls ``on_fault``, holds the arms at their present angles and refuses moves until
  :meth:`DxlArms.clear_faults` / :meth:`DxlArms.reboot`. The driver never turns the torque off
  by itself; :meth:`DxlArms.hold` and :meth:`DxlArms.torque_off` are the e-stop paths, best
  effort on every servo.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import serial
from dynamixel_sdk import GroupSyncRead, GroupSyncWrite, PacketHandler, PortHandler
from dynamixel_sdk.port_handler import LATENCY_TIMER
from dynamixel_sdk.protocol2_packet_handler import ERRBIT_ALERT, ERRNUM_CRC
from dynamixel_sdk.robotis_def import BROADCAST_ID, COMM_RX_CORRUPT, COMM_SUCCESS, COMM_TX_FAIL

from bench.devices.arms import xm430
from bench.devices.arms.base import (
    ArmsState,
    CommCounters,
    FaultCallback,
    MoveResult,
    ServoReading,
    clamp_goals,
)
from bench.devices.arms.calibration import ArmsCalibration, ArmServoCal, load_calibration
from bench.devices.arms.messages import command_message, servos_message, state_message
from bench.errors import DeviceError, DeviceTimeout, ServoFault, ServoHardwareError, ServoSilent
from bench.model.vehicle import VehicleSpec
from bench.telemetry.recorder import Recorder
from bench.vehicles import load_vehicle

log = logging.getLogger(__name__)

#: latency the packet timeout allows for (ms) once the USB latency timer is at 1 ms
LOW_LATENCY_MS = 4.0
#: profile acceleration when none is given: full speed (3 rad/s) in 0.1 s
DEFAULT_ACCEL_RAD_S2 = 30.0
#: a silent servo is pinged every this many polls, to notice it answering again
PROBE_EVERY = 10
REBOOT_TIMEOUT_S = 2.0
LOCK_TIMEOUT_S = 2.0
#: how often /arms/servos is recorded (Hz), and whenever the faults change; /arms/state every poll
SERVOS_RECORD_HZ = 20.0


class DxlPort(PortHandler):  # type: ignore[misc]  # dynamixel-sdk ships no type hints
    """dynamixel-sdk's ``PortHandler`` with the USB latency timer taken into account.

    A U2D2 is an FTDI USB-serial adapter whose latency timer (16 ms by default) delays every
    status packet; the SDK's packet timeout assumes those 16 ms. On open this port asks the
    kernel for low-latency mode (pyserial's ``set_low_latency_mode``, ioctl TIOCSSERIAL); where
    that works the packet timeout allows ``LOW_LATENCY_MS`` instead. A pty has no serial
    driver behind it (the ioctl fails with ENOTTY) and no latency timer either: the SDK's 16 ms
    stay, which only matters when a reply is lost. ``latency_ms`` overrides both.
    """

    def __init__(self, port_name: str, latency_ms: float | None = None) -> None:
        super().__init__(port_name)
        self.low_latency = False
        self._latency_override = latency_ms
        self.latency_ms = float(LATENCY_TIMER if latency_ms is None else latency_ms)

    def setupPort(self, cflag_baud: int) -> bool:
        ok = bool(super().setupPort(cflag_baud))
        try:
            self.ser.set_low_latency_mode(True)
            self.low_latency = True
        except (ValueError, OSError, AttributeError):  # a pty: "Inappropriate ioctl for device"
            self.low_latency = False
        if self._latency_override is None:
            self.latency_ms = LOW_LATENCY_MS if self.low_latency else float(LATENCY_TIMER)
        return ok

    def setPacketTimeout(self, packet_length: int) -> None:
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = self.tx_time_per_byte * packet_length + 2.0 * self.latency_ms + 2.0


def open_port(port_path: str, baud: int, latency_ms: float | None = None) -> DxlPort:
    """Open ``port_path`` at ``baud``; ``DeviceError`` (one line) if it cannot be opened."""
    if baud not in xm430.BAUD_CODES:
        rates = ", ".join(str(b) for b in xm430.BAUD_CODES)
        raise DeviceError(f"baud {baud} is not an XM430 bit rate ({rates})", field="baud")
    port = DxlPort(port_path, latency_ms)
    port.baudrate = baud
    try:
        if not port.openPort():
            raise DeviceError(f"cannot open {port_path} at {baud} bps", field="connect")
    except (serial.SerialException, OSError) as exc:
        reason = os.strerror(exc.errno) if exc.errno else str(exc)
        raise DeviceError(f"cannot open {port_path}: {reason}", field="connect") from None
    return port


@dataclass(frozen=True)
class ScanEntry:
    """A servo that answered a broadcast ping."""

    servo_id: int
    model_number: int
    firmware_version: int

    @property
    def is_xm430_w350(self) -> bool:
        return self.model_number == xm430.MODEL_XM430_W350


def scan_bus(port_path: str, baud: int = 57600, latency_ms: float | None = None) -> list[ScanEntry]:
    """Broadcast-ping the bus (about 1 s) and list every servo that answered, by id."""
    port = open_port(port_path, baud, latency_ms)
    try:
        found, _result = PacketHandler(2.0).broadcastPing(port)
    finally:
        port.closePort()
    return [ScanEntry(i, model, fw) for i, (model, fw) in sorted(found.items())]


@dataclass
class _Servo:
    """What the driver knows about one servo."""

    cal: ArmServoCal
    travel: tuple[int, int]
    counts: CommCounters = field(default_factory=CommCounters)
    last: xm430.StateBlock | None = None
    responding: bool = True
    fail_streak: int = 0
    hardware_error: int = 0
    torque_enabled: bool = False
    #: torque the user asked for (restored after a reboot)
    torque_wanted: bool = False
    #: goal ticks last sent (None until the first move / hold / torque on)
    goal_ticks: int | None = None
    fault: ServoFault | None = None
    #: low 7 bits of the error byte of the last refused transaction
    refused: int = 0

    @property
    def servo_id(self) -> int:
        return self.cal.servo_id

    def clamp_ticks(self, ticks: float) -> int:
        lo, hi = self.travel
        return min(hi, max(lo, round(ticks)))


_OK, _RETRY, _REFUSED = 0, 1, 2


class DxlArms:
    """The arm set on a Dynamixel bus (implements :class:`bench.devices.arms.base.ArmSet`).

    :param port_path: serial device (``/dev/ttyUSB0``) or a simulated bus's pty.
    :param baud: bus bit rate (the XM430's default is 57600).
    :param spec: vehicle spec: arm travel and servo speed limit (default: the paper's vehicle).
    :param calibration: servo ids, zero offsets and directions (default ``calibrations/arms.toml``).
    :param retries: retries of a failed transaction.
    :param silent_after: polls in a row without an answer before a servo counts as silent.
    :param accel_rad_s2: profile acceleration limit (rad/s^2).
    :param latency_ms: override the latency the packet timeout allows for.
    :param recorder: if given, /arms/command, /arms/state and /arms/servos are recorded.
    :param on_fault: called with each new :class:`~bench.errors.ServoFault`.
    :param hold_on_fault: freeze the arms at their present angles when a fault appears.
    :param on_close: called after the port is closed (a sim:// backend stops its bus here).
    """

    def __init__(
        self,
        port_path: str,
        *,
        baud: int = 57600,
        spec: VehicleSpec | None = None,
        calibration: ArmsCalibration | None = None,
        retries: int = 3,
        silent_after: int = 3,
        accel_rad_s2: float = DEFAULT_ACCEL_RAD_S2,
        latency_ms: float | None = None,
        recorder: Recorder | None = None,
        on_fault: FaultCallback | None = None,
        hold_on_fault: bool = True,
        on_close: Callable[[], None] | None = None,
    ) -> None:
        self.spec = spec if spec is not None else load_vehicle()
        self.calibration = calibration if calibration is not None else load_calibration()
        if retries < 0 or silent_after < 1:
            raise ValueError("retries must be >= 0 and silent_after >= 1")
        if not accel_rad_s2 > 0:
            raise ValueError(f"accel_rad_s2 must be > 0, got {accel_rad_s2}")
        self.port_path, self.baud = port_path, baud
        self._retries, self._silent_after, self._accel = retries, silent_after, accel_rad_s2
        self._recorder, self._on_fault, self._hold_on_fault = recorder, on_fault, hold_on_fault
        self._on_close = on_close
        lo, hi = self.spec.theta_bounds_rad
        self._theta_lo, self._theta_hi = lo, hi
        self._servos = [_Servo(cal, cal.travel_ticks(lo, hi)) for cal in self.calibration.arms]
        self._lock = threading.RLock()
        self._latest: ArmsState | None = None
        self._polls = 0
        self._last_servos_record_s = -math.inf
        self._recorded_faults: tuple[str, ...] = ()
        self._poller: threading.Thread | None = None
        self._stop_polling = threading.Event()
        self._closed = False
        self._ph = PacketHandler(2.0)
        self._port = open_port(port_path, baud, latency_ms)
        try:
            self._connect()
        except BaseException:
            self._port.closePort()
            raise

    # --- properties --------------------------------------------------------------------------
    @property
    def servo_ids(self) -> tuple[int, ...]:
        return self.calibration.servo_ids

    @property
    def low_latency(self) -> bool:
        """Whether the port's USB latency timer could be lowered (False on a pty)."""
        return self._port.low_latency

    @property
    def faulted(self) -> bool:
        return any(s.fault is not None for s in self._servos)

    @property
    def faults(self) -> tuple[ServoFault, ...]:
        return tuple(s.fault for s in self._servos if s.fault is not None)

    def counters(self) -> dict[int, CommCounters]:
        """Communication counters of each servo, by id."""
        return {s.servo_id: s.counts.copy() for s in self._servos}

    # --- commands ----------------------------------------------------------------------------
    def move(self, theta_rad: Sequence[float]) -> MoveResult:
        result = clamp_goals(theta_rad, self._theta_lo, self._theta_hi)
        with self._bus():
            if self.faulted:
                raise self.faults[0]
            ticks = [s.clamp_ticks(s.cal.ticks_exact(g)) for s, g in zip(self._servos, result.goal_rad, strict=True)]
            writer = GroupSyncWrite(self._port, self._ph, xm430.ADDR_GOAL_POSITION, 4)
            for s, t in zip(self._servos, ticks, strict=True):
                writer.addParam(s.servo_id, list(t.to_bytes(4, "little", signed=True)))
                s.goal_ticks = t
                s.counts.packets += 1
            self._call(writer.txPacket)
            if self._recorder is not None:
                self._recorder.write("/arms/command", command_message(result, time.time_ns()))
        state = self.poll()
        if state.faulted:
            raise state.faults[0]
        return result

    def poll(self) -> ArmsState:
        with self._bus():
            self._polls += 1
            new_faults = self._poll_locked()
            if new_faults and self._hold_on_fault:
                self._hold_locked()
            state = self._build_state()
            self._latest = state
        self._record(state)
        for fault in new_faults:
            self._report(fault)
        return state

    def state(self) -> ArmsState:
        latest = self._latest
        if self._poller is not None and latest is not None:
            return latest
        return self.poll()

    def wait_until_reached(self, tolerance_rad: float = 0.01, timeout_s: float = 5.0) -> ArmsState:
        deadline = time.monotonic() + timeout_s
        while True:
            state = self.state()
            if state.faulted:
                raise state.faults[0]
            if all(abs(m - c) <= tolerance_rad for m, c in zip(state.theta_meas_rad, state.theta_cmd_rad, strict=True)):
                return state
            if time.monotonic() >= deadline:
                error = max(abs(m - c) for m, c in zip(state.theta_meas_rad, state.theta_cmd_rad, strict=True))
                raise DeviceTimeout(
                    f"arms did not reach their goals within {timeout_s:g} s (worst error {math.degrees(error):.2f} deg)"
                )
            time.sleep(0.01)

    def hold(self) -> tuple[float, ...]:
        with self._bus(e_stop=True):
            held = self._hold_locked()
            self._latest = self._build_state()
        return held

    def torque_on(self) -> None:
        problems: list[ServoFault] = []
        with self._bus():
            for s in self._servos:
                s.torque_wanted = True
                if not self._goal_to_present(s) or self._write(s, xm430.ADDR_TORQUE_ENABLE, 1, 1) is None:
                    problems.append(ServoSilent(s.servo_id, "torque on: no answer"))
                    continue
                s.torque_enabled = True
                block = self._read(s, xm430.ADDR_TORQUE_ENABLE, 7)
                if block is not None and not block[0]:
                    s.torque_enabled = False
                    bits = block[6]
                    problems.append(
                        ServoHardwareError(
                            s.servo_id,
                            bits,
                            f"torque on refused: hardware error {xm430.hardware_error_text(bits)}; reboot it",
                        )
                    )
        if problems:
            raise problems[0]

    def torque_off(self) -> tuple[int, ...]:
        unconfirmed = []
        with self._bus(e_stop=True):
            for s in self._servos:
                s.torque_wanted = False
                if self._write(s, xm430.ADDR_TORQUE_ENABLE, 1, 0) is None:
                    unconfirmed.append(s.servo_id)
                else:
                    s.torque_enabled = False
            # and once more to everyone: a broadcast write needs no answer
            self._port.is_using = False
            self._call(lambda: self._ph.write1ByteTxOnly(self._port, BROADCAST_ID, xm430.ADDR_TORQUE_ENABLE, 0))
        return tuple(unconfirmed)

    def reboot(self, servo_id: int) -> None:
        s = self._servo(servo_id)
        with self._bus():
            if self._transact(s, lambda: _no_data(self._ph.reboot(self._port, servo_id))) is None:
                raise ServoSilent(servo_id, "reboot: no answer")
            deadline = time.monotonic() + REBOOT_TIMEOUT_S
            while self._call3(lambda: self._ph.ping(self._port, servo_id))[1:] != (COMM_SUCCESS, 0):
                if time.monotonic() >= deadline:  # (silence while it boots is no comm error)
                    raise ServoSilent(servo_id, f"did not come back within {REBOOT_TIMEOUT_S:g} s of a reboot")
                time.sleep(0.02)
            s.fault, s.hardware_error, s.responding, s.fail_streak = None, 0, True, 0
            s.torque_enabled = False
            self._configure(s)
            self._goal_to_present(s)
            if s.torque_wanted and self._write(s, xm430.ADDR_TORQUE_ENABLE, 1, 1) is not None:
                s.torque_enabled = True

    def clear_faults(self) -> tuple[ServoFault, ...]:
        with self._bus():
            for s in self._servos:
                if s.fault is None:
                    continue
                error_status = self._read(s, xm430.ADDR_HARDWARE_ERROR_STATUS, 1)
                if error_status is not None and error_status[0] == 0:
                    s.fault, s.hardware_error, s.responding, s.fail_streak = None, 0, True, 0
            return self.faults

    def start_polling(self, rate_hz: float = 50.0) -> None:
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
        if self._poller is not None:
            return
        self._stop_polling.clear()
        self._poller = threading.Thread(target=self._poll_loop, args=(1.0 / rate_hz,), name="arms-poller", daemon=True)
        self._poller.start()

    def stop_polling(self) -> None:
        poller, self._poller = self._poller, None
        if poller is not None:
            self._stop_polling.set()
            poller.join(timeout=2.0)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self.stop_polling()
        with contextlib.suppress(Exception):
            self._port.closePort()
        if self._on_close is not None:
            self._on_close()

    def __enter__(self) -> DxlArms:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- connecting ----------------------------------------------------------------------------
    def _connect(self) -> None:
        for s in self._servos:
            got = self._transact(s, partial(self._ph.ping, self._port, s.servo_id))
            if got is None:
                raise DeviceError(
                    f"servo {s.servo_id} (arm {s.cal.arm}) does not answer on {self.port_path} at "
                    f"{self.baud} bps: check power, wiring, its id and baud (`bench arms scan`)"
                )
            if got[0] != xm430.MODEL_XM430_W350:
                raise DeviceError(
                    f"servo {s.servo_id} (arm {s.cal.arm}) is model {got[0]}, not an XM430-W350 "
                    f"({xm430.MODEL_XM430_W350})"
                )
        for s in self._servos:
            self._configure(s)
            s.torque_wanted = s.torque_enabled
        self.poll()

    def _configure(self, s: _Servo) -> None:
        """Position mode and position limits = the travel (EEPROM, written only when they
        differ, with the torque off as the servo requires); profile velocity = the vehicle's
        servo speed limit and profile acceleration (RAM)."""
        eeprom = self._read(s, xm430.ADDR_OPERATING_MODE, 1)
        limits = self._read(s, xm430.ADDR_MAX_POSITION_LIMIT, 8)
        torque = self._read(s, xm430.ADDR_TORQUE_ENABLE, 7)
        if eeprom is None or limits is None or torque is None:
            raise DeviceError(f"servo {s.servo_id}: cannot read its settings")
        lo, hi = s.travel
        hi_now, lo_now = int.from_bytes(bytes(limits[:4]), "little"), int.from_bytes(bytes(limits[4:]), "little")
        s.torque_enabled = bool(torque[0])
        s.hardware_error = torque[6]
        if eeprom[0] != xm430.OPERATING_MODE_POSITION or (lo_now, hi_now) != (lo, hi):
            torque_was_on = s.torque_enabled
            if torque_was_on:
                self._require(s, self._write(s, xm430.ADDR_TORQUE_ENABLE, 1, 0), "torque off to configure")
                s.torque_enabled = False
            self._require(
                s, self._write(s, xm430.ADDR_OPERATING_MODE, 1, xm430.OPERATING_MODE_POSITION), "set position mode"
            )
            self._require(s, self._write(s, xm430.ADDR_MAX_POSITION_LIMIT, 4, hi), "set max position limit")
            self._require(s, self._write(s, xm430.ADDR_MIN_POSITION_LIMIT, 4, lo), "set min position limit")
            if torque_was_on:  # back on, holding where it is
                self._require(s, self._goal_to_present(s) or None, "hold after configuring")
                self._require(s, self._write(s, xm430.ADDR_TORQUE_ENABLE, 1, 1), "torque on after configuring")
                s.torque_enabled = True
        velocity = xm430.profile_velocity_units(self.spec.servo.max_speed_rad_s)
        accel = xm430.profile_acceleration_units(self._accel)
        self._require(s, self._write(s, xm430.ADDR_PROFILE_ACCELERATION, 4, accel), "set profile acceleration")
        self._require(s, self._write(s, xm430.ADDR_PROFILE_VELOCITY, 4, velocity), "set profile velocity")
        if s.hardware_error and s.fault is None:
            s.fault = self._hardware_fault(s)
            self._report(s.fault)

    @staticmethod
    def _require(s: _Servo, got: object, what: str) -> None:
        if got is None:
            why = f"refused (status error {s.refused})" if s.refused else "no answer"
            raise DeviceError(f"servo {s.servo_id}: {what}: {why}")

    # --- polling -------------------------------------------------------------------------------
    def _poll_locked(self) -> list[ServoFault]:
        members = [s for s in self._servos if s.responding]
        answers = self._sync_read(members) if members else {}
        for s in members:
            if s.servo_id not in answers:  # retry one by one
                s.counts.retries += 1
                got = self._transact(
                    s,
                    partial(self._ph.readTxRx, self._port, s.servo_id, *xm430.STATE_BLOCK),
                    retries=self._retries - 1,
                )
                if got is not None:
                    answers[s.servo_id] = got
        if self._polls % PROBE_EVERY == 0:
            for s in self._servos:
                if (
                    not s.responding
                    and self._transact(s, partial(self._ph.ping, self._port, s.servo_id), retries=0) is not None
                ):
                    s.responding, s.fail_streak = True, 0
        new_faults: list[ServoFault] = []
        for s in self._servos:
            if not s.responding:
                continue
            answer = answers.get(s.servo_id)
            if answer is None:
                s.fail_streak += 1
                if s.fail_streak >= self._silent_after:
                    s.responding = False
                    if s.fault is None:
                        s.fault = ServoSilent(
                            s.servo_id,
                            f"no answer in {s.fail_streak} polls "
                            f"({s.counts.timeouts} timeouts, {s.counts.corrupt} corrupt so far)",
                        )
                        new_faults.append(s.fault)
                continue
            data, error = answer
            s.fail_streak = 0
            s.last = xm430.StateBlock.decode(data)
            if error & ERRBIT_ALERT:
                block = self._read(s, xm430.ADDR_TORQUE_ENABLE, 7)
                if block is not None:
                    s.torque_enabled, s.hardware_error = bool(block[0]), block[6]
            else:
                s.hardware_error = 0
            if s.hardware_error and not (isinstance(s.fault, ServoHardwareError) and s.fault.bits == s.hardware_error):
                s.fault = self._hardware_fault(s)
                new_faults.append(s.fault)
            if s.goal_ticks is not None and s.last.goal_ticks != s.goal_ticks:
                s.counts.resends += 1
                if self._write(s, xm430.ADDR_GOAL_POSITION, 4, s.goal_ticks) is None and s.refused and s.fault is None:
                    s.fault = ServoFault(s.servo_id, f"goal {s.goal_ticks} ticks refused (status error {s.refused})")
                    new_faults.append(s.fault)
        return new_faults

    def _sync_read(self, members: list[_Servo]) -> dict[int, tuple[Any, int]]:
        """One sync read of the state block; the answers that came back whole, by id."""
        reader = GroupSyncRead(self._port, self._ph, *xm430.STATE_BLOCK)
        for s in members:
            reader.addParam(s.servo_id)
        answers: dict[int, tuple[Any, int]] = {}
        if self._call(reader.txPacket) != COMM_SUCCESS:
            return answers
        for s in members:
            s.counts.packets += 1
            data, result, error = self._call3(partial(self._ph.readRx, self._port, s.servo_id, xm430.STATE_BLOCK[1]))
            if self._classify(s, result, error, data, xm430.STATE_BLOCK[1]) == _OK:
                answers[s.servo_id] = (data, error)
        return answers

    def _hardware_fault(self, s: _Servo) -> ServoHardwareError:
        return ServoHardwareError(
            s.servo_id,
            s.hardware_error,
            f"(arm {s.cal.arm}) hardware error {xm430.hardware_error_text(s.hardware_error)}"
            f"{'; torque is off' if not s.torque_enabled else ''}; reboot to clear",
        )

    def _poll_loop(self, period_s: float) -> None:
        next_s = time.monotonic()
        while not self._stop_polling.wait(max(0.0, next_s - time.monotonic())):
            try:
                self.poll()
            except Exception:  # keep polling: a bad cycle must not end the monitoring
                log.exception("arms poll failed")
            next_s += period_s
            now = time.monotonic()
            if next_s < now - period_s:  # fell behind: do not try to catch up
                next_s = now

    # --- holding -------------------------------------------------------------------------------
    def _hold_locked(self) -> tuple[float, ...]:
        held = []
        for s in self._servos:
            if s.responding:
                self._goal_to_present(s)
            ticks = s.goal_ticks if s.goal_ticks is not None else (s.last.position_ticks if s.last else None)
            held.append(s.cal.theta_rad(ticks) if ticks is not None else math.nan)
        return tuple(held)

    def _goal_to_present(self, s: _Servo) -> bool:
        """Set the goal to the present position (clamped to the travel); False if the servo is silent."""
        data = self._read(s, xm430.ADDR_PRESENT_POSITION, 4)
        if data is None:
            return False
        ticks = s.clamp_ticks(int.from_bytes(bytes(data), "little", signed=True))
        if self._write(s, xm430.ADDR_GOAL_POSITION, 4, ticks) is None:
            return False
        s.goal_ticks = ticks
        return True

    # --- state -------------------------------------------------------------------------------
    def _build_state(self) -> ArmsState:
        readings = []
        for s in self._servos:
            b = s.last
            pos = b.position_ticks if b else s.cal.zero_ticks
            goal = s.goal_ticks if s.goal_ticks is not None else (b.goal_ticks if b else pos)
            readings.append(
                ServoReading(
                    servo_id=s.servo_id,
                    arm=s.cal.arm,
                    responding=s.responding,
                    position_ticks=pos,
                    goal_ticks=goal,
                    theta_rad=s.cal.theta_rad(pos),
                    velocity_rad_s=s.cal.direction * (b.velocity_units if b else 0) * xm430.VELOCITY_UNIT_RAD_S,
                    current_a=(b.current_units if b else 0) * xm430.CURRENT_UNIT_A,
                    input_voltage_v=(b.voltage_units if b else 0) * xm430.VOLTAGE_UNIT_V,
                    temperature_c=float(b.temperature_c if b else 0),
                    moving=bool(b and b.moving),
                    hardware_error=s.hardware_error,
                    torque_enabled=s.torque_enabled,
                    comm=s.counts.copy(),
                )
            )
        return ArmsState(
            t_ns=time.time_ns(),
            theta_cmd_rad=tuple(s.cal.theta_rad(r.goal_ticks) for s, r in zip(self._servos, readings, strict=True)),
            theta_meas_rad=tuple(r.theta_rad for r in readings),
            moving=any(r.moving for r in readings),
            faulted=self.faulted,
            faults=self.faults,
            servos=tuple(readings),
        )

    def _record(self, state: ArmsState) -> None:
        if self._recorder is None:
            return
        self._recorder.write("/arms/state", state_message(state), log_time_ns=state.t_ns)
        now = time.monotonic()
        faults = tuple(str(f) for f in state.faults)
        if now - self._last_servos_record_s >= 1.0 / SERVOS_RECORD_HZ or faults != self._recorded_faults:
            self._last_servos_record_s, self._recorded_faults = now, faults
            self._recorder.write("/arms/servos", servos_message(state), log_time_ns=state.t_ns)

    def _report(self, fault: ServoFault) -> None:
        log.warning("%s", fault)
        if self._on_fault is not None:
            try:
                self._on_fault(fault)
            except Exception:
                log.exception("on_fault callback failed")

    # --- transactions ----------------------------------------------------------------------------
    @contextlib.contextmanager
    def _bus(self, e_stop: bool = False) -> Iterator[None]:
        """Hold the bus. The e-stop paths go ahead after the timeout even without the lock."""
        if self._closed:
            raise DeviceError(f"arms on {self.port_path} are closed")
        locked = self._lock.acquire(timeout=LOCK_TIMEOUT_S)
        if not locked and not e_stop:
            raise DeviceTimeout(f"arms bus {self.port_path} busy for {LOCK_TIMEOUT_S:g} s")
        try:
            yield
        finally:
            if locked:
                self._lock.release()

    def _servo(self, servo_id: int) -> _Servo:
        for s in self._servos:
            if s.servo_id == servo_id:
                return s
        ids = ", ".join(map(str, self.servo_ids))
        raise DeviceError(f"no servo {servo_id} in the arm set (ids {ids})", field="servo_id")

    def _call(self, fn: Callable[[], int]) -> int:
        """An SDK call returning a result code, with port and parsing failures as result codes."""
        return self._call3(lambda: (None, fn(), 0))[1]

    def _call3(self, fn: Callable[[], tuple[Any, int, int]]) -> tuple[Any, int, int]:
        """An SDK call returning (payload, result, error), with failures as result codes: the
        port failing is COMM_TX_FAIL; the SDK indexing past a short packet that garbage made
        look valid is COMM_RX_CORRUPT."""
        try:
            return fn()
        except (serial.SerialException, OSError):
            self._port.is_using = False
            return None, COMM_TX_FAIL, 0
        except (IndexError, TypeError, ValueError):
            self._port.is_using = False
            return None, COMM_RX_CORRUPT, 0

    def _classify(self, s: _Servo, result: int, error: int, data: Any = None, length: int | None = None) -> int:
        """Count the outcome of one transaction: usable, worth a retry, or refused by the servo."""
        whole = result == COMM_SUCCESS and (length is None or (data is not None and len(data) == length))
        if not whole:
            if result in (COMM_RX_CORRUPT, COMM_SUCCESS):  # bad CRC, short or damaged status packet
                s.counts.corrupt += 1
            else:  # no status packet (timeout), or the port failed
                s.counts.timeouts += 1
            return _RETRY
        low = error & ~ERRBIT_ALERT
        if low == ERRNUM_CRC:  # the servo received our packet damaged
            s.counts.corrupt += 1
            return _RETRY
        if low:
            s.counts.status_errors += 1
            s.refused = low
            return _REFUSED
        return _OK

    def _transact(
        self, s: _Servo, fn: Callable[[], tuple[Any, int, int]], retries: int | None = None, length: int | None = None
    ) -> tuple[Any, int] | None:
        """Run one SDK transaction with bounded retries: ``(payload, error byte)`` or None."""
        s.refused = 0
        tries = 1 + (self._retries if retries is None else max(0, retries))
        for attempt in range(tries):
            if attempt:
                s.counts.retries += 1
            s.counts.packets += 1
            self._port.is_using = False
            payload, result, error = self._call3(fn)
            outcome = self._classify(s, result, error, payload, length)
            if outcome == _OK:
                return payload, error
            if outcome == _REFUSED:
                break
        s.counts.failures += 1
        return None

    def _read(self, s: _Servo, address: int, length: int) -> list[int] | None:
        got = self._transact(s, lambda: self._ph.readTxRx(self._port, s.servo_id, address, length), length=length)
        return None if got is None else got[0]

    def _write(self, s: _Servo, address: int, size: int, value: int) -> int | None:
        data = list(value.to_bytes(size, "little", signed=value < 0))
        got = self._transact(s, lambda: _no_data(self._ph.writeTxRx(self._port, s.servo_id, address, size, data)))
        return None if got is None else got[1]


def _no_data(result: Any) -> tuple[Any, int, int]:
    """A ``(comm_result, error)`` answer of dynamixel-sdk as the ``(data, comm_result, error)`` of a read."""
    comm, error = result
    return None, int(comm), int(error)
