"""The thrust-stand driver on pyserial: a real stand on a USB serial port, or the sim on a pty.

::

    with SerialStand("/dev/ttyACM0", limits=SafetyLimits(current_a_max=40)) as stand:
        stand.start_stream(500)
        stand.arm()
        stand.set_throttle(1400, "step 1")      # reached at the slew limit, on stand time
        s = stand.next_sample()                 # SafetyTrip / LinkLost arrive in-band
    # leaving the block e-stops the stand, also on exceptions and Ctrl-C

A reader thread reads the port in chunks, splits lines, checks each sample against the host
limits (a trip sends ``THR,1000`` + ``ESTOP`` before the next sample is looked at), runs the
throttle slew on the samples' timestamps, feeds the stand's watchdog while the consumer is
alive, and queues samples in a bounded deque. Corrupt, partial and out-of-order lines are
counted (:class:`LinkStats`) and skipped; sequence gaps count as drops; a vanished port ends
the stream with ``LinkLost`` after the samples already received.
"""

from __future__ import annotations

import contextlib
import math
import queue
import threading
import time
from collections import deque
from collections.abc import Callable
from types import TracebackType

import serial

from bench.devices.stand import protocol as p
from bench.devices.stand.base import (
    THROTTLE_MIN_US,
    LinkStats,
    SafetyLimits,
    Sample,
    StandInfo,
    TareResult,
)
from bench.errors import DeviceError, DeviceTimeout, LinkLost, SafetyTrip, SpecError

DEFAULT_BAUD = p.BAUD  # docs/stand-protocol.md § Framing: 1 000 000, exact on a 16 MHz AVR
#: the slew sends a new throttle at most this often, s of stand time
SLEW_PERIOD_S = 0.02
#: the stand's own limits are the host's widened by this fraction (the host trips first)
STAND_LIMIT_MARGIN = 0.10
#: the ramp runs at most this far (s of slew) ahead of the throttle the stand reports
SLEW_LEAD_S = 0.1
#: a slew command the stand has not applied yet is sent again after this long, s of stand time
RESEND_S = 0.2
#: consecutive out-of-order samples after which the sequence is re-based (the stand restarted)
RESYNC_AFTER = 50

_WRAP = 2**32


