"""Pull, push and compare the parameters of any PX4-like vehicle over MAVLink (pymavlink).

::

    with ParamClient.connect("udpin://0.0.0.0:14550", timeout_s=10) as client:
        entries = client.pull(progress=lambda done, total: ...)
        report = client.push(read_params("firmware_params/morphing_quad.params"))

Connection strings (:mod:`bench.devices.uri`): ``udpin://HOST:PORT`` (listen, as QGroundControl
does on 14550), ``udpout://HOST:PORT``, ``tcp://HOST:PORT``, and serial ports
(``serial:///dev/ttyACM0?baud=57600``, or a bare ``/dev/ttyACM0``). The client
speaks MAVLink 2 as system 255, component 190 (MAV_COMP_ID_MISSIONPLANNER) and sends a
heartbeat of type MAV_TYPE_GENERIC each second, so a vehicle on a ``udpin`` link learns its
address but does not take it for a ground station (no data-link-loss failsafe when it leaves).

Values are decoded as PX4 encodes them (bytewise INT32, see :mod:`param_codec`). Every wait
has a deadline; a vehicle that is not there raises :class:`bench.errors.DeviceTimeout`.
The MAVLink 2 dialect is handed to pymavlink per connection; the process environment is left alone.
"""

from __future__ import annotations

import contextlib
import io
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from types import TracebackType
from typing import Any

from pymavlink import mavutil

from bench.devices.uri import MAVLINK_SCHEMES
from bench.devices.uri import parse as parse_uri
from bench.devices.vehicle import param_codec
from bench.devices.vehicle.mavlink_dialect import mavlink
from bench.devices.vehicle.params_file import ParamEntry, make_entry
from bench.errors import DeviceError, DeviceTimeout, ParamError

SOURCE_SYSTEM = 255
SOURCE_COMPONENT = 190  # MAV_COMP_ID_MISSIONPLANNER
AUTOPILOT_COMPONENT = 1
MAV_AUTOPILOT_INVALID = 8
#: the client's heartbeat type: not a GCS (see the module docstring)
MAV_TYPE_GENERIC = 0
HEARTBEAT_PERIOD_S = 1.0
#: a PARAM_VALUE answering a read by name carries this index (uint16 -1)
INDEX_BY_NAME = 65535

Progress = Callable[[int, int], None]


def mavutil_device(connection: str) -> tuple[str, int]:
    """(device string for ``mavutil.mavlink_connection``, baud) of a connection string."""
    return parse_uri(connection, allowed=MAVLINK_SCHEMES).mavutil_device()


def open_connection(connection: str, source_system: int, source_component: int, *, timeout_s: float = 10.0) -> Any:
    """A pymavlink connection speaking MAVLink 2 with the bench's dialect (DeviceError if it cannot open)."""
    device, baud = mavutil_device(connection)
    try:
        # pymavlink prints "... sleeping" on stdout between its TCP connection attempts: the
        # one line the user sees is ours, below
        with contextlib.redirect_stdout(io.StringIO()):
            conn = mavutil.mavlink_connection(
                device,
                baud=baud,
                source_system=source_system,
                source_component=source_component,
                autoreconnect=False,
                retries=max(1, int(timeout_s)),  # TCP: one try a second, within the timeout
            )
    except (OSError, ValueError) as exc:
        raise DeviceError(f"{connection}: cannot open the link ({exc})") from None
    # MAVLink 2 with the bench's dialect, given to this connection only: mavutil would pick its
    # version from the MAVLINK20 environment variable, for the whole process, and switch by
    # writing it on the first v2 frame. first_byte = False turns that auto-switch off.
    conn.mav = mavlink.MAVLink(conn, srcSystem=source_system, srcComponent=source_component)
    conn.mav.robust_parsing = True
    conn.WIRE_PROTOCOL_VERSION = "2.0"
    conn.first_byte = False
    return conn


@dataclass
class PushReport:
    """What a push did: confirmed names, and failures name -> reason."""

    confirmed: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.failed


