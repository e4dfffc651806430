"""A simulated Dynamixel bus: four XM430-W350 servos behind a pseudo-terminal.

::

    bus = start_dxl_bus()                  # or start_dxl_bus("/tmp/dxl") for a symlink to the pty
    arms = open_arms(f"serial://{bus.port_path}")   # the real driver, through dynamixel-sdk
    bus.present_theta_rad()                # what the vehicle sim's arms follow
    bus.inject_hardware_error(2, OVERLOAD) # fault injection
    bus.close()

A thread serves Protocol 2.0 (:mod:`~bench.sim.dxl.protocol`) on the pty master: ping (also
broadcast), read, write (also broadcast), sync read, sync write and reboot; any other instruction
gets a status packet with the instruction error. Each servo (:class:`~bench.sim.dxl.servo.SimServo`)
keeps an XM430 control table (the items in :data:`~bench.sim.dxl.control_table.CONTROL_TABLE`),
refuses EEPROM writes while its torque is on (access error), read-only writes (access error),
out-of-range values (data range error) and goals outside its position limits (data limit error),
as the real servo does. It moves toward its goal in wall-clock time; present current follows the
load set by :meth:`DxlBusSim.set_load_nm`. Hardware errors latch until a reboot and set the alert
bit (0x80) of every status packet. Garbage on the line never stops the bus: the parser resyncs on
the next header. Line faults (:class:`LineFaults`) drop instructions, corrupt or pad replies.

The arm angle of servo i is ``theta = direction * (ticks - zero_ticks) * 2 pi / 4096``, with
the mounting of ``calibrations/arms.toml`` (or the calibration passed in).
"""

from __future__ import annotations

import errno
import math
import os
import random
import select
import threading
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bench.devices.arms.calibration import ArmsCalibration, load_calibration
from bench.sim.dxl.control_table import OVERLOAD
from bench.sim.dxl.protocol import BROADCAST_ID, Instruction, Packet, PacketParser, StatusError, encode_status
from bench.sim.dxl.servo import SimServo
from bench.sim.pty_link import PtyLink


@dataclass
class LineFaults:
    """Faults on the line, each a probability per packet."""

    #: an instruction packet is lost (not executed, no reply)
    drop: float = 0.0
    #: a status packet goes out with a bad CRC
    corrupt: float = 0.0
    #: a status packet is preceded by 1..16 random bytes
    garbage: float = 0.0


@dataclass
class BusStats:
    """What the simulated bus has seen and done."""

    instructions: int = 0
    replies: int = 0
    dropped: int = 0
    corrupted: int = 0
    garbage_bursts: int = 0
    unanswered_writes: int = 0  # reply bytes lost because nobody reads the pty


