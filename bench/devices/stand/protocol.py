"""The thrust stand's line protocol: encode and parse, shared by the host driver and the sim.

Every line, either way, is ASCII ``<body>*<CC>\\n``: ``body`` is comma-separated fields, ``CC``
two hex digits of CRC-8/SMBUS (polynomial 0x07, init 0) over the bytes of ``body``. The full
specification, with the command table and the bandwidth budget, is ``docs/stand-protocol.md``.

Host -> stand: ``ID``, ``PING``, ``THR,<us>``, ``TARE``, ``STREAM,<hz>``, ``LIM,<name>,<value>``,
``WDT,<ms>``, ``ESTOP``, ``CLR``, ``STAT``, ``CAL,<channel>,<reference>``.
Stand -> host: ``OK,<CMD>[,...]``, ``ERR,<CMD>,<code>,<text>``, ``EV,<t_us>,<kind>[,...]``, and
the sample ``S,<seq>,<t_us>,<throttle_us>,<thrust_n>,<torque_n_m>,<voltage_v>,<current_a>,
<rpm>,<temp_c>,<flags hex>``.

Parsing never raises on bad input except :class:`LineError` (a ``ValueError``), which callers
count and skip.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from bench.devices.stand.base import Sample

PROTOCOL_VERSION = 1
#: longest line either side sends or accepts, bytes including the terminator
MAX_LINE_BYTES = 128
#: sample-rate bounds of ``STREAM`` (0 stops the stream): what the stand's 16 MHz AVR sends without a gap
MAX_STREAM_HZ = 500
#: the serial line's rate: 16 MHz / (8 (1 + 1)) with U2X divides it exactly (921600 would be 8.5 % off)
BAUD = 1_000_000

# flag bits of the sample line's last field
FLAG_RUNNING = 0x01  # ESC output above the minimum
FLAG_ESTOP = 0x02  # e-stop latched (send CLR)
FLAG_FAULT = 0x04  # a stand-side safety limit tripped and is latched
FLAG_WATCHDOG = 0x08  # the watchdog cut the motor and is latched
# freshness bits (samples only): the reading holds a new measurement since the previous sample;
# clear, it repeats the last one (the HX711s convert at 80 SPS, the tach counts edges, the NTC 10 Hz)
FLAG_LOAD_FRESH = 0x10  # thrust and torque (both load cells, converted together)
FLAG_RPM_FRESH = 0x20
FLAG_TEMP_FRESH = 0x40
FLAGS_FRESH = FLAG_LOAD_FRESH | FLAG_RPM_FRESH | FLAG_TEMP_FRESH

# error codes of ``ERR`` replies
ERR_CHECKSUM = 1
ERR_UNKNOWN = 2
ERR_ARGS = 3
ERR_RANGE = 4
ERR_BUSY = 5
ERR_LATCHED = 6
ERROR_TEXT = {
    ERR_CHECKSUM: "checksum",
    ERR_UNKNOWN: "unknown command",
    ERR_ARGS: "bad arguments",
    ERR_RANGE: "out of range",
    ERR_BUSY: "busy (motor running)",
    ERR_LATCHED: "latched (send CLR)",
}

#: stand-side limit names of ``LIM`` and ``EV,..,LIM`` -> the host's SafetyLimits field names
LIMIT_NAMES = {
    "CUR_MAX": "current_a_max",
    "VOLT_MIN": "voltage_v_min",
    "VOLT_MAX": "voltage_v_max",
    "THRUST_MAX": "thrust_n_max",
    "RPM_MAX": "rpm_max",
    "TEMP_MAX": "motor_temp_c_max",
    "THR_MAX": "throttle_us_max",
}

#: the stand's own hard range of each ``LIM`` (lower, upper, lower inclusive): the host's ceilings
#: (``LIMIT_RANGES``) widened by its 10 % margin; a value outside is refused (code 4). At boot each
#: limit sits at the end of its range that guards most (VOLT_MIN at its floor, the rest at the top).
STAND_LIMIT_RANGES: dict[str, tuple[float, float, bool]] = {
    "CUR_MAX": (0.0, 60.5, False),
    "VOLT_MIN": (13.5, 29.7, True),
    "VOLT_MAX": (13.5, 29.7, False),
    "THRUST_MAX": (0.0, 33.0, False),
    "RPM_MAX": (0.0, 44550.0, False),
    "TEMP_MAX": (0.0, 132.0, False),
    "THR_MAX": (1000.0, 2000.0, False),
}
STAND_LIMIT_BOOT = {name: (lo if name == "VOLT_MIN" else hi) for name, (lo, hi, _) in STAND_LIMIT_RANGES.items()}

#: ``CAL,<channel>,<reference>``: the channels and the largest reference of each (its unit)
CAL_CHANNELS = {"THRUST": 100.0, "TORQUE": 5.0, "VOLT": 60.0, "CUR": 100.0, "CUR_ZERO": 0.0}

COMMANDS = ("ID", "PING", "THR", "TARE", "STREAM", "LIM", "WDT", "ESTOP", "CLR", "STAT", "CAL")


class LineError(ValueError):
    """A line that is corrupt, partial or malformed (counted and skipped by its reader)."""


def _crc8_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x07) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


_CRC8 = _crc8_table()
_HEX = b"0123456789ABCDEFabcdef"


def crc8(data: bytes) -> int:
    """CRC-8/SMBUS (poly 0x07, init 0, no reflection, no xor-out) of ``data``."""
    crc = 0
    table = _CRC8
    for byte in data:
        crc = table[crc ^ byte]
    return crc


def frame(body: str) -> bytes:
    """``body`` with its checksum and terminator: ``body*CC\\n``."""
    raw = body.encode("ascii")
    return raw + b"*%02X\n" % crc8(raw)


def unframe(line: bytes) -> bytes:
    """The body of one line (without its ``\\n``), after checking the checksum; ``LineError`` if bad."""
    if line.endswith(b"\r"):
        line = line[:-1]
    n = len(line)
    if n < 4 or n >= MAX_LINE_BYTES or line[n - 3] != 0x2A:  # '*'
        raise LineError("no checksum")
    body, check = line[: n - 3], line[n - 2 :]
    if check[0] not in _HEX or check[1] not in _HEX:
        raise LineError("bad checksum digits")
    if int(check, 16) != crc8(body):
        raise LineError("checksum mismatch")
    if not body.isascii():
        raise LineError("not ASCII")
    return body


# --- samples -------------------------------------------------------------------------------
def encode_sample(s: Sample) -> bytes:
    """The ``S`` line of one sample (fixed decimals: thrust 1 mN, torque 0.1 mN m, V and A 1 m)."""
    return frame(
        f"S,{s.seq},{s.t_us},{s.throttle_us},{s.thrust_n:.3f},{s.torque_n_m:.4f},{s.voltage_v:.3f},"
        f"{s.current_a:.3f},{s.rpm},{s.motor_temp_c:.1f},{s.flags:02X}"
    )


def _finite(text: bytes) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise LineError("non-finite value")
    return value


def parse_sample_body(body: bytes) -> Sample:
    """A :class:`Sample` from the body of an ``S`` line; ``LineError`` if malformed."""
    parts = body.split(b",")
    if len(parts) != 11 or parts[0] != b"S":
        raise LineError("sample needs 11 fields")
    try:
        seq, t_us, throttle, rpm = int(parts[1]), int(parts[2]), int(parts[3]), int(parts[8])
        flags = int(parts[10], 16)
        if seq < 0 or t_us < 0 or throttle < 0 or rpm < 0 or not 0 <= flags <= 0xFF or seq >= 2**32:
            raise LineError("negative or oversized integer field")
        return Sample(
            seq,
            t_us,
            throttle,
            _finite(parts[4]),
            _finite(parts[5]),
            _finite(parts[6]),
            _finite(parts[7]),
            rpm,
            _finite(parts[9]),
            flags,
        )
    except ValueError as exc:  # int()/float() on junk; LineError is a ValueError too
        raise LineError(f"bad sample field ({exc})") from None


# --- everything else -------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Reply:
    """``OK,<cmd>,<fields...>`` (ok) or ``ERR,<cmd>,<code>,<text>`` (not ok)."""

    ok: bool
    command: str
    fields: tuple[str, ...] = ()
    code: int = 0

    @property
    def error_text(self) -> str:
        return ",".join(self.fields) or ERROR_TEXT.get(self.code, f"error {self.code}")


@dataclass(frozen=True, slots=True)
class Event:
    """``EV,<t_us>,<kind>,<fields...>``: something the stand did on its own (a trip, the watchdog)."""

    t_us: int
    kind: str
    fields: tuple[str, ...] = ()


@dataclass(frozen=True, slots=True)
class Command:
    """A host command as the stand parses it."""

    name: str
    args: tuple[str, ...] = ()


Message = Sample | Reply | Event


def parse_line(line: bytes) -> Message:
    """Parse one stand -> host line (without ``\\n``); ``LineError`` if it is not a valid line."""
    body = unframe(line)
    kind = body[:2]
    if kind == b"S,":
        return parse_sample_body(body)
    text = body.decode("ascii")
    parts = text.split(",")
    if parts[0] == "OK" and len(parts) >= 2 and parts[1]:
        return Reply(True, parts[1], tuple(parts[2:]))
    if parts[0] == "ERR" and len(parts) >= 3:
        try:
            code = int(parts[2])
        except ValueError:
            raise LineError("bad error code") from None
        return Reply(False, parts[1], tuple(parts[3:]), code)
    if parts[0] == "EV" and len(parts) >= 3 and parts[2]:
        try:
            t_us = int(parts[1])
        except ValueError:
            raise LineError("bad event time") from None
        if t_us < 0:
            raise LineError("negative event time")
        return Event(t_us, parts[2], tuple(parts[3:]))
    raise LineError(f"unknown line type {parts[0][:8]!r}")


def parse_command(line: bytes) -> Command:
    """Parse one host -> stand line (without ``\\n``); ``LineError`` if bad (checksum, syntax)."""
    body = unframe(line).decode("ascii")
    parts = body.split(",")
    if not parts[0]:
        raise LineError("empty command")
    return Command(parts[0], tuple(parts[1:]))


_INT = re.compile(rb"[+-]?[0-9]{1,9}")
_REAL = re.compile(rb"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?")


def parse_int_field(text: str) -> int:
    """A command's integer field, as strictly as the firmware reads it (``ValueError`` if not)."""
    if not _INT.fullmatch(text.encode("ascii")):
        raise ValueError(f"not an integer: {text[:16]!r}")
    return int(text)