class SerialStand:
    """The line-protocol driver; see the module docstring. Opening it identifies the stand.

    :param port: serial device (or a pty path).
    :param limits: host-side safety limits (the stand gets them widened by 10 %).
    :param slew_us_per_s: throttle rate limit on stand time (None: jump).
    :param watchdog_s: the stand's watchdog period; keepalives go out every quarter of it.
    :param consumer_timeout_s: keepalives stop once the consumer has not called ``next_sample``
        (or any command) for this long of wall time, so a hung program lets the watchdog cut.
    :param queue_size: samples buffered for the consumer; beyond it the oldest are dropped
        (``stats.overflow``).
    :param reply_timeout_s: wall time per command attempt (3 attempts).
    :param on_close: called last by :meth:`close` (the rig stops a simulated stand with it).
    """

    def __init__(
        self,
        port: str,
        baud: int = DEFAULT_BAUD,
        *,
        limits: SafetyLimits | None = None,
        slew_us_per_s: float | None = 500.0,
        watchdog_s: float = 1.0,
        consumer_timeout_s: float = 0.5,
        queue_size: int = 60_000,
        reply_timeout_s: float = 1.0,
        on_close: Callable[[], None] | None = None,
    ) -> None:
        self.port = port
        self._on_close = on_close
        try:
            self._ser = serial.Serial(port, baud, timeout=0.05, write_timeout=1.0)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise DeviceError(f"cannot open stand port {port}: {exc}", field="connect") from None
        self._ser.reset_input_buffer()
        self._limits = limits or SafetyLimits()
        self._slew = slew_us_per_s
        self._watchdog_s = watchdog_s
        self._consumer_timeout_s = consumer_timeout_s
        self._reply_timeout_s = reply_timeout_s
        self.stats = LinkStats()
        self._info: StandInfo | None = None
        self._write_lock = threading.Lock()
        self._cmd_lock = threading.Lock()
        self._slew_lock = threading.Lock()
        self._cond = threading.Condition()
        self._queue: deque[Sample | BaseException] = deque()
        self._queue_size = queue_size
        self._replies: queue.Queue[p.Reply | LinkLost] = queue.Queue()
        self._stop = threading.Event()
        self._lost: LinkLost | None = None
        self._trip: SafetyTrip | None = None
        self._closed = False
        self._streaming = False
        # sequence tracking (reader thread)
        self._last_seq: int | None = None
        self._disorder_run = 0
        self.last_sample: Sample | None = None
        # slew state: target, the ramp's position, its last command and that command's stand time
        self._target_us = float(THROTTLE_MIN_US)
        self._ramp_pos = float(THROTTLE_MIN_US)
        self._ramp_sent = THROTTLE_MIN_US
        self._ramp_t_s: float | None = None
        # watchdog feeding
        self._last_tx_t_s = 0.0
        self._consumer_seen = time.monotonic()
        #: the trip that cut the throttle and the seq of the sample it was found on
        self.trip_seq: int | None = None
        self._reader = threading.Thread(target=self._read_loop, name=f"stand-reader:{port}", daemon=True)
        self._reader.start()
        try:
            self.identify()
            self._request("STREAM", 0)
            self.set_watchdog(watchdog_s)
            self.set_limits(self._limits)
        except BaseException:
            self.close()
            raise

    # --- properties ------------------------------------------------------------------------
    @property
    def info(self) -> StandInfo:
        if self._info is None:
            return self.identify()
        return self._info

    @property
    def limits(self) -> SafetyLimits:
        return self._limits

    @property
    def streaming(self) -> bool:
        return self._streaming

    # --- commands ----------------------------------------------------------------------------
    def identify(self) -> StandInfo:
        """Ask ``ID``; the stand must speak protocol version 1."""
        r = self._request("ID")
        if len(r.fields) != 5:
            raise DeviceError(f"stand on {self.port} gave a malformed ID reply {r.fields}")
        try:
            version = int(r.fields[4])
        except ValueError:
            raise DeviceError(f"stand on {self.port}: bad protocol version {r.fields[4]!r}") from None
        if version != p.PROTOCOL_VERSION:
            raise DeviceError(f"stand on {self.port} speaks protocol {version}, the driver {p.PROTOCOL_VERSION}")
        self._info = StandInfo(*r.fields[:4], protocol_version=version)
        return self._info

    def set_watchdog(self, period_s: float) -> None:
        """The stand cuts the motor when no command arrives for ``period_s`` (0.05..10 s)."""
        ms = round(period_s * 1000)
        if not 50 <= ms <= 10000:
            raise SpecError(f"watchdog_s: must be in [0.05, 10], got {period_s:g}", field="watchdog_s")
        self._request("WDT", ms)
        self._watchdog_s = ms / 1000.0

    def set_limits(self, limits: SafetyLimits) -> None:
        m = STAND_LIMIT_MARGIN
        stand_side = {
            "CUR_MAX": limits.current_a_max * (1 + m),
            "VOLT_MIN": limits.voltage_v_min * (1 - m),
            "VOLT_MAX": limits.voltage_v_max * (1 + m),
            "THRUST_MAX": limits.thrust_n_max * (1 + m),
            "RPM_MAX": limits.rpm_max * (1 + m),
            "TEMP_MAX": limits.motor_temp_c_max * (1 + m),
            "THR_MAX": limits.throttle_us_max,
        }
        self._limits = limits
        for name, value in stand_side.items():
            self._request("LIM", name, f"{value:.6g}")

    def set_slew_limit(self, us_per_s: float | None) -> None:
        if us_per_s is not None and not (math.isfinite(us_per_s) and us_per_s > 0):
            raise SpecError(f"slew_us_per_s: must be > 0, got {us_per_s}", field="slew_us_per_s")
        self._slew = us_per_s

    def start_stream(self, rate_hz: int) -> None:
        if isinstance(rate_hz, bool) or not isinstance(rate_hz, int) or not 1 <= rate_hz <= p.MAX_STREAM_HZ:
            raise SpecError(f"rate_hz: must be an integer in [1, {p.MAX_STREAM_HZ}], got {rate_hz!r}", field="rate_hz")
        self._request("STREAM", rate_hz)
        self._streaming = True

    def stop_stream(self) -> None:
        self._set_target(THROTTLE_MIN_US)
        self._write(p.encode_command("THR", THROTTLE_MIN_US))
        self._request("STREAM", 0)
        self._streaming = False

    def tare(self) -> TareResult:
        if self._target_us > THROTTLE_MIN_US:
            raise DeviceError("tare needs the throttle at its minimum")
        r = self._request("TARE")
        try:
            return TareResult(float(r.fields[0]), float(r.fields[1]))
        except (IndexError, ValueError):
            raise DeviceError(f"stand gave a malformed TARE reply {r.fields}") from None

    def arm(self) -> None:
        """``CLR`` on the stand; the host's latched trip and any trip still queued are acknowledged."""
        self._request("CLR")
        self._trip = None
        self.trip_seq = None
        with self._cond:
            kept = [item for item in self._queue if not isinstance(item, SafetyTrip)]
            self._queue.clear()
            self._queue.extend(kept)

    def set_throttle(self, throttle_us: float, reason: str = "") -> float:
        """See :meth:`bench.devices.stand.base.Stand.set_throttle`; ``reason`` is for recorders."""
        self._touch()
        if self._lost is not None:
            raise self._lost
        if not (isinstance(throttle_us, (int, float)) and math.isfinite(throttle_us)):
            raise SpecError(f"throttle_us: must be a finite number, got {throttle_us!r}", field="throttle_us")
        if not THROTTLE_MIN_US <= throttle_us <= self._limits.throttle_us_max:
            raise SpecError(
                f"throttle_us: {throttle_us:g} outside [{THROTTLE_MIN_US}, "
                f"{self._limits.throttle_us_max:g}] (limits.throttle_us_max)",
                field="throttle_us",
            )
        if throttle_us > THROTTLE_MIN_US:
            if self._trip is not None:
                raise self._trip
            if not self._streaming:
                raise DeviceError("start the stream before running the motor: limits are checked on samples")
        self._set_target(float(throttle_us))
        if not self._streaming:
            self._write(p.encode_command("THR", THROTTLE_MIN_US))
        return float(throttle_us)

    def next_sample(self, timeout_s: float = 2.0) -> Sample:
        self._touch()
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while not self._queue:
                if self._lost is not None:
                    raise self._lost
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise DeviceTimeout(f"no sample from the stand on {self.port} within {timeout_s:g} s")
                self._cond.wait(remaining)
            item = self._queue.popleft()
        if isinstance(item, BaseException):
            raise item
        return item

    def estop(self, reason: str = "e-stop") -> None:
        """Throttle to minimum and latch ``ESTOP`` on the stand; never raises, never waits on a reply."""
        with self._slew_lock:  # no ramp: the cut is immediate
            self._target_us = self._ramp_pos = float(THROTTLE_MIN_US)
            self._ramp_sent = THROTTLE_MIN_US
            self._ramp_t_s = None
        for line in (p.encode_command("THR", THROTTLE_MIN_US), p.encode_command("ESTOP")):
            try:
                self._write(line)
            except Exception:
                return

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self.estop("close")
        with contextlib.suppress(Exception):
            self._write(p.encode_command("STREAM", 0))
        self._streaming = False
        self._stop.set()
        if threading.current_thread() is not self._reader:
            self._reader.join(timeout=2.0)
        with contextlib.suppress(Exception):
            self._ser.close()
        if self._on_close is not None:
            self._on_close()

    def __enter__(self) -> SerialStand:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    # --- internals: writing ----------------------------------------------------------------
    def _touch(self) -> None:
        self._consumer_seen = time.monotonic()

    def _write(self, line: bytes) -> None:
        with self._write_lock:
            try:
                self._ser.write(line)
            except (serial.SerialException, OSError) as exc:
                lost = LinkLost(f"stand port {self.port} failed on write: {exc}")
                self._lost = self._lost or lost
                raise self._lost from None
            self.stats.commands += 1
            if self.last_sample is not None:
                self._last_tx_t_s = self.last_sample.t_s

    def _request(self, name: str, *args: object, attempts: int = 3) -> p.Reply:
        """Send a command and wait for its reply; retries on a timeout or a checksum error."""
        self._touch()
        line = p.encode_command(name, *args)
        with self._cmd_lock:
            for attempt in range(attempts):
                if self._lost is not None:
                    raise self._lost
                while not self._replies.empty():  # stale replies of earlier attempts
                    self._replies.get_nowait()
                if attempt:
                    self.stats.retries += 1
                self._write(line)
                deadline = time.monotonic() + self._reply_timeout_s
                while (remaining := deadline - time.monotonic()) > 0:
                    try:
                        reply = self._replies.get(timeout=remaining)
                    except queue.Empty:
                        break
                    if isinstance(reply, LinkLost):
                        raise reply
                    if reply.command == "?":  # our line arrived damaged: send it again
                        break
                    if reply.command != name:
                        continue
                    if not reply.ok:
                        raise DeviceError(f"stand refused {name}: {reply.error_text} (code {reply.code})")
                    return reply
        raise DeviceTimeout(
            f"stand on {self.port} did not answer {name} ({attempts} attempts of {self._reply_timeout_s:g} s)"
        )

    def _set_target(self, throttle_us: float) -> None:
        with self._slew_lock:
            self._target_us = throttle_us
            self._ramp_t_s = None

    # --- internals: the reader thread ------------------------------------------------------
    def _read_loop(self) -> None:
        buf = b""
        ser = self._ser
        while not self._stop.is_set():
            try:
                waiting = ser.in_waiting
                data = ser.read(waiting if waiting else 1)
            except Exception as exc:
                if not self._stop.is_set():
                    self._link_lost(f"stand port {self.port} vanished: {exc}")
                return
            if not data:
                continue
            buf += data
            if b"\n" not in data:
                if len(buf) > p.MAX_LINE_BYTES:
                    self.stats.corrupt += 1
                    buf = b""
                continue
            lines = buf.split(b"\n")
            buf = lines.pop()
            for line in lines:
                self.handle_line(line)

    def handle_line(self, line: bytes) -> None:
        """Process one received line (without ``\\n``); never raises. Called by the reader thread."""
        try:
            msg = p.parse_line(line)
        except p.LineError:
            self.stats.corrupt += 1
            return
        try:
            if type(msg) is Sample:
                self._on_sample(msg)
            elif type(msg) is p.Reply:
                self._on_reply(msg)
            else:
                self._on_event(msg)  # type: ignore[arg-type]
        except LinkLost:
            pass  # a write in the reader failed: the read side reports the loss

    def _on_sample(self, s: Sample) -> None:
        stats = self.stats
        if self._last_seq is not None:
            gap = (s.seq - self._last_seq) % _WRAP
            if gap == 0 or gap >= _WRAP // 2:
                stats.out_of_order += 1
                self._disorder_run += 1
                if self._disorder_run < RESYNC_AFTER:
                    return
            else:
                stats.drops += gap - 1
        self._disorder_run = 0
        self._last_seq = s.seq
        self.last_sample = s
        stats.samples += 1
        trip = None
        if self._trip is None:
            violation = self._limits.violation(s)
            if violation is not None:
                trip = SafetyTrip(*violation)
                self._cut(trip, s.seq)
        if trip is None:
            self._ramp(s)
            self._keepalive(s)
        self._enqueue(s, trip)

    def _enqueue(self, item: Sample, marker: BaseException | None = None) -> None:
        with self._cond:
            queue_ = self._queue
            if len(queue_) >= self._queue_size:
                queue_.popleft()
                self.stats.overflow += 1
            queue_.append(item)
            if marker is not None:
                queue_.append(marker)
            self._cond.notify()

    def _cut(self, trip: SafetyTrip, seq: int | None) -> None:
        """Throttle to minimum + ESTOP at once (before the next sample is processed)."""
        self._trip, self.trip_seq = trip, seq
        self.estop(f"trip {trip.limit}")

    def _ramp(self, s: Sample) -> None:
        """One slew step per period of stand time: ``slew * dt`` on from the ramp's position, but
        never more than ``slew * SLEW_LEAD_S`` away from the throttle the stand reports, so
        commands that reach the stand late or bunched (a host stall) cannot make it jump further."""
        with self._slew_lock:
            target = float(round(self._target_us))
            echo = s.throttle_us
            if echo == target:
                self._ramp_pos, self._ramp_sent = target, round(target)
                return
            t = s.t_s
            if self._slew is None:
                position = target
            else:
                period = max(SLEW_PERIOD_S, 1.0 / self._slew)  # at least 1 us per step
                dt = period if self._ramp_t_s is None else t - self._ramp_t_s
                if dt < period - 1e-6:
                    return
                step = self._slew * dt
                ahead = self._ramp_pos + max(-step, min(step, target - self._ramp_pos))
                lead = max(2 * step, self._slew * SLEW_LEAD_S)
                position = min(echo + lead, max(echo - lead, ahead))
            command = round(position)
            if command == self._ramp_sent and self._ramp_t_s is not None and t - self._ramp_t_s < RESEND_S:
                return
            self._ramp_pos, self._ramp_sent, self._ramp_t_s = position, command, t
        self._write(p.encode_command("THR", command))

    def _keepalive(self, s: Sample) -> None:
        if (
            s.t_s - self._last_tx_t_s >= self._watchdog_s / 4
            and time.monotonic() - self._consumer_seen < self._consumer_timeout_s
        ):
            self._write(p.encode_command("PING"))
            self.stats.keepalives += 1

    def _on_reply(self, r: p.Reply) -> None:
        if r.command in ("PING", "ESTOP") or (r.command == "THR" and r.ok):
            return  # answers to the reader's own fire-and-forget lines
        if r.command == "THR":  # the stand refused a slew step: stop and tell the consumer
            error = DeviceError(f"stand refused throttle: {r.error_text} (code {r.code})")
            with self._slew_lock:
                self._target_us = float(THROTTLE_MIN_US)
            with self._cond:
                self._queue.append(error)
                self._cond.notify()
            return
        self._replies.put(r)

    def _on_event(self, ev: p.Event) -> None:
        if ev.kind == "WDT":
            trip = SafetyTrip(
                "watchdog",
                float(ev.fields[0]) if ev.fields else math.nan,
                self._watchdog_s * 1000,
                "the stand's watchdog cut the motor: the host went quiet",
            )
        elif ev.kind == "LIM":
            name = p.LIMIT_NAMES.get(ev.fields[0] if ev.fields else "", "stand_limit")
            try:
                value = float(ev.fields[1])
            except (IndexError, ValueError):
                value = math.nan
            trip = SafetyTrip(
                name,
                value,
                getattr(self._limits, name, math.nan),
                f"stand-side limit {name} tripped at {value:.4g}: motor cut by the stand",
            )
        else:
            return
        if self._trip is not None:
            return
        self._cut(trip, self.last_sample.seq if self.last_sample else None)
        with self._cond:
            self._queue.append(trip)
            self._cond.notify()

    def _link_lost(self, message: str) -> None:
        lost = LinkLost(message)
        self._lost = lost
        self._streaming = False
        self._replies.put(lost)
        with self._cond:
            self._cond.notify_all()


