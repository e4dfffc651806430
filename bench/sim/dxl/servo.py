"""One simulated XM430-W350: its control table in memory, its motion, current and heat.

The servo moves toward its goal under the profile velocity and acceleration, advanced lazily to
the clock it is given; present current rises with acceleration and with the external load;
hardware errors latch until a reboot and, when their bit is in the Shutdown item (63), turn the
torque off, as on the real servo.
"""

from __future__ import annotations

import math
import struct
from itertools import pairwise

from bench.devices.arms.calibration import RAD_PER_TICK
from bench.sim.dxl.control_table import (
    AMPS_PER_CURRENT_UNIT,
    CONTROL_TABLE,
    INPUT_VOLTAGE,
    ITEM_AT,
    OVERHEATING,
    OVERLOAD,
    REV_PER_MIN2_PER_ACCEL_UNIT,
    RPM_PER_VELOCITY_UNIT,
    TABLE_SIZE,
    Item,
)
from bench.sim.dxl.protocol import ALERT_BIT, StatusError

# a simple motor model (XM430-W350 at 12 V: stall 4.1 N m at 2.3 A)
TORQUE_CONSTANT_NM_PER_A = 4.1 / 2.3
OUTPUT_INERTIA_KG_M2 = 0.01  # arm + reflected rotor inertia at the horn
IDLE_CURRENT_A = 0.06
OVERLOAD_TORQUE_NM = 0.9 * 4.1
OVERLOAD_AFTER_S = 0.2
AMBIENT_C = 25.0
THERMAL_RISE_C_PER_A2 = 15.0
THERMAL_TIME_CONSTANT_S = 60.0
_SUBSTEP_S = 0.001


_FORMAT = {(1, False): "B", (2, False): "H", (4, False): "I", (1, True): "b", (2, True): "h", (4, True): "i"}


class _Field:
    """One item's little-endian struct, address and range (what ``get`` and ``_set`` need, looked up once)."""

    __slots__ = ("address", "hi", "lo", "pack_into", "unpack_from")

    def __init__(self, item: Item) -> None:
        packer = struct.Struct("<" + _FORMAT[item.size, item.signed])
        bits = 8 * item.size
        self.address = item.address
        self.lo, self.hi = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if item.signed else (0, (1 << bits) - 1)
        self.unpack_from, self.pack_into = packer.unpack_from, packer.pack_into


_FIELDS = {name: _Field(item) for name, item in CONTROL_TABLE.items()}

#: the present-value block the servo rewrites on every advance: addresses 120-146, in address order
_PRESENT = (
    "realtime_tick",
    "moving",
    "moving_status",
    "present_pwm",
    "present_current",
    "present_velocity",
    "present_position",
    "velocity_trajectory",
    "position_trajectory",
    "present_input_voltage",
    "present_temperature",
)
_PRESENT_BLOCK = struct.Struct("<" + "".join(_FORMAT[CONTROL_TABLE[n].size, CONTROL_TABLE[n].signed] for n in _PRESENT))
_PRESENT_AT = CONTROL_TABLE[_PRESENT[0]].address
if any(CONTROL_TABLE[a].address + CONTROL_TABLE[a].size != CONTROL_TABLE[b].address for a, b in pairwise(_PRESENT)):
    raise RuntimeError("the present-value items are not contiguous: one pack cannot write them")
_PRESENT_RANGES = tuple((_FIELDS[n].lo, _FIELDS[n].hi) for n in _PRESENT)


def _ticks_per_s(velocity_units: int) -> float:
    return velocity_units * RPM_PER_VELOCITY_UNIT * 4096.0 / 60.0


