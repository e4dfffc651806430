"""A PX4 flight log (ULog, ``.ulg``) as a bench recording (MCAP): ``bench import FLIGHT.ulg -o FLIGHT.mcap``.

::

    log = read_ulog("flight.ulg")                  # UserError (one line) if it cannot be read
    report = import_ulog(log, "flight.mcap")       # counts per bench topic, notes

The uORB topics that mean what a bench topic means are mapped onto it (``docs/ulog.md`` has the
table, field by field, with the PX4 ``msg/*.msg`` each comes from):

* ``actuator_motors.control[i]`` (newer PX4, normalised 0..1, NaN = stopped) or else
  ``actuator_outputs.output[i]`` (PWM us, scaled by ``PWM_MAIN_MINn``/``MAXn``, older ``PWM_MAIN_MIN``/
  ``MAX`` or ``PWM_MIN``/``MAX``) -> ``/vehicle/rotors`` (``actuator_output``, ``pwm_us``, and
  ``thrust_n`` = ``CA_ROTORn_CT`` u^2 when the log has the CTs), one message per PX4 message;
* ``vehicle_attitude.q`` (FRD -> NED, w x y z), with the latest ``vehicle_local_position`` (x y z,
  vx vy vz, NED m, m/s), ``vehicle_angular_velocity.xyz`` (FRD rad/s) and the armed / landed flags
  -> ``/vehicle/state``, one message per attitude message;
* ``vehicle_status`` (``nav_state``, ``arming_state``) and ``vehicle_land_detected.landed`` ->
  ``/vehicle/mode``, one message per message of either;
* the log's text messages -> ``/log``.

Every other topic (and every instance > 0 of the mapped ones) is kept as ``/px4/<topic>``
(``/px4/<topic>/<i>``) in :class:`bench.Px4Message` (``hover_thrust_estimate`` among them). The log's
info, parameters (initial and changed) and dropouts become MCAP metadata records ``ulog``,
``ulog_info``, ``ulog_parameters``, ``ulog_changed_parameters``. A topic or field a PX4 version does
not have is a note in the report, never an error. Log time = the ULog timestamp (us since boot) in ns.

ULog has no footer: a log cut exactly between two messages looks complete. A cut inside a message
(the usual power-off case) is found by walking the message headers (:func:`check_ulog_bytes`); a
truncated or damaged log is an error unless ``partial=True`` (then its readable part is imported,
with a note).
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import struct
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from importlib.metadata import version
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from pyulog import ULog
from pyulog.core import ULogException

from bench.errors import CorruptRecording, RecordingError, TruncatedRecording
from bench.model.rotor import thrust_from_output_n
from bench.telemetry import messages as m
from bench.telemetry.metadata import standard_metadata
from bench.telemetry.recorder import Recorder
from bench.telemetry.topics import PX4_PREFIX

#: the first bytes of every ULog file ("ULog" 0x01 0x12 0x35), then the version byte and the start time
ULOG_MAGIC = b"\x55\x4c\x6f\x67\x01\x12\x35"
_HEADER_SIZE = 16
#: the bench's rotors (paper rotor i = PX4 motor i)
ROTORS = 4
#: the topics that are mapped (instance 0); their other instances are kept under /px4/
MAPPED = (
    "actuator_motors",
    "vehicle_attitude",
    "vehicle_local_position",
    "vehicle_angular_velocity",
    "vehicle_status",
    "vehicle_land_detected",
)
#: PX4 actuator function of motor 1 (ActuatorMotors.msg ACTUATOR_FUNCTION_MOTOR1; PWM_MAIN_FUNCn values)
MOTOR1_FUNCTION = 101
#: PWM range assumed when a log has no PWM min / max parameters (us)
DEFAULT_PWM_US = (1000.0, 2000.0)
#: VehicleStatus.msg ARMING_STATE_ARMED
ARMING_STATE_ARMED = 2
#: VehicleStatus.msg nav_state -> (PX4 main mode, sub mode, name) as MAVLink's custom_mode reports it
NAV_STATES: dict[int, tuple[int, int, str]] = {
    0: (1, 0, "MANUAL"),
    1: (2, 0, "ALTCTL"),
    2: (3, 0, "POSCTL"),
    3: (4, 4, "AUTO.MISSION"),
    4: (4, 3, "AUTO.LOITER"),
    5: (4, 5, "AUTO.RTL"),
    10: (5, 0, "ACRO"),
    12: (4, 6, "AUTO.LAND"),  # DESCEND: PX4 reports it as AUTO.LAND
    14: (6, 0, "OFFBOARD"),
    15: (7, 0, "STABILIZED"),
    17: (4, 2, "AUTO.TAKEOFF"),
    18: (4, 6, "AUTO.LAND"),
    19: (4, 8, "AUTO.FOLLOW_TARGET"),
    20: (4, 9, "AUTO.PRECLAND"),
}
#: MAV_LANDED_STATE of /vehicle/mode
LANDED_STATE_UNDEFINED, LANDED_STATE_ON_GROUND, LANDED_STATE_IN_AIR = 0, 1, 2
#: ULog log levels ('0'..'7', syslog) -> foxglove.Log levels (1 debug, 2 info, 3 warning, 4 error, 5 fatal)
_LOG_LEVELS = {0: 5, 1: 5, 2: 5, 3: 4, 4: 3, 5: 2, 6: 2, 7: 1}


@dataclass(frozen=True)
class UlogCheck:
    """What walking a ULog's message headers found."""

    size_bytes: int
    #: byte offset where a message is cut (None: the last message ends at the end of the file)
    cut_at: int | None
    #: messages walked, and whether the data section began (an 'A' or 'D' message)
    messages: int
    has_data: bool