#: how long `bench stand estop` listens for the stand's OK,ESTOP, s
ESTOP_CONFIRM_S = 0.5


def send_estop(port: str, baud: int = DEFAULT_BAUD, confirm_s: float = ESTOP_CONFIRM_S) -> bool:
    """Write ``THR,1000`` and ``ESTOP`` straight to a stand's port, with no handshake at all, and
    listen ``confirm_s`` for the stand's ``OK,ESTOP``: True if it came.

    For ``bench stand estop``: works even when another program's driver hung or the stand's
    replies are garbled (anything but the confirmation is skipped). ``DeviceError`` only if the
    port cannot be opened or written.
    """
    try:
        ser = serial.Serial(port, baud, timeout=0.05, write_timeout=0.5)
    except (serial.SerialException, OSError, ValueError) as exc:
        raise DeviceError(f"cannot e-stop the stand on {port}: {exc}", field="connect") from None
    with ser:
        try:
            ser.write(p.encode_command("THR", THROTTLE_MIN_US) + p.encode_command("ESTOP"))
            ser.flush()
        except (serial.SerialException, OSError) as exc:
            raise DeviceError(f"cannot e-stop the stand on {port}: {exc}", field="connect") from None
        return _estop_confirmed(ser, confirm_s)


def _estop_confirmed(ser: serial.Serial, confirm_s: float) -> bool:
    """Whether the stand's ``OK,ESTOP`` arrives within ``confirm_s``. Another program reading the
    same port (a hung driver) may take it first, or make the read fail: then it is not confirmed."""
    deadline = time.monotonic() + confirm_s
    pending = b""
    try:
        while time.monotonic() < deadline:
            pending += ser.read(max(1, ser.in_waiting))
            *lines, pending = pending.split(b"\n")
            for line in lines:
                with contextlib.suppress(p.LineError):
                    reply = p.parse_line(line)
                    if isinstance(reply, p.Reply) and reply.ok and reply.command == "ESTOP":
                        return True
            pending = pending[-p.MAX_LINE_BYTES :]
    except (serial.SerialException, OSError):
        return False
    return False
