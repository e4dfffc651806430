"""The simulated stand's firmware: its state, the safety it enforces, and the commands it answers.

:class:`Firmware` holds the ESC output, the stream rate, the watchdog, the stand-side limits and
the latches (e-stop, fault, watchdog: each cuts the motor, ``CLR`` clears them). Every command of
``docs/stand-protocol.md`` is answered by :meth:`Firmware.execute`; :meth:`Firmware.supervise`
runs the watchdog and the limits on each sample.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from bench.devices.stand import protocol as p
from bench.devices.stand.base import THROTTLE_MIN_US
from bench.sim.stand.physics import StandPhysics

#: the reading each stand-side limit watches
LIMIT_READING = {
    "CUR_MAX": "current_a",
    "VOLT_MIN": "voltage_v",
    "VOLT_MAX": "voltage_v",
    "THRUST_MAX": "thrust_n",
    "RPM_MAX": "rpm",
    "TEMP_MAX": "motor_temp_c",
}


@dataclass
class Firmware:
    """The stand's firmware state (``serial`` is what ``ID`` reports)."""

    serial: str = "SIM-0"
    throttle_us: int = THROTTLE_MIN_US
    rate_hz: int = 0
    seq: int = 0
    watchdog_s: float = 1.0
    last_command_s: float = 0.0
    estop: bool = False
    fault: bool = False
    watchdog: bool = False
    #: at boot every limit at its guarding end of the stand's hard range (§ Host -> stand commands)
    limits: dict[str, float] = field(default_factory=lambda: dict(p.STAND_LIMIT_BOOT))
    #: CAL's corrections per channel: reading = (measured - offset) * gain (the board keeps them in EEPROM)
    cal_gain: dict[str, float] = field(default_factory=lambda: {"THRUST": 1.0, "TORQUE": 1.0, "VOLT": 1.0, "CUR": 1.0})
    cal_cur_offset_a: float = 0.0
    #: stand time at which each ESTOP command arrived
    estop_times_s: list[float] = field(default_factory=list)

    @property
    def latched(self) -> bool:
        return self.estop or self.fault or self.watchdog

    @property
    def flags(self) -> int:
        return (
            (p.FLAG_RUNNING if self.throttle_us > THROTTLE_MIN_US else 0)
            | (p.FLAG_ESTOP if self.estop else 0)
            | (p.FLAG_FAULT if self.fault else 0)
            | (p.FLAG_WATCHDOG if self.watchdog else 0)
        )

    def calibrated(self, v: Mapping[str, float]) -> dict[str, float]:
        """The readings ``v`` with the CAL corrections applied."""
        g = self.cal_gain
        out = dict(v)
        out["thrust_n"] = v["thrust_n"] * g["THRUST"]
        out["torque_n_m"] = v["torque_n_m"] * g["TORQUE"]
        out["voltage_v"] = v["voltage_v"] * g["VOLT"]
        out["current_a"] = (v["current_a"] - self.cal_cur_offset_a) * g["CUR"]
        return out

    def calibrate(self, channel: str, ref: float, physics: StandPhysics) -> bytes:
        """``CAL,<channel>,<reference>``: the correction that makes the reading now equal ``ref``."""
        if channel not in p.CAL_CHANNELS:
            return p.encode_err("CAL", p.ERR_ARGS)
        now = self.calibrated(physics.read(self.throttle_us))
        reading = {"THRUST": "thrust_n", "TORQUE": "torque_n_m", "VOLT": "voltage_v", "CUR": "current_a"}
        if channel in ("THRUST", "TORQUE") and (self.throttle_us > THROTTLE_MIN_US or physics.thrust_n > 0.05):
            return p.encode_err("CAL", p.ERR_BUSY)
        if channel == "CUR_ZERO":
            if ref != 0.0:
                return p.encode_err("CAL", p.ERR_RANGE)
            if self.throttle_us > THROTTLE_MIN_US:
                return p.encode_err("CAL", p.ERR_BUSY)
            self.cal_cur_offset_a += now["current_a"] / self.cal_gain["CUR"]
            return p.encode_ok("CAL", channel, f"{self.cal_cur_offset_a:.6e}")
        value = now[reading[channel]]
        least = {"THRUST": 0.1, "TORQUE": 0.002, "VOLT": 1.0, "CUR": 0.1}[channel]
        if not 0.0 < ref <= p.CAL_CHANNELS[channel] or abs(value) < least:
            return p.encode_err("CAL", p.ERR_RANGE)  # no reference, or nothing to measure it on
        self.cal_gain[channel] *= ref / value
        return p.encode_ok("CAL", channel, f"{self.cal_gain[channel]:.6e}")

    def cut(self) -> None:
        """ESC output to the minimum (motor off)."""
        self.throttle_us = THROTTLE_MIN_US

    def limit_tripped(self, v: Mapping[str, float]) -> str | None:
        """The first stand-side limit the readings ``v`` exceed, or None."""
        lim = self.limits
        checks = (
            ("CUR_MAX", v["current_a"] > lim["CUR_MAX"]),
            ("VOLT_MIN", v["voltage_v"] < lim["VOLT_MIN"]),
            ("VOLT_MAX", v["voltage_v"] > lim["VOLT_MAX"]),
            ("THRUST_MAX", v["thrust_n"] > lim["THRUST_MAX"]),
            ("RPM_MAX", v["rpm"] > lim["RPM_MAX"]),
            ("TEMP_MAX", v["motor_temp_c"] > lim["TEMP_MAX"]),
        )
        return next((name for name, bad in checks if bad), None)

    def supervise(self, t_s: float, values: Mapping[str, float]) -> list[tuple[str, tuple[object, ...]]]:
        """Watchdog and limits at stand time ``t_s``: cut and latch; the events to send (kind, fields)."""
        events: list[tuple[str, tuple[object, ...]]] = []
        if self.throttle_us > THROTTLE_MIN_US and t_s - self.last_command_s > self.watchdog_s:
            self.cut()
            self.watchdog = True
            events.append(("WDT", (round(self.watchdog_s * 1000),)))
        tripped = self.limit_tripped(values)
        if tripped is not None and self.throttle_us > THROTTLE_MIN_US:
            self.cut()
            self.fault = True
            events.append(("LIM", (tripped, f"{values[LIMIT_READING[tripped]]:.3f}")))
        return events

    def execute(self, cmd: p.Command, physics: StandPhysics) -> bytes:
        """The reply line to ``cmd`` (it also feeds the watchdog)."""
        self.last_command_s = physics.t_s
        name, args = cmd.name, cmd.args
        try:
            if name == "PING" and not args:
                return p.encode_ok("PING")
            if name == "ID" and not args:
                return p.encode_ok("ID", "BenchSim", "TS-20N", self.serial, "1.0.0", p.PROTOCOL_VERSION)
            if name == "STAT" and not args:
                return p.encode_ok(
                    "STAT", f"{self.flags:02X}", self.throttle_us, self.rate_hz, round(self.watchdog_s * 1000)
                )
            if name == "ESTOP" and not args:
                self.cut()
                self.estop = True
                self.estop_times_s.append(physics.t_s)
                return p.encode_ok("ESTOP")
            if name == "CLR" and not args:
                self.estop = self.fault = self.watchdog = False
                return p.encode_ok("CLR")
            if name == "THR" and len(args) == 1:
                value = p.parse_int_field(args[0])
                if self.latched and value != THROTTLE_MIN_US:
                    return p.encode_err("THR", p.ERR_LATCHED)
                if not THROTTLE_MIN_US <= value <= self.limits["THR_MAX"]:
                    return p.encode_err("THR", p.ERR_RANGE)
                self.throttle_us = value
                return p.encode_ok("THR", value)
            if name == "TARE" and not args:
                if self.throttle_us > THROTTLE_MIN_US or physics.thrust_n > 0.05:
                    return p.encode_err("TARE", p.ERR_BUSY)
                thrust_off, torque_off = physics.tare()
                return p.encode_ok("TARE", f"{thrust_off:.4f}", f"{torque_off:.5f}")
            if name == "STREAM" and len(args) == 1:
                rate = p.parse_int_field(args[0])
                if not 0 <= rate <= p.MAX_STREAM_HZ:
                    return p.encode_err("STREAM", p.ERR_RANGE)
                if rate == 0:
                    self.cut()
                self.rate_hz = rate
                return p.encode_ok("STREAM", rate)
            if name == "WDT" and len(args) == 1:
                ms = p.parse_int_field(args[0])
                if not 50 <= ms <= 10000:
                    return p.encode_err("WDT", p.ERR_RANGE)
                self.watchdog_s = ms / 1000.0
                return p.encode_ok("WDT", ms)
            if name == "LIM" and len(args) == 2:
                if args[0] not in self.limits:
                    return p.encode_err("LIM", p.ERR_ARGS)
                limit = p.parse_real_field(args[1])
                lo, hi, lo_inclusive = p.STAND_LIMIT_RANGES[args[0]]
                if not ((limit >= lo) if lo_inclusive else (limit > lo)) or limit > hi:
                    return p.encode_err("LIM", p.ERR_RANGE)
                self.limits[args[0]] = limit
                return p.encode_ok("LIM", args[0], args[1])
            if name == "CAL" and len(args) == 2:
                return self.calibrate(args[0], p.parse_real_field(args[1]), physics)
        except ValueError:
            return p.encode_err(name, p.ERR_ARGS)
        if name in p.COMMANDS:
            return p.encode_err(name, p.ERR_ARGS)
        return p.encode_err(name[:16], p.ERR_UNKNOWN)