def check_ulog_bytes(path: Path, data: bytes) -> UlogCheck:
    """Walk the message headers of a ULog (``RecordingError`` naming ``path`` when it is not one)."""
    if not data:
        raise RecordingError(f"{path} is empty (0 bytes), not a ULog")
    if not data.startswith(ULOG_MAGIC[: min(len(data), len(ULOG_MAGIC))]):
        raise RecordingError(f"{path} is not a PX4 ULog (no 'ULog' header)")
    if len(data) < _HEADER_SIZE:
        raise TruncatedRecording(f"{path} is truncated inside its 16-byte ULog header ({len(data)} bytes)")
    pos, count, has_data = _HEADER_SIZE, 0, False
    while pos + 3 <= len(data):
        size, kind = struct.unpack_from("<HB", data, pos)
        if pos + 3 + size > len(data):
            return UlogCheck(len(data), pos, count, has_data)
        has_data = has_data or kind in (ord("A"), ord("D"))
        pos += 3 + size
        count += 1
    return UlogCheck(len(data), pos if pos < len(data) else None, count, has_data)


@dataclass
class UlogFile:
    """A parsed ULog and what is wrong with it (empty ``problems``: nothing found)."""

    path: Path
    ulog: ULog
    check: UlogCheck
    problems: list[str] = field(default_factory=list)


