"""What every thrust-stand backend offers: the :class:`Stand` protocol and its value types.

Backends: :mod:`bench.devices.stand.hw` (pyserial; also reaches the simulated stand on a pty)
and :mod:`bench.devices.stand.replay` (a recording). Pick one with
:func:`bench.devices.stand.open_stand`.

Time on a stand is the stand's own clock (``Sample.t_us``), never the host's wall clock: the
slew limit, settle times and averaging windows all run on sample timestamps, so a simulated
stand may run faster than real time and a replay gives the same result as the live run.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from types import TracebackType
from typing import Protocol, runtime_checkable

from bench.checks import check_number
from bench.errors import SpecError

#: ESC signal bounds, microseconds (1000 = motor stopped)
THROTTLE_MIN_US = 1000
THROTTLE_MAX_US = 2000


@dataclass(frozen=True, slots=True)
class Sample:
    """One stand reading, already tared by the stand (load cells) — SI units."""

    seq: int  # the stand's sample counter (uint32, wraps)
    t_us: int  # the stand's clock, microseconds since it booted
    throttle_us: int  # ESC signal actually output
    thrust_n: float
    torque_n_m: float
    voltage_v: float
    current_a: float
    rpm: int
    motor_temp_c: float
    flags: int  # FLAG_* bits of bench.devices.stand.protocol

    @property
    def t_s(self) -> float:
        """The stand's clock, seconds."""
        return self.t_us * 1e-6

    @property
    def load_fresh(self) -> bool:
        """The thrust and torque hold a new load-cell conversion (not the previous sample's)."""
        return bool(self.flags & 0x10)  # protocol.FLAG_LOAD_FRESH

    @property
    def electrical_power_w(self) -> float:
        """Electrical power into the ESC, V * I."""
        return self.voltage_v * self.current_a


@dataclass(frozen=True)
class StandInfo:
    """The stand's answer to ``ID``."""

    vendor: str
    model: str
    serial: str
    firmware: str
    protocol_version: int

    @property
    def stand_id(self) -> str:
        """A short name for records: ``vendor/model#serial``."""
        return f"{self.vendor}/{self.model}#{self.serial}"


@dataclass(frozen=True)
class TareResult:
    """The offsets the stand subtracts from now on (load cells)."""

    thrust_offset_n: float
    torque_offset_n_m: float


#: The hard range of every safety limit: a sweep spec (or any caller) may tighten a limit inside
#: it, never set it past the ceiling, so a typo (450 for 45) cannot silently disable a trip.
#: Each ceiling is the lower of the stand's and the motor's rating (docs/stand-protocol.md,
#: "Safety limits"), for the stand's 6S supply and the vehicle's T-Motor F90 1500KV on a 7-inch prop:
#:
#: * current_a_max <= 55 A: the stand's current sensor and the motor's peak (burst) current;
#: * voltage_v_max <= 27.0 V: 6S at 4.5 V a cell, above any LiPo/LiHV charge voltage (25.2/26.1 V);
#: * voltage_v_min >= 15.0 V: 6S at 2.5 V a cell, where a LiPo is damaged; a lower floor is no trip;
#: * thrust_n_max <= 30 N: 1.5 times the rotor's 20 N static thrust (the load cell reads 49 N);
#: * rpm_max <= 40500 rpm: the motor's no-load speed at the voltage ceiling, 1500 rpm/V x 27 V;
#: * motor_temp_c_max <= 120 deg C: the motor's magnets (N52H) lose strength for good above it;
#: * throttle_us_max in (1000, 2000] us: the ESC signal's range.
#:
#: (lower bound, upper bound, inclusive lower) per field; units in the names.
LIMIT_RANGES: dict[str, tuple[float, float, bool]] = {
    "current_a_max": (0.0, 55.0, False),
    "voltage_v_min": (15.0, 27.0, True),
    "voltage_v_max": (15.0, 27.0, False),
    "thrust_n_max": (0.0, 30.0, False),
    "rpm_max": (0.0, 40500.0, False),
    "motor_temp_c_max": (0.0, 120.0, False),
    "throttle_us_max": (THROTTLE_MIN_US, THROTTLE_MAX_US, False),
}