class ParamClient:
    """A pymavlink session with one vehicle's autopilot for the parameter protocol."""

    def __init__(self, connection: str, conn: Any, target_system: int, armed: bool) -> None:
        self.connection = connection
        self._conn = conn
        self.target_system = target_system
        #: whether the vehicle's last heartbeat said armed
        self.armed = armed
        self._next_heartbeat_s = 0.0

    @classmethod
    def connect(cls, connection: str = "udpin://0.0.0.0:14550", *, timeout_s: float = 10.0) -> ParamClient:
        """Open the link and wait (at most ``timeout_s``) for an autopilot's heartbeat."""
        conn = open_connection(connection, SOURCE_SYSTEM, SOURCE_COMPONENT, timeout_s=timeout_s)
        client = cls(connection, conn, 0, False)
        try:
            client.target_system, client.armed = client._wait_autopilot(timeout_s)
        except BaseException:
            conn.close()
            raise
        return client

    def __enter__(self) -> ParamClient:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def close(self) -> None:
        """Close the link."""
        self._conn.close()

    # --- link housekeeping ------------------------------------------------------------------
    def _heartbeat(self) -> None:
        now = time.monotonic()
        if now >= self._next_heartbeat_s:
            self._conn.mav.heartbeat_send(MAV_TYPE_GENERIC, MAV_AUTOPILOT_INVALID, 0, 0, 0)
            self._next_heartbeat_s = now + HEARTBEAT_PERIOD_S

    def _recv(self, types: Sequence[str], deadline: float) -> Any | None:
        """The next message of ``types`` from the target autopilot, or None at ``deadline``."""
        while True:
            self._heartbeat()
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            msg = self._conn.recv_match(type=list(types), blocking=True, timeout=min(left, HEARTBEAT_PERIOD_S))
            if msg is None:
                continue
            if msg.get_srcComponent() != AUTOPILOT_COMPONENT:
                continue
            if self.target_system and msg.get_srcSystem() != self.target_system:
                continue
            if msg.get_type() == "HEARTBEAT":
                self.armed = bool(msg.base_mode & 128)  # MAV_MODE_FLAG_SAFETY_ARMED
            return msg

    def _wait_autopilot(self, timeout_s: float) -> tuple[int, bool]:
        deadline = time.monotonic() + timeout_s
        while True:
            msg = self._recv(["HEARTBEAT"], deadline)
            if msg is None:
                raise DeviceTimeout(f"no autopilot heartbeat on {self.connection} within {timeout_s:g} s")
            if msg.autopilot != MAV_AUTOPILOT_INVALID:
                return msg.get_srcSystem(), bool(msg.base_mode & 128)

    @staticmethod
    def _entry(msg: Any) -> ParamEntry:
        name = str(msg.param_id)
        if msg.param_type not in param_codec.SUPPORTED_TYPES:
            raise ParamError(f"{name}: MAV_PARAM_TYPE {msg.param_type} is not PX4's INT32 or REAL32")
        return make_entry(name, param_codec.decode(msg.param_value, msg.param_type), msg.param_type)

    def _request_read(self, *, name: str = "", index: int = -1) -> None:
        self._conn.mav.param_request_read_send(self.target_system, AUTOPILOT_COMPONENT, name.encode("ascii"), index)

    # --- the operations ----------------------------------------------------------------------
    def get(self, name: str, *, timeout_s: float = 0.5, retries: int = 3) -> ParamEntry | None:
        """One parameter by name, or None when the vehicle does not answer (unknown name)."""
        for _ in range(retries + 1):
            self._request_read(name=name)
            deadline = time.monotonic() + timeout_s
            while (msg := self._recv(["PARAM_VALUE"], deadline)) is not None:
                if str(msg.param_id) == name:
                    return self._entry(msg)
        return None

    def pull(
        self, *, timeout_s: float = 60.0, gap_s: float = 1.0, progress: Progress | None = None
    ) -> list[ParamEntry]:
        """Every parameter, in index order (PARAM_REQUEST_LIST, then missing indices one by one).

        ``gap_s`` of silence in the stream triggers the re-requests; the whole pull must finish
        within ``timeout_s`` (DeviceTimeout otherwise, saying how many arrived).
        """
        deadline = time.monotonic() + timeout_s
        by_index: dict[int, ParamEntry] = {}
        count: int | None = None
        self._conn.mav.param_request_list_send(self.target_system, AUTOPILOT_COMPONENT)
        while count is None or len(by_index) < count:
            gap_deadline = min(deadline, time.monotonic() + gap_s)
            msg = self._recv(["PARAM_VALUE"], gap_deadline)
            if msg is None:
                if time.monotonic() >= deadline:
                    got = f"{len(by_index)} of {count}" if count is not None else "none"
                    raise DeviceTimeout(
                        f"parameter list from {self.connection} incomplete after {timeout_s:g} s ({got} received)"
                    )
                if count is None:
                    self._conn.mav.param_request_list_send(self.target_system, AUTOPILOT_COMPONENT)
                else:
                    for index in [i for i in range(count) if i not in by_index][:20]:
                        self._request_read(index=index)
                continue
            if count is None:
                count = int(msg.param_count)
            if msg.param_index != INDEX_BY_NAME and 0 <= msg.param_index < count:
                if msg.param_index not in by_index and progress is not None:
                    progress(len(by_index) + 1, count)
                by_index[msg.param_index] = self._entry(msg)
        return [by_index[i] for i in range(count)]

    def push(
        self,
        entries: Iterable[ParamEntry],
        *,
        timeout_s: float = 0.5,
        retries: int = 3,
        progress: Progress | None = None,
    ) -> PushReport:
        """Set each parameter and confirm it by the PARAM_VALUE echo (same name, type and value).

        A parameter is retried ``retries`` times when no echo comes within ``timeout_s``; an echo
        with another value means the vehicle refused it (out of range), and it is not retried.
        """
        todo = list(entries)
        report = PushReport()
        for n, entry in enumerate(todo, start=1):
            reason = self._set_one(entry, timeout_s, retries)
            if reason is None:
                report.confirmed.append(entry.name)
            else:
                report.failed[entry.name] = reason
            if progress is not None:
                progress(n, len(todo))
        return report

    def _set_one(self, entry: ParamEntry, timeout_s: float, retries: int) -> str | None:
        """None when confirmed, else why not."""
        wire = param_codec.encode(entry.value, entry.type)
        for _ in range(retries + 1):
            self._conn.mav.param_set_send(
                self.target_system, AUTOPILOT_COMPONENT, entry.name.encode("ascii"), wire, entry.type
            )
            deadline = time.monotonic() + timeout_s
            kept: str | None = None  # an echo with another value: refused (unless ours follows)
            while (msg := self._recv(["PARAM_VALUE"], deadline)) is not None:
                if str(msg.param_id) != entry.name:
                    continue
                if msg.param_type != entry.type:
                    return f"the vehicle has it as type {msg.param_type}, not {entry.type}"
                echoed = param_codec.decode(msg.param_value, msg.param_type)
                if param_codec.same_value(echoed, entry.value, entry.type):
                    return None
                kept = f"refused: the vehicle kept {echoed:g}"
            if kept is not None:
                return kept
        return f"no echo after {retries + 1} tries (unknown to the vehicle?)"