def parse_real_field(text: str) -> float:
    """A command's decimal field (``[+-]d[.d][e[+-]d]``, finite), as the firmware reads it."""
    if not _REAL.fullmatch(text.encode("ascii")):
        raise ValueError(f"not a decimal number: {text[:16]!r}")
    value = float(text)
    if not math.isfinite(value):
        raise ValueError("not finite")
    return value


def printable(body: bytes) -> bool:
    """Whether a line's body is printable ASCII (§ Framing); the stand answers others ``ERR,?,1``."""
    return all(0x20 <= b <= 0x7E for b in body)


def encode_command(name: str, *args: object) -> bytes:
    """A host command line, e.g. ``encode_command("THR", 1500)`` -> ``b"THR,1500*CC\\n"``."""
    return frame(",".join([name, *(str(a) for a in args)]))


def encode_ok(command: str, *fields: object) -> bytes:
    return frame(",".join(["OK", command, *(str(f) for f in fields)]))


def encode_err(command: str, code: int, text: str | None = None) -> bytes:
    return frame(f"ERR,{command},{code},{text or ERROR_TEXT.get(code, '')}")


def encode_event(t_us: int, kind: str, *fields: object) -> bytes:
    return frame(",".join(["EV", str(t_us), kind, *(str(f) for f in fields)]))