def read_ulog(path: str | Path, *, partial: bool = False) -> UlogFile:
    """Parse ``path`` with pyulog; one-line ``RecordingError`` when it cannot be read.

    A log cut inside a message or with damage pyulog skipped (``file_corruption``) raises
    ``TruncatedRecording`` / ``CorruptRecording`` naming ``--partial``; with ``partial=True`` it is
    read as far as it goes and the problem is kept in :attr:`UlogFile.problems`.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise RecordingError(f"cannot read {path}: {exc.strerror}") from None
    check = check_ulog_bytes(path, data)
    if not check.has_data:
        where = f"cut at byte {check.cut_at} of {check.size_bytes}" if check.cut_at is not None else "ends"
        raise TruncatedRecording(f"{path} has no data section: the log {where} inside its definitions")
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # pyulog prints its warnings
            ulog = ULog(io.BytesIO(data))
    except (ULogException, ValueError, KeyError, IndexError, struct.error, UnicodeDecodeError) as exc:
        raise CorruptRecording(f"{path} is not a readable ULog: {' '.join(str(exc).split())}") from None
    problems = []
    if check.cut_at is not None:
        problems.append(f"truncated: the message at byte {check.cut_at} of {check.size_bytes} is cut")
    if ulog.file_corruption:
        problems.append("damaged: pyulog skipped corrupt bytes")
    if not ulog.data_list:
        raise CorruptRecording(f"{path} holds no readable topic data")
    if problems and not partial:
        error = TruncatedRecording if check.cut_at is not None else CorruptRecording
        raise error(f"{path} is {'; '.join(problems)} (pass --partial to use what is readable)")
    return UlogFile(path, ulog, check, problems)


@dataclass
class ImportReport:
    """What an import wrote: messages per bench topic, and what it had to leave out or assume."""

    source: Path
    output: Path
    counts: dict[str, int] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    @property
    def messages(self) -> int:
        return sum(self.counts.values())


def import_ulog(log: UlogFile, output: str | Path) -> ImportReport:
    """Write ``log`` as an MCAP recording at ``output`` (see the module docstring)."""
    output = Path(output)
    report = ImportReport(log.path, output, notes=list(log.problems))
    converter = _Converter(log.ulog, report)
    entries = sorted(converter.entries(), key=lambda e: e[0])
    metadata, _ = standard_metadata()
    metadata.update(converter.metadata(log))
    with Recorder(output, metadata) as rec:
        for t_ns, topic, msg in entries:
            rec.write(topic, msg, t_ns)
            report.counts[topic] = report.counts.get(topic, 0) + 1
    return report


Entry = tuple[int, str, Any]
FloatArray = npt.NDArray[np.float64]


def _stamp(msg: Any, t_us: int) -> int:
    t_ns = int(t_us) * 1000
    msg.timestamp.FromNanoseconds(t_ns)
    return t_ns


def _held(t_us: np.ndarray, source_t_us: np.ndarray) -> np.ndarray:
    """Index of the latest source sample at or before each time (-1: none yet)."""
    return np.searchsorted(source_t_us, t_us, side="right") - 1


class _Converter:
    def __init__(self, ulog: ULog, report: ImportReport) -> None:
        self.ulog = ulog
        self.notes = report.notes
        self.params: dict[str, float] = {k: float(v) for k, v in ulog.initial_parameters.items()}
        self.used: set[tuple[str, int]] = set()

    def note(self, text: str) -> None:
        self.notes.append(text)

    def topic(self, name: str) -> dict[str, np.ndarray] | None:
        try:
            data: dict[str, np.ndarray] = self.ulog.get_dataset(name, 0).data
        except (KeyError, IndexError, ValueError):
            return None
        return data

    def fields(self, name: str, data: dict[str, np.ndarray], wanted: Sequence[str]) -> list[np.ndarray] | None:
        missing = [f for f in wanted if f not in data]
        if missing:
            self.note(f"{name} has no field {', '.join(missing)} (another PX4 version?): not mapped")
            return None
        return [np.asarray(data[f], dtype=float) for f in wanted]

    # --- the entries -------------------------------------------------------------------------------
    def entries(self) -> Iterator[Entry]:
        yield from self.rotors()
        yield from self.state()
        yield from self.mode()
        yield from self.logs()
        yield from self.generic()

    def rotors(self) -> Iterator[Entry]:
        outputs = self._motor_outputs()
        if outputs is None:
            return
        t_us, u, pwm = outputs
        ct = [self.params.get(f"CA_ROTOR{i}_CT") for i in range(ROTORS)]
        has_ct = all(c is not None for c in ct)
        if not has_ct:
            self.note("no CA_ROTORn_CT parameters: /vehicle/rotors thrust_n left empty")
        thrust = thrust_from_output_n(u, [c or 0.0 for c in ct]) if has_ct else None
        for k in range(len(t_us)):
            msg = m.RotorState(actuator_output=u[k].tolist(), thrust_measured=False)
            if pwm is not None:
                msg.pwm_us.extend(pwm[k].tolist())
            if thrust is not None:
                msg.thrust_n.extend(thrust[k].tolist())
            yield _stamp(msg, t_us[k]), "/vehicle/rotors", msg

    def _motor_outputs(self) -> tuple[np.ndarray, FloatArray, FloatArray | None] | None:
        """Times (us), normalised outputs u (n x 4) and PWM (us, or None) of the four motors."""
        motors = self.topic("actuator_motors")
        if motors is not None:  # ActuatorMotors.msg: control[12], [-1, 1], NaN = disarmed (stopped)
            cols = self.fields("actuator_motors", motors, [f"control[{i}]" for i in range(ROTORS)])
            if cols is not None:
                self.used.add(("actuator_motors", 0))
                u = np.nan_to_num(np.column_stack(cols), nan=0.0).clip(0.0, 1.0)
                return motors["timestamp"], u, None
        outputs = self.topic("actuator_outputs")
        if outputs is None:
            self.note("no actuator_motors or actuator_outputs: no /vehicle/rotors")
            return None
        # ActuatorOutputs.msg: output[16] "in natural output units" (PWM us on a Pixhawk's MAIN outputs)
        channels = self._motor_channels()
        cols = self.fields("actuator_outputs", outputs, [f"output[{c}]" for c in channels])
        if cols is None:
            return None
        self.used.add(("actuator_outputs", 0))
        pwm = np.column_stack(cols)
        lo, hi = self._pwm_range(channels)
        u = ((pwm - lo) / (hi - lo)).clip(0.0, 1.0)
        return outputs["timestamp"], u, pwm

    def _motor_channels(self) -> list[int]:
        """Output channel (0-based) of motors 1-4: from PWM_MAIN_FUNCn (PX4 >= 1.13), else 0-3."""
        channels = []
        for motor in range(ROTORS):
            found = [
                n - 1
                for n in range(1, 17)
                if round(self.params.get(f"PWM_MAIN_FUNC{n}", -1.0)) == MOTOR1_FUNCTION + motor
            ]
            channels.append(found[0] if found else -1)
        if any(c < 0 for c in channels):
            return list(range(ROTORS))
        return channels

    def _pwm_range(self, channels: Sequence[int]) -> tuple[FloatArray, FloatArray]:
        lo, hi, assumed = [], [], False
        for c in channels:
            for lo_name, hi_name in (
                (f"PWM_MAIN_MIN{c + 1}", f"PWM_MAIN_MAX{c + 1}"),
                ("PWM_MAIN_MIN", "PWM_MAIN_MAX"),
                ("PWM_MIN", "PWM_MAX"),
            ):
                if lo_name in self.params and hi_name in self.params:
                    lo.append(self.params[lo_name])
                    hi.append(self.params[hi_name])
                    break
            else:
                lo.append(DEFAULT_PWM_US[0])
                hi.append(DEFAULT_PWM_US[1])
                assumed = True
        if assumed:
            self.note(f"no PWM min / max parameters: actuator_outputs scaled over {DEFAULT_PWM_US} us")
        return np.asarray(lo), np.asarray(hi)

    def state(self) -> Iterator[Entry]:
        att = self.topic("vehicle_attitude")
        if att is None:
            self.note("no vehicle_attitude: no /vehicle/state")
            return
        q = self.fields("vehicle_attitude", att, [f"q[{i}]" for i in range(4)])  # VehicleAttitude.msg: w x y z
        if q is None:
            return
        self.used.add(("vehicle_attitude", 0))
        t_us = att["timestamp"]
        pos = self._held_columns(t_us, "vehicle_local_position", ["x", "y", "z", "vx", "vy", "vz"])
        rates = self._held_columns(t_us, "vehicle_angular_velocity", ["xyz[0]", "xyz[1]", "xyz[2]"])
        armed, landed = self._flags(t_us)
        for k in range(len(t_us)):
            msg = m.VehicleState(armed=bool(armed[k]), landed=bool(landed[k]))
            msg.q_wxyz.w, msg.q_wxyz.x, msg.q_wxyz.y, msg.q_wxyz.z = (q[0][k], q[1][k], q[2][k], q[3][k])
            if pos is not None:
                msg.pos_ned_m.x, msg.pos_ned_m.y, msg.pos_ned_m.z = pos[k, 0:3]
                msg.vel_ned_m_s.x, msg.vel_ned_m_s.y, msg.vel_ned_m_s.z = pos[k, 3:6]
            if rates is not None:
                msg.rates_body_rad_s.x, msg.rates_body_rad_s.y, msg.rates_body_rad_s.z = rates[k]
            yield _stamp(msg, t_us[k]), "/vehicle/state", msg

    def _held_columns(self, t_us: np.ndarray, name: str, wanted: Sequence[str]) -> FloatArray | None:
        """The latest values of ``name``'s fields at each time (NaN before its first message)."""
        data = self.topic(name)
        if data is None:
            self.note(f"no {name}: /vehicle/state leaves its fields at 0")
            return None
        cols = self.fields(name, data, wanted)
        if cols is None:
            return None
        self.used.add((name, 0))
        idx = _held(t_us, data["timestamp"])
        values: FloatArray = np.column_stack(cols)[np.maximum(idx, 0)]
        values[idx < 0] = math.nan
        return values

    def _flags(self, t_us: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Armed (vehicle_status.arming_state) and landed (vehicle_land_detected.landed) at each time."""
        armed = np.zeros(len(t_us), dtype=bool)
        landed = np.ones(len(t_us), dtype=bool)
        status = self.topic("vehicle_status")
        if status is not None and "arming_state" in status:
            idx = _held(t_us, status["timestamp"])
            armed = (status["arming_state"][np.maximum(idx, 0)] == ARMING_STATE_ARMED) & (idx >= 0)
        land = self.topic("vehicle_land_detected")
        if land is not None and "landed" in land:
            idx = _held(t_us, land["timestamp"])
            landed = (land["landed"][np.maximum(idx, 0)] != 0) | (idx < 0)
        return armed, landed

    def mode(self) -> Iterator[Entry]:
        status = self.topic("vehicle_status")
        land = self.topic("vehicle_land_detected")
        if status is None and land is None:
            self.note("no vehicle_status or vehicle_land_detected: no /vehicle/mode")
            return
        times = [np.asarray(d["timestamp"]) for d in (status, land) if d is not None]
        t_us = np.sort(np.concatenate(times), kind="stable")
        nav = status.get("nav_state") if status is not None else None
        if status is not None:
            self.used.add(("vehicle_status", 0))
            if nav is None:
                self.note("vehicle_status has no nav_state: /vehicle/mode names no mode")
        if land is not None:
            self.used.add(("vehicle_land_detected", 0))
        armed, landed = self._flags(t_us)
        land_known = np.ones(len(t_us), dtype=bool)
        if land is None or "landed" not in land:
            land_known[:] = False
        else:
            land_known = _held(t_us, land["timestamp"]) >= 0
        nav_idx = _held(t_us, status["timestamp"]) if status is not None else None
        for k in range(len(t_us)):
            msg = m.FlightMode(armed=bool(armed[k]))
            if nav is not None and nav_idx is not None and nav_idx[k] >= 0:
                n = int(nav[nav_idx[k]])
                msg.px4_main_mode, msg.px4_sub_mode, msg.name = NAV_STATES.get(n, (0, 0, f"nav_state {n}"))
            if land_known[k]:
                msg.landed_state = LANDED_STATE_ON_GROUND if landed[k] else LANDED_STATE_IN_AIR
            else:
                msg.landed_state = LANDED_STATE_UNDEFINED
            yield _stamp(msg, t_us[k]), "/vehicle/mode", msg

    def logs(self) -> Iterator[Entry]:
        texts = list(self.ulog.logged_messages)
        for tagged in self.ulog.logged_messages_tagged.values():
            texts += tagged
        for text in texts:
            level = _LOG_LEVELS.get(int(text.log_level), 0)
            msg = m.Log(level=level, message=text.message, name="px4")  # type: ignore[arg-type]
            t_ns = int(text.timestamp) * 1000
            msg.timestamp.FromNanoseconds(t_ns)
            yield t_ns, "/log", msg

    def generic(self) -> Iterator[Entry]:
        for data in self.ulog.data_list:
            if (data.name, data.multi_id) in self.used:
                continue
            topic = PX4_PREFIX + data.name + (f"/{data.multi_id}" if data.multi_id else "")
            names = list(data.data)
            columns = np.column_stack([np.asarray(data.data[n], dtype=float) for n in names])
            for k, t_us in enumerate(data.data["timestamp"]):
                msg = m.Px4Message(px4_topic=data.name, multi_id=data.multi_id)
                msg.fields.update(zip(names, columns[k].tolist(), strict=True))
                yield _stamp(msg, t_us), topic, msg

    # --- metadata ----------------------------------------------------------------------------------
    def metadata(self, log: UlogFile) -> dict[str, dict[str, str]]:
        u = self.ulog
        dropouts_ms = sum(d.duration for d in u.dropouts)
        ulog_record = {
            "source": str(log.path),
            "size_bytes": str(log.check.size_bytes),
            "reader": f"pyulog {version('pyulog')}",
            "start_timestamp_us": str(u.start_timestamp),
            "last_timestamp_us": str(u.last_timestamp),
            "dropouts": f"{len(u.dropouts)} ({dropouts_ms} ms)",
            "mapped": ", ".join(sorted(name for name, _ in self.used)),
            "notes": "; ".join(self.notes),
        }
        info = {str(k): _text(v) for k, v in u.msg_info_dict.items()}
        for key, values in u.msg_info_multiple_dict.items():
            info[str(key)] = json.dumps([[_text(v) for v in row] for row in values])
        params = {str(k): _text(v) for k, v in u.initial_parameters.items()}
        changed = {f"{t_us} {name}": _text(value) for t_us, name, value in u.changed_parameters}
        return {"ulog": ulog_record, "ulog_info": info, "ulog_parameters": params, "ulog_changed_parameters": changed}


def _text(value: object) -> str:
    if isinstance(value, bytes | bytearray):
        return value.hex()
    return str(value)