@dataclass(frozen=True)
class SafetyLimits:
    """Bounds checked on every sample, on the host and (widened by a margin) on the stand.

    A sample beyond any of them cuts the throttle to the minimum at once and raises
    :class:`bench.errors.SafetyTrip` naming the field (``current_a_max`` ...). Each field must lie
    in its hard range of :data:`LIMIT_RANGES` (``SpecError`` naming ``limits.<field>`` if not).
    """

    current_a_max: float = 45.0
    voltage_v_min: float = 18.0
    voltage_v_max: float = 26.5
    thrust_n_max: float = 25.0
    rpm_max: float = 32000.0
    motor_temp_c_max: float = 90.0
    #: the highest ESC signal any command may ask for, microseconds
    throttle_us_max: float = THROTTLE_MAX_US

    def __post_init__(self) -> None:
        for f in fields(self):
            lo, hi, inclusive = LIMIT_RANGES[f.name]
            name, value = f"limits.{f.name}", getattr(self, f.name)
            if inclusive:
                check_number(name, value, ge=lo, le=hi, error=SpecError)
            else:
                check_number(name, value, gt=lo, le=hi, error=SpecError)
        if not self.voltage_v_min < self.voltage_v_max:
            raise SpecError("limits.voltage_v_min: must be below limits.voltage_v_max", field="limits.voltage_v_min")

    def violation(self, s: Sample) -> tuple[str, float, float] | None:
        """``(limit name, value, bound)`` of the first limit ``s`` breaks, else None."""
        if s.current_a > self.current_a_max:
            return "current_a_max", s.current_a, self.current_a_max
        if s.voltage_v < self.voltage_v_min:
            return "voltage_v_min", s.voltage_v, self.voltage_v_min
        if s.voltage_v > self.voltage_v_max:
            return "voltage_v_max", s.voltage_v, self.voltage_v_max
        if s.thrust_n > self.thrust_n_max:
            return "thrust_n_max", s.thrust_n, self.thrust_n_max
        if s.rpm > self.rpm_max:
            return "rpm_max", float(s.rpm), self.rpm_max
        if s.motor_temp_c > self.motor_temp_c_max:
            return "motor_temp_c_max", s.motor_temp_c, self.motor_temp_c_max
        return None


@dataclass
class LinkStats:
    """Counters of a stand link (the driver's view of the line stream)."""

    samples: int = 0  # good samples delivered to the queue
    drops: int = 0  # samples missing from the sequence (gaps in seq)
    corrupt: int = 0  # lines with a bad checksum, bad fields, or too long
    out_of_order: int = 0  # samples whose seq is not after the last one (skipped)
    overflow: int = 0  # samples lost because the consumer fell behind the bounded queue
    commands: int = 0  # lines written to the stand
    retries: int = 0  # commands re-sent after a timeout or a checksum error on the stand
    keepalives: int = 0  # PINGs sent to feed the stand's watchdog

    def as_dict(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@runtime_checkable
class Stand(Protocol):
    """A thrust stand: one motor + prop on load cells, an ESC, power and rpm sensors.

    Every call that waits has a deadline; ``next_sample`` raises ``SafetyTrip`` in-band (right
    after the sample that tripped), ``LinkLost`` after the last sample received before the link
    vanished, and ``DeviceTimeout`` when no sample comes within its timeout.
    """

    @property
    def info(self) -> StandInfo: ...

    @property
    def stats(self) -> LinkStats: ...

    @property
    def limits(self) -> SafetyLimits: ...

    def set_limits(self, limits: SafetyLimits) -> None:
        """Host-side limits, and the stand's own limits widened by the backend's margin."""

    def set_slew_limit(self, us_per_s: float | None) -> None:
        """Largest throttle rate of change, microseconds per second of stand time (None: no limit)."""

    def set_watchdog(self, period_s: float) -> None:
        """The stand cuts the motor when the host sends nothing for ``period_s`` (stand time)."""

    def start_stream(self, rate_hz: int) -> None:
        """Start streaming samples at ``rate_hz`` (1..500, ``protocol.MAX_STREAM_HZ``)."""

    def stop_stream(self) -> None:
        """Stop streaming (the throttle goes to the minimum first)."""

    def tare(self) -> TareResult:
        """Zero the load cells; the motor must be stopped."""

    def arm(self) -> None:
        """Clear latched e-stop / trips on both sides, so throttle commands are accepted again."""

    def set_throttle(self, throttle_us: float, reason: str = "") -> float:
        """Aim the ESC signal at ``throttle_us`` (reached under the slew limit); return the target.

        Raises ``SafetyTrip`` while a trip is latched and ``SpecError`` above ``throttle_us_max``.
        """

    def next_sample(self, timeout_s: float = 2.0) -> Sample:
        """The next sample, in stand order."""

    def estop(self, reason: str = "e-stop") -> None:
        """Throttle to the minimum now and latch the stand's e-stop; never raises."""

    def close(self) -> None:
        """E-stop, stop streaming, release the port; idempotent."""

    def __enter__(self) -> Stand: ...

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        """:meth:`close` (so leaving a ``with`` block e-stops, also on exceptions and Ctrl-C)."""