class DxlBusSim:
    """The simulated bus; make it with :func:`start_dxl_bus`. Thread-safe."""

    def __init__(
        self,
        calibration: ArmsCalibration,
        initial_theta_rad: Sequence[float],
        link_path: str | Path | None = None,
        seed: int | None = None,
        boot_time_s: float = 0.1,
    ) -> None:
        if len(initial_theta_rad) != 4:
            raise ValueError("initial_theta_rad needs four angles")
        self.calibration = calibration
        self.boot_time_s = boot_time_s
        self.faults = LineFaults()
        self.stats = BusStats()
        self.parser = PacketParser()
        self._rng = random.Random(seed)
        self._lock = threading.RLock()
        now = time.monotonic()
        self._servos = {
            cal.servo_id: SimServo(cal.servo_id, cal.ticks_exact(theta), now)
            for cal, theta in zip(calibration.arms, initial_theta_rad, strict=True)
        }
        self._pty = PtyLink(link_path)
        self._master = self._pty.master
        self.port_path, self.link_path = self._pty.port_path, self._pty.link_path
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name="dxl-bus-sim", daemon=True)
        self._thread.start()

    # --- what the vehicle sim and the tests look at ----------------------------------------
    def present_theta_rad(self) -> np.ndarray:
        """Arm angles (rad) of arms 1..4 now, from the servos' positions (NaN for a missing id)."""
        now = time.monotonic()
        out = np.full(4, np.nan)
        with self._lock:
            for i, cal in enumerate(self.calibration.arms):
                servo = self._by_id(cal.servo_id)
                if servo is not None:
                    servo.advance(now)
                    out[i] = cal.theta_rad(servo.pos_ticks)
        return out

    def register(self, servo_id: int, name: str) -> int:
        """The value of control-table item ``name`` of servo ``servo_id`` now."""
        with self._lock:
            servo = self._servo(servo_id)
            servo.advance(time.monotonic())
            return servo.get(name)

    def goal_history(self, servo_id: int) -> list[int]:
        """Every Goal Position value servo ``servo_id`` has accepted, oldest first."""
        with self._lock:
            return list(self._servo(servo_id).goal_history)

    @property
    def serving(self) -> bool:
        """The bus thread is running (garbage on the line must never stop it)."""
        return self._thread.is_alive()

    # --- the world -------------------------------------------------------------------------
    def set_load_nm(self, servo_id: int, torque_nm: float) -> None:
        """External torque on the horn (N m): the present current follows it; a sustained
        torque above 90 % of stall latches the overload error."""
        with self._lock:
            servo = self._servo(servo_id)
            servo.advance(time.monotonic())
            servo.load_nm = float(torque_nm)

    def set_input_voltage_v(self, volts: float) -> None:
        """Supply voltage of every servo (V); outside the voltage limits latches bit 0."""
        with self._lock:
            now = time.monotonic()
            for servo in self._servos.values():
                servo.advance(now)
                servo.input_voltage_v = float(volts)

    # --- fault injection -------------------------------------------------------------------
    def set_line_faults(self, drop: float = 0.0, corrupt: float = 0.0, garbage: float = 0.0) -> None:
        """Probabilities per packet of a lost instruction, a bad-CRC reply, garbage before a reply."""
        for name, p in (("drop", drop), ("corrupt", corrupt), ("garbage", garbage)):
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"{name} probability must be in [0, 1], got {p}")
        with self._lock:
            self.faults = LineFaults(drop, corrupt, garbage)

    def inject_hardware_error(self, servo_id: int, bits: int = OVERLOAD) -> None:
        """Latch hardware-error ``bits`` (address 70) on a servo, as if it had tripped."""
        with self._lock:
            servo = self._servo(servo_id)
            servo.advance(time.monotonic())
            servo.raise_error(bits)

    def set_silent(self, servo_id: int, silent: bool = True) -> None:
        """A servo that hears and answers nothing (a broken cable), or back again."""
        with self._lock:
            self._servo(servo_id).silent = silent

    def inject_garbage(self, data: bytes | None = None, n: int = 32) -> None:
        """Write ``data`` (or ``n`` random bytes) onto the line toward the driver, now."""
        with self._lock:
            self._send(data if data is not None else self._rng.randbytes(n))

    # --- life cycle ------------------------------------------------------------------------
    def close(self) -> None:
        """Stop serving, close the pty and remove the symlink; idempotent."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._pty.close()

    def __enter__(self) -> DxlBusSim:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- internals -------------------------------------------------------------------------
    def _servo(self, servo_id: int) -> SimServo:
        servo = self._by_id(servo_id)
        if servo is None:
            raise KeyError(f"no servo with id {servo_id} on the simulated bus")
        return servo

    def _by_id(self, servo_id: int) -> SimServo | None:
        for servo in self._servos.values():
            if servo.servo_id == servo_id:
                return servo
        return None

    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self._master], [], [], 0.01)
            except (OSError, ValueError):
                return
            if ready:
                try:
                    data = os.read(self._master, 4096)
                except BlockingIOError:
                    continue
                except OSError:
                    return  # the pty went away
                packets = self.parser.feed(data)
            else:
                packets = self.parser.expire() if self.parser.pending else []
            if packets:
                with self._lock:
                    out = b"".join(self._handle(p, time.monotonic()) for p in packets)
                    self._send(out)

    def _send(self, data: bytes) -> None:
        if not data:
            return
        try:
            os.write(self._master, data)
        except BlockingIOError:
            self.stats.unanswered_writes += 1
        except OSError as exc:
            if exc.errno not in (errno.EIO, errno.EBADF):
                raise

    def _alive(self, now_s: float) -> list[SimServo]:
        return sorted(
            (s for s in self._servos.values() if not s.silent and now_s >= s.boot_until_s), key=lambda s: s.servo_id
        )

    def _handle(self, pkt: Packet, now_s: float) -> bytes:
        """Every status packet the servos send in answer to ``pkt``."""
        self.stats.instructions += 1
        if self.faults.drop and self._rng.random() < self.faults.drop:
            self.stats.dropped += 1
            return b""
        alive = self._alive(now_s)
        if pkt.servo_id == BROADCAST_ID:
            return self._broadcast(pkt, alive, now_s)
        servo = next((s for s in alive if s.servo_id == pkt.servo_id), None)
        if servo is None:
            return b""
        if not pkt.crc_ok:
            return self._reply(servo, StatusError.CRC)
        inst, params = pkt.instruction, pkt.params
        level = servo.mem[68]  # status return level: 0 ping only, 1 ping + read, 2 all
        if inst == Instruction.PING:
            return self._reply(servo, 0, self._ping_params(servo))
        if inst == Instruction.READ:
            if len(params) != 4:
                return self._reply(servo, StatusError.DATA_LENGTH) if level >= 1 else b""
            error, data = servo.read(params[0] | params[1] << 8, params[2] | params[3] << 8, now_s)
            return self._reply(servo, error, data) if level >= 1 else b""
        if inst == Instruction.WRITE:
            if len(params) < 3:
                error = StatusError.DATA_LENGTH
            else:
                error = servo.write(params[0] | params[1] << 8, params[2:], now_s)
            return self._reply(servo, error) if level >= 2 else b""
        if inst == Instruction.REBOOT:
            reply = self._reply(servo, 0) if level >= 2 else b""
            servo.reboot(now_s, self.boot_time_s)
            return reply
        return self._reply(servo, StatusError.INSTRUCTION)

    def _broadcast(self, pkt: Packet, alive: list[SimServo], now_s: float) -> bytes:
        if not pkt.crc_ok:
            return b""
        inst, params = pkt.instruction, pkt.params
        if inst == Instruction.PING:
            return b"".join(self._reply(s, 0, self._ping_params(s)) for s in alive)
        if inst == Instruction.WRITE and len(params) >= 3:
            for s in alive:
                s.write(params[0] | params[1] << 8, params[2:], now_s)
        elif inst == Instruction.SYNC_WRITE and len(params) >= 4:
            address, length = params[0] | params[1] << 8, params[2] | params[3] << 8
            block = params[4:]
            if length and len(block) % (1 + length) == 0:
                by_id = {s.servo_id: s for s in alive}
                for k in range(0, len(block), 1 + length):
                    target = by_id.get(block[k])
                    if target is not None:
                        target.write(address, block[k + 1 : k + 1 + length], now_s)
        elif inst == Instruction.SYNC_READ and len(params) >= 5:
            address, length = params[0] | params[1] << 8, params[2] | params[3] << 8
            by_id = {s.servo_id: s for s in alive}
            out = []
            for servo_id in params[4:]:
                servo = by_id.get(servo_id)
                if servo is not None and servo.mem[68] >= 1:
                    error, data = servo.read(address, length, now_s)
                    out.append(self._reply(servo, error, data))
            return b"".join(out)
        elif inst == Instruction.REBOOT:
            for s in alive:
                s.reboot(now_s, self.boot_time_s)
        return b""

    @staticmethod
    def _ping_params(servo: SimServo) -> bytes:
        return servo.get("model_number").to_bytes(2, "little") + bytes([servo.get("firmware_version")])

    def _reply(self, servo: SimServo, error: int, params: bytes = b"") -> bytes:
        packet = encode_status(servo.servo_id, int(error) | servo.status_error(), params)
        self.stats.replies += 1
        if self.faults.corrupt and self._rng.random() < self.faults.corrupt:
            self.stats.corrupted += 1
            packet = packet[:-1] + bytes([packet[-1] ^ 0xA5])
        if self.faults.garbage and self._rng.random() < self.faults.garbage:
            self.stats.garbage_bursts += 1
            packet = self._rng.randbytes(self._rng.randint(1, 16)) + packet
        return packet


def start_dxl_bus(
    link_path: str | Path | None = None,
    *,
    calibration: ArmsCalibration | None = None,
    initial_theta_rad: Iterable[float] | None = None,
    seed: int | None = None,
    boot_time_s: float = 0.1,
) -> DxlBusSim:
    """Start a simulated bus of four XM430s (IDs from the calibration) on a new pty.

    :param link_path: also make this path a symlink to the pty (removed on close), so any
        Dynamixel tool can open it.
    :param calibration: how the servos are mounted on the arms (default the project folder's
        ``calibrations/arms.toml``, else the reference mounting: :func:`load_calibration`).
    :param initial_theta_rad: arm angles at power-on (default 45 deg each, the X configuration).
    :param seed: seed of the fault-injection random numbers.
    :param boot_time_s: how long a servo stays silent after a reboot.
    """
    cal = calibration if calibration is not None else load_calibration()
    theta = list(initial_theta_rad) if initial_theta_rad is not None else [math.pi / 4] * 4
    return DxlBusSim(cal, theta, link_path=link_path, seed=seed, boot_time_s=boot_time_s)