class SimServo:
    """One XM430: its control table and its motion, advanced lazily to the wall clock."""

    def __init__(self, servo_id: int, position_ticks: float, now_s: float) -> None:
        self.mem = bytearray(TABLE_SIZE)
        self._defaults(eeprom=True)
        self._set("id", servo_id)
        self.pos_ticks = float(position_ticks)
        self.vel_ticks_s = 0.0
        self.accel_ticks_s2 = 0.0
        self.current_a = 0.0
        self.temperature_c = AMBIENT_C
        self.load_nm = 0.0
        self.input_voltage_v = 12.0
        self._overload_s = 0.0
        self._t = now_s
        self.boot_until_s = 0.0
        self.silent = False
        self.goal_history: list[int] = []
        self._defaults(eeprom=False)
        self._refresh(now_s)

    # --- the control table --------------------------------------------------------------
    def get(self, name: str) -> int:
        """Current value of item ``name``."""
        field = _FIELDS[name]
        value: int = field.unpack_from(self.mem, field.address)[0]
        return value

    def _set(self, name: str, value: int) -> None:
        """Write item ``name``, saturated to what its bytes can hold."""
        field = _FIELDS[name]
        field.pack_into(self.mem, field.address, max(field.lo, min(field.hi, value)))

    def _defaults(self, eeprom: bool) -> None:
        for name, item in CONTROL_TABLE.items():
            if item.eeprom == eeprom and name != "id":
                self._set(name, item.default)
        if not eeprom:
            self._set("goal_position", round(getattr(self, "pos_ticks", 0.0)))

    @property
    def servo_id(self) -> int:
        return self.mem[7]

    @property
    def hardware_error(self) -> int:
        return self.mem[70]

    def status_error(self) -> int:
        """The alert bit of a status packet."""
        return ALERT_BIT if self.mem[70] else 0

    def read(self, address: int, length: int, now_s: float) -> tuple[int, bytes]:
        """``(error, data)`` of a read of ``length`` bytes at ``address``."""
        if length < 1 or address < 0 or address + length > TABLE_SIZE:
            return StatusError.ACCESS, b""
        self.advance(now_s)
        return StatusError.NONE, bytes(self.mem[address : address + length])

    def write(self, address: int, data: bytes, now_s: float) -> int:
        """Write ``data`` at ``address`` as the servo would; returns the status error (0 = done)."""
        if not data or address < 0 or address + len(data) > TABLE_SIZE:
            return StatusError.ACCESS
        self.advance(now_s)
        touched: dict[str, Item] = {}
        for a in range(address, address + len(data)):
            entry = ITEM_AT[a]
            if entry is None or not entry[1].writable:
                return StatusError.ACCESS
            if entry[1].eeprom and self.mem[64]:
                return StatusError.ACCESS  # EEPROM is locked while the torque is on
            touched[entry[0]] = entry[1]
        new = bytearray(self.mem)
        new[address : address + len(data)] = data
        for name, item in touched.items():
            value = int.from_bytes(new[item.address : item.address + item.size], "little", signed=item.signed)
            if name == "goal_position":
                if not self.get("min_position_limit") <= value <= self.get("max_position_limit"):
                    return StatusError.DATA_LIMIT
            elif name == "operating_mode":
                if value not in (0, 1, 3, 4, 5, 16):
                    return StatusError.DATA_RANGE
            elif not item.lo <= value <= item.hi:
                return StatusError.DATA_RANGE
        self.mem[:] = new
        if "goal_position" in touched:
            self.goal_history.append(self.get("goal_position"))
        if "torque_enable" in touched and self.mem[64]:
            self.mem[64] = 0 if self.mem[70] & self.mem[63] else 1  # a shutdown error keeps it off
        return StatusError.NONE

    def reboot(self, now_s: float, boot_time_s: float) -> None:
        """Restart: errors cleared, RAM to defaults (torque off, goal = present), busy ``boot_time_s``."""
        self.advance(now_s)
        self.mem[70] = 0
        self._overload_s = 0.0
        self.vel_ticks_s = self.accel_ticks_s2 = 0.0
        self._defaults(eeprom=False)
        self.boot_until_s = now_s + boot_time_s
        self._refresh(now_s)

    # --- motion, current, heat -----------------------------------------------------------
    def advance(self, now_s: float) -> None:
        """Move the simulated servo on to ``now_s`` (wall clock, s)."""
        dt = now_s - self._t
        if dt <= 0:
            return
        self._t = now_s
        torque_on = self.mem[64] == 1 and self.get("operating_mode") == 3
        goal = float(self.get("goal_position"))
        if torque_on and (self.vel_ticks_s != 0.0 or goal != self.pos_ticks):
            self._move(goal, dt)
        else:  # holding, or free (a free arm stays put: no gravity about body z)
            self.vel_ticks_s = self.accel_ticks_s2 = 0.0
        self._electrical(dt, torque_on)
        self._refresh(now_s)

    def _move(self, goal: float, dt: float) -> None:
        profile_v = self.get("profile_velocity") or self.get("velocity_limit")
        vmax = _ticks_per_s(profile_v)
        accel_units = self.get("profile_acceleration")
        amax = accel_units * REV_PER_MIN2_PER_ACCEL_UNIT * 4096.0 / 3600.0 if accel_units else math.inf
        steps = min(5000, max(1, math.ceil(dt / _SUBSTEP_S)))
        h = dt / steps
        v0 = self.vel_ticks_s
        for _ in range(steps):
            e = goal - self.pos_ticks
            if e == 0.0 and self.vel_ticks_s == 0.0:
                break
            brake = math.sqrt(2.0 * amax * abs(e)) if math.isfinite(amax) else math.inf
            v_des = math.copysign(min(vmax, brake), e)
            dv = v_des - self.vel_ticks_s
            if math.isfinite(amax):
                dv = max(-amax * h, min(amax * h, dv))
            self.vel_ticks_s += dv
            step = self.vel_ticks_s * h
            if abs(step) >= abs(e) and step * e >= 0:
                self.pos_ticks, self.vel_ticks_s = goal, 0.0
            else:
                self.pos_ticks += step
        self.accel_ticks_s2 = (self.vel_ticks_s - v0) / dt

    def _electrical(self, dt: float, torque_on: bool) -> None:
        if torque_on:
            torque_nm = OUTPUT_INERTIA_KG_M2 * self.accel_ticks_s2 * RAD_PER_TICK + self.load_nm
            limit_a = self.get("current_limit") * AMPS_PER_CURRENT_UNIT
            self.current_a = max(
                -limit_a, min(limit_a, math.copysign(IDLE_CURRENT_A, torque_nm) + torque_nm / TORQUE_CONSTANT_NM_PER_A)
            )
            self._overload_s = self._overload_s + dt if abs(self.load_nm) > OVERLOAD_TORQUE_NM else 0.0
            if self._overload_s >= OVERLOAD_AFTER_S:
                self.raise_error(OVERLOAD)
        else:
            self.current_a = 0.0
            self._overload_s = 0.0
        hot = AMBIENT_C + THERMAL_RISE_C_PER_A2 * self.current_a**2
        self.temperature_c += (hot - self.temperature_c) * (1.0 - math.exp(-dt / THERMAL_TIME_CONSTANT_S))
        if self.temperature_c > self.get("temperature_limit"):
            self.raise_error(OVERHEATING)
        v_units = round(self.input_voltage_v * 10)
        if not self.get("min_voltage_limit") <= v_units <= self.get("max_voltage_limit"):
            self.raise_error(INPUT_VOLTAGE)

    def raise_error(self, bits: int) -> None:
        """Latch hardware-error ``bits``; a bit in the Shutdown item turns the torque off."""
        self.mem[70] |= bits
        if self.mem[70] & self.mem[63]:
            self.mem[64] = 0

    def _refresh(self, now_s: float) -> None:
        """Write the present-value items (addresses 120-146, one pack) from the model state."""
        vel_units = round(self.vel_ticks_s * 60.0 / 4096.0 / RPM_PER_VELOCITY_UNIT)
        position = round(self.pos_ticks)
        in_position = abs(self.get("goal_position") - self.pos_ticks) <= 1.0
        moving = self.vel_ticks_s != 0.0 or (self.mem[64] == 1 and not in_position)
        values = (  # in _PRESENT's order
            int(now_s * 1000) % 32768,
            1 if moving else 0,
            (1 if in_position else 0) | (2 if moving else 0) | 0x30,
            round(885 * self.current_a / 2.3),
            round(self.current_a / AMPS_PER_CURRENT_UNIT),
            vel_units,
            position,
            vel_units,
            position,
            round(self.input_voltage_v * 10),
            round(self.temperature_c),
        )
        try:
            _PRESENT_BLOCK.pack_into(self.mem, _PRESENT_AT, *values)
        except struct.error:  # a value beyond its item's bytes: saturated, as _set does
            saturated = (max(lo, min(hi, v)) for v, (lo, hi) in zip(values, _PRESENT_RANGES, strict=True))
            _PRESENT_BLOCK.pack_into(self.mem, _PRESENT_AT, *saturated)
