"""One pymavlink session with one PX4-like autopilot: the part every MAVLink client of the bench shares.

Two clients stand on it: :class:`~.param_client.ParamClient` (``bench params``: blocking get, pull
and push) and :class:`~.companion_link.CompanionLink` (the companion computer: non-blocking streams
and pushes). A :class:`MavlinkSession`

- opens the link (:func:`open_connection`: a connection string of :mod:`bench.devices.uri`,
  MAVLink 2 with the bench's dialect, given to this connection only);
- speaks as one :class:`Identity` (source system and component, the MAV_TYPE of its HEARTBEAT) and
  sends that HEARTBEAT every :data:`HEARTBEAT_PERIOD_S` while it is used, waiting or not;
- waits for the autopilot (:meth:`MavlinkSession.open`): the first HEARTBEAT of component 1 whose
  autopilot is not MAV_AUTOPILOT_INVALID, or :class:`~bench.errors.DeviceTimeout`;
- keeps to that autopilot: messages of other systems and components are dropped before anyone sees
  them, and the autopilot's heartbeats keep :attr:`~MavlinkSession.armed` and
  :attr:`~MavlinkSession.heartbeat_age_s` up to date;
- asks stream rates (:meth:`~MavlinkSession.set_message_interval`, MAV_CMD_SET_MESSAGE_INTERVAL 511,
  confirmed by its COMMAND_ACK);
- reads a parameter by name (:meth:`~MavlinkSession.read_param`, PARAM_REQUEST_READ -> PARAM_VALUE);
- writes parameters confirmed by their PARAM_VALUE echo, blocking (:meth:`~MavlinkSession.write_param`)
  or not (:meth:`~MavlinkSession.start_write`, settled as :meth:`~MavlinkSession.drain` sees the
  echoes, collected with :meth:`~MavlinkSession.take_writes`), by the same rules for both.

The parameter write follows the MAVLink parameter protocol (mavlink.io, services/parameter,
"Write Parameters"): the autopilot answers every PARAM_SET by broadcasting PARAM_VALUE, "even if the
write operation fails", then with the unchanged value; the sender re-sends PARAM_SET when no
PARAM_VALUE comes within its timeout. PX4 does exactly this in ``MavlinkParametersManager::
handle_message`` (``src/modules/mavlink/mavlink_parameters.cpp``): for a known name of the right
type ``param_set(...)`` then ``send_param(...)``, "according to the mavlink spec we should always
acknowledge a write operation"; an unknown name gets no PARAM_VALUE (newer versions send
PARAM_ERROR), nor does a type mismatch. Values travel as PX4 encodes them, INT32 bytewise in the
float (:mod:`.param_codec`), and are compared as the vehicle stores them.

Every wait has a deadline on the session's clock (``time.monotonic`` unless given); pymavlink's own
timeouts are only ever the remainder of one.
"""

from __future__ import annotations

import contextlib
import io
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from pymavlink import mavutil

from bench.devices.uri import MAVLINK_SCHEMES
from bench.devices.uri import parse as parse_uri
from bench.devices.vehicle import param_codec
from bench.devices.vehicle.mavlink_dialect import mavlink
from bench.devices.vehicle.params_file import ParamEntry, make_entry
from bench.errors import DeviceError, DeviceTimeout, ParamError

#: MAV_COMP_ID_AUTOPILOT1: the flight controller of a system (MAVSDK takes only it for the autopilot)
AUTOPILOT_COMPONENT = 1
MAV_AUTOPILOT_INVALID = 8
#: HEARTBEAT.base_mode bit of an armed vehicle
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_RESULT_ACCEPTED = 0
MAV_RESULT_IN_PROGRESS = 5
#: the MAVLink heartbeat protocol leaves the rate to the channel; 1 Hz is what PX4, QGC and MAVSDK use
HEARTBEAT_PERIOD_S = 1.0
#: a parameter write: seconds per try, and tries after the first (MAVSDK: 0.5 s, 3 retries for a command)
ECHO_TIMEOUT_S = 0.5
RETRIES = 3
#: a PARAM_VALUE answering a read by name carries this index (uint16 -1)
INDEX_BY_NAME = 65535
#: PARAM_REQUEST_READs by index sent at once for the gaps of a list read
GAP_REQUESTS = 20

#: progress(done, total) of a long read
Progress = Callable[[int, int], None]
#: the shortest wait of one receive (so a due heartbeat or re-send is never more than this late)
_MIN_WAIT_S = 0.001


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


@dataclass(frozen=True)
class Identity:
    """Who a session is on the link: its source ids and the MAV_TYPE its HEARTBEAT announces.

    The heartbeat's autopilot field is always MAV_AUTOPILOT_INVALID: the heartbeat protocol
    (mavlink.io, services/heartbeat, "Component Identity") asks it of every component that is not
    a flight controller, and that is how a client tells the autopilot from the rest.
    """

    system: int
    component: int
    mav_type: int


@dataclass(frozen=True)
class ParamWrite:
    """How one parameter write ended: confirmed by its echo, or why not."""

    name: str
    value: float
    param_type: int
    #: None when a PARAM_VALUE echo carried the value; otherwise why not, one line
    failure: str | None = None

    @property
    def confirmed(self) -> bool:
        return self.failure is None


@dataclass
class _Pending:
    """A PARAM_SET sent and not yet settled."""

    name: str
    value: float
    param_type: int
    timeout_s: float
    retries: int
    sent_s: float = 0.0
    tries: int = 0
    #: an echo with another value came: settled as refused when this try times out, unless ours follows
    refused: str | None = None


def param_entry(msg: Any) -> ParamEntry:
    """The :class:`ParamEntry` a PARAM_VALUE carries, decoded as PX4 encodes it (ParamError for a type PX4 lacks)."""
    name = str(msg.param_id)
    if msg.param_type not in param_codec.SUPPORTED_TYPES:
        raise ParamError(f"{name}: MAV_PARAM_TYPE {msg.param_type} is not PX4's INT32 or REAL32")
    return make_entry(name, param_codec.decode(float(msg.param_value), int(msg.param_type)), int(msg.param_type))


def message_id(name: str) -> int:
    """The MAVLink message id of ``name`` (``"ATTITUDE"`` -> 30) in the bench's dialect."""
    msg_id = getattr(mavlink, "MAVLINK_MSG_ID_" + name, None)
    if not isinstance(msg_id, int):
        raise ValueError(f"no MAVLink message {name!r} in the bench's dialect")
    return msg_id


class MavlinkSession:
    """A pymavlink session of one :class:`Identity` with one autopilot. Build it with :meth:`open`."""

    def __init__(
        self, connection: str, conn: Any, identity: Identity, *, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.connection = connection
        self.identity = identity
        self._conn = conn
        self._clock = clock
        #: the autopilot's system id (0 until its heartbeat came)
        self.target_system = 0
        #: whether the autopilot's last heartbeat said armed
        self.armed = False
        #: when the autopilot's last heartbeat came, on the session's clock
        self.last_heartbeat_s = -math.inf
        self._next_heartbeat_s = -math.inf
        self._pending: dict[str, _Pending] = {}
        self._settled: list[ParamWrite] = []

    @classmethod
    def open(
        cls,
        connection: str,
        identity: Identity,
        *,
        timeout_s: float = 10.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> MavlinkSession:
        """Open the link and wait (at most ``timeout_s``) for an autopilot's heartbeat; the link is
        closed again if none comes (DeviceTimeout) or anything else goes wrong."""
        conn = open_connection(connection, identity.system, identity.component, timeout_s=timeout_s)
        session = cls(connection, conn, identity, clock=clock)
        try:
            session.wait_autopilot(timeout_s)
        except BaseException:
            session.close()
            raise
        return session

    def close(self) -> None:
        """Close the link."""
        self._conn.close()

    @property
    def wire_protocol(self) -> str:
        """The MAVLink version this session sends ("2.0")."""
        return str(self._conn.WIRE_PROTOCOL_VERSION)

    def now(self) -> float:
        """The session's clock (s): what its deadlines are measured on."""
        return self._clock()

    @property
    def heartbeat_age_s(self) -> float:
        """Seconds since the autopilot's last heartbeat (inf before the first)."""
        return self._clock() - self.last_heartbeat_s

    # --- the heartbeat and the autopilot ------------------------------------------------------
    def heartbeat(self) -> None:
        """Send our HEARTBEAT if one is due (every :data:`HEARTBEAT_PERIOD_S`).

        The heartbeat protocol wants components to broadcast it "even when not commanding the
        remote system"; on a ``udpin`` link it is also how the autopilot learns where we are.
        PX4 takes it for its link partner (``MavlinkReceiver::handle_message_heartbeat``,
        ``src/modules/mavlink/mavlink_receiver.cpp``) only from a MAV_TYPE_GCS of another system or a
        MAV_TYPE_ONBOARD_CONTROLLER of its own: the identity decides which, if either, we are.
        """
        now = self._clock()
        if now >= self._next_heartbeat_s:
            self._conn.mav.heartbeat_send(self.identity.mav_type, MAV_AUTOPILOT_INVALID, 0, 0, 0)
            self._next_heartbeat_s = now + HEARTBEAT_PERIOD_S

    def wait_autopilot(self, timeout_s: float) -> None:
        """Wait for the first autopilot heartbeat (component 1, autopilot not INVALID) and keep to its system."""
        deadline = self._clock() + timeout_s
        while self.target_system == 0:
            if self._clock() >= deadline:
                raise DeviceTimeout(f"no autopilot heartbeat on {self.connection} within {timeout_s:g} s")
            self._receive(deadline)

    def _note(self, msg: Any) -> bool:
        """Keep what the session tracks of ``msg``; True if it comes from the target autopilot."""
        if msg.get_srcComponent() != AUTOPILOT_COMPONENT:
            return False
        kind = msg.get_type()
        if self.target_system == 0:
            if kind != "HEARTBEAT" or msg.autopilot == MAV_AUTOPILOT_INVALID or msg.get_srcSystem() == 0:
                return False
            self.target_system = int(msg.get_srcSystem())
        elif msg.get_srcSystem() != self.target_system:
            return False
        if kind == "HEARTBEAT":
            self.last_heartbeat_s = self._clock()
            self.armed = bool(msg.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
        elif kind == "PARAM_VALUE":
            self._on_param_value(msg)
        return True

    # --- receiving ----------------------------------------------------------------------------
    def _receive(self, deadline_s: float) -> Any | None:
        """Wait until ``deadline_s`` at most for one message: it, if it is the autopilot's, else None.

        The wait is cut short when our heartbeat or a parameter re-send falls due, so both keep
        their pace however long the caller waits.
        """
        self.heartbeat()
        self._service_writes()
        now = self._clock()
        wake_s = min(deadline_s, self._next_heartbeat_s, self._next_write_due_s())
        msg = self._conn.recv_match(blocking=True, timeout=max(wake_s - now, _MIN_WAIT_S))
        if msg is None or not self._note(msg):
            return None
        return msg

    def recv(self, types: Sequence[str], deadline_s: float) -> Any | None:
        """The autopilot's next message of ``types``, or None at ``deadline_s`` (session clock).

        Messages of other types are noted (heartbeats, parameter echoes) and dropped.
        """
        while self._clock() < deadline_s:
            msg = self._receive(deadline_s)
            if msg is not None and msg.get_type() in types:
                return msg
        return None

    def drain(self) -> list[Any]:
        """Every message of the autopilot received since the last call, without waiting.

        Also sends what is due: our heartbeat and the re-sends of unconfirmed parameter writes.
        """
        self.heartbeat()
        out = []
        while (msg := self._conn.recv_match(blocking=False)) is not None:
            if self._note(msg):
                out.append(msg)
        self._service_writes()
        return out

    # --- stream rates -------------------------------------------------------------------------
    def set_message_interval(
        self, message: str, rate_hz: float | None, *, timeout_s: float = ECHO_TIMEOUT_S, retries: int = 2
    ) -> int | None:
        """Ask the autopilot to stream ``message`` at ``rate_hz`` (0: stop it; None: its default rate).

        MAV_CMD_SET_MESSAGE_INTERVAL (511): param 1 the message id, param 2 the interval in
        microseconds (-1 stops the stream, 0 restores the default), param 7 the response target
        (0: the requester). PX4 applies it in ``MavlinkReceiver::set_message_interval`` on the link
        the command came in on. Sent again with the confirmation field counting up (the command
        protocol's re-send) until a COMMAND_ACK comes; returns its MAV_RESULT (0 ACCEPTED, 2 DENIED,
        3 UNSUPPORTED, ...) or None when none came after ``retries`` re-sends.
        """
        msg_id = message_id(message)
        if rate_hz is None:
            interval_us = 0.0
        elif not math.isfinite(rate_hz) or rate_hz < 0:
            raise ValueError(f"{message}: rate {rate_hz!r} Hz must be a finite number >= 0 (or None)")
        else:
            interval_us = -1.0 if rate_hz == 0 else 1e6 / rate_hz
        return self.command(
            MAV_CMD_SET_MESSAGE_INTERVAL, (float(msg_id), interval_us), timeout_s=timeout_s, retries=retries
        )

    def command(
        self, command: int, params: Sequence[float] = (), *, timeout_s: float = ECHO_TIMEOUT_S, retries: int = 2
    ) -> int | None:
        """Send COMMAND_LONG ``command`` (``params``: param 1 onwards, the rest 0) to the autopilot,
        again with the confirmation field counting up (the command protocol's re-send) until its
        COMMAND_ACK comes; its MAV_RESULT, or None when none came after ``retries`` re-sends."""
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        for confirmation in range(retries + 1):
            self._conn.mav.command_long_send(self.target_system, AUTOPILOT_COMPONENT, command, confirmation, *p)
            deadline = self._clock() + timeout_s
            while (ack := self.recv(["COMMAND_ACK"], deadline)) is not None:
                ours = ack.command == command and self._for_us(ack)
                if ours and ack.result != MAV_RESULT_IN_PROGRESS:
                    return int(ack.result)
        return None

    def _for_us(self, ack: Any) -> bool:
        """A COMMAND_ACK addressed to this session (0: to anyone; MAVLink 1 acks carry no target)."""
        system, component = getattr(ack, "target_system", 0), getattr(ack, "target_component", 0)
        return system in (0, self.identity.system) and component in (0, self.identity.component)

    # --- reading parameters -------------------------------------------------------------------
    def request_param(self, *, name: str = "", index: int = -1) -> None:
        """Send PARAM_REQUEST_READ, by name (``index`` -1) or by index."""
        self._conn.mav.param_request_read_send(self.target_system, AUTOPILOT_COMPONENT, name.encode("ascii"), index)

    def request_param_list(self) -> None:
        """Send PARAM_REQUEST_LIST: the autopilot then streams every PARAM_VALUE."""
        self._conn.mav.param_request_list_send(self.target_system, AUTOPILOT_COMPONENT)

    def read_param(self, name: str, *, timeout_s: float = ECHO_TIMEOUT_S, retries: int = RETRIES) -> ParamEntry | None:
        """One parameter by name, or None when the autopilot does not answer (PX4: an unknown name).

        PARAM_REQUEST_READ with param_index -1 names the parameter by ``param_id``; the answer is a
        PARAM_VALUE with that id. Asked again every ``timeout_s``, ``retries`` times.
        """
        for _ in range(retries + 1):
            self.request_param(name=name)
            deadline = self._clock() + timeout_s
            while (msg := self.recv(["PARAM_VALUE"], deadline)) is not None:
                if str(msg.param_id) == name:
                    return param_entry(msg)
        return None

    def read_param_list(
        self, *, timeout_s: float = 60.0, gap_s: float = 1.0, progress: Progress | None = None
    ) -> list[ParamEntry]:
        """Every parameter, in index order (PARAM_REQUEST_LIST, then missing indices one by one).

        ``gap_s`` of silence in the stream triggers the re-requests; the whole read must finish
        within ``timeout_s`` (DeviceTimeout otherwise, saying how many arrived).
        """
        deadline = self.now() + timeout_s
        by_index: dict[int, ParamEntry] = {}
        count: int | None = None
        self.request_param_list()
        while count is None or len(by_index) < count:
            gap_deadline = min(deadline, self.now() + gap_s)
            msg = self.recv(["PARAM_VALUE"], gap_deadline)
            if msg is None:
                if self.now() >= deadline:
                    got = f"{len(by_index)} of {count}" if count is not None else "none"
                    raise DeviceTimeout(
                        f"parameter list from {self.connection} incomplete after {timeout_s:g} s ({got} received)"
                    )
                if count is None:
                    self.request_param_list()
                else:
                    for index in [i for i in range(count) if i not in by_index][:GAP_REQUESTS]:
                        self.request_param(index=index)
                continue
            if count is None:
                count = int(msg.param_count)
            if msg.param_index != INDEX_BY_NAME and 0 <= msg.param_index < count:
                if msg.param_index not in by_index and progress is not None:
                    progress(len(by_index) + 1, count)
                by_index[msg.param_index] = param_entry(msg)
        return [by_index[i] for i in range(count)]

    # --- writing parameters -------------------------------------------------------------------
    def start_write(
        self, name: str, value: float, param_type: int, *, timeout_s: float = ECHO_TIMEOUT_S, retries: int = RETRIES
    ) -> None:
        """Send PARAM_SET now and return; the outcome comes out of :meth:`take_writes` once settled.

        A write of a name already pending replaces it (the newer value is the one that counts).
        Settled as: confirmed, when a PARAM_VALUE echo of the name carries the value (compared at the
        type's precision); refused, when the echo carries another value and ours does not follow
        before the try times out (not re-sent: the vehicle has answered); a type mismatch at once;
        and "no echo" after ``retries`` re-sends at ``timeout_s`` intervals went unanswered.
        """
        if param_type not in param_codec.SUPPORTED_TYPES:
            raise ParamError(f"{name}: MAV_PARAM_TYPE {param_type} is not PX4's INT32 (6) or REAL32 (9)")
        pending = _Pending(name, float(value), param_type, timeout_s, retries)
        self._pending[name] = pending
        self._send_param_set(pending)

    def write_param(
        self, entry: ParamEntry, *, timeout_s: float = ECHO_TIMEOUT_S, retries: int = RETRIES
    ) -> ParamWrite:
        """Set one parameter and wait until its echo settles it (:meth:`start_write`'s rules)."""
        self.start_write(entry.name, entry.value, entry.type, timeout_s=timeout_s, retries=retries)
        # the rules settle every write within (retries + 1) tries; the deadline only guards them
        deadline = self._clock() + (retries + 1) * timeout_s + 1.0
        while True:
            for i, done in enumerate(self._settled):
                if done.name == entry.name:
                    return self._settled.pop(i)
            if self._clock() >= deadline:
                raise DeviceTimeout(f"{self.connection}: the write of {entry.name} did not settle")
            self._receive(deadline)

    def take_writes(self) -> list[ParamWrite]:
        """The writes of :meth:`start_write` settled since the last call."""
        out, self._settled = self._settled, []
        return out

    @property
    def pending_writes(self) -> int:
        """Writes sent and not settled yet."""
        return len(self._pending)

    def _send_param_set(self, p: _Pending) -> None:
        wire = param_codec.encode(p.value, p.param_type)
        self._conn.mav.param_set_send(
            self.target_system, AUTOPILOT_COMPONENT, p.name.encode("ascii"), wire, p.param_type
        )
        p.sent_s, p.tries = self._clock(), p.tries + 1

    def _on_param_value(self, msg: Any) -> None:
        p = self._pending.get(str(msg.param_id))
        if p is None:
            return
        if msg.param_type != p.param_type:
            self._settle(p, f"the vehicle has it as type {msg.param_type}, not {p.param_type}")
            return
        echoed = param_codec.decode(float(msg.param_value), p.param_type)
        if param_codec.same_value(echoed, p.value, p.param_type):
            self._settle(p, None)
        else:
            # a PARAM_VALUE of this name may be one already on its way (a list in progress, another
            # client's write, a value the firmware derived): ours may still follow within the try
            p.refused = f"refused: the vehicle kept {echoed:g}"

    def _service_writes(self) -> None:
        now = self._clock()
        for p in list(self._pending.values()):
            if now - p.sent_s < p.timeout_s:
                continue
            if p.refused is not None:
                self._settle(p, p.refused)
            elif p.tries > p.retries:
                self._settle(p, f"no echo after {p.tries} tries (unknown to the vehicle?)")
            else:
                self._send_param_set(p)

    def _next_write_due_s(self) -> float:
        return min((p.sent_s + p.timeout_s for p in self._pending.values()), default=math.inf)

    def _settle(self, p: _Pending, failure: str | None) -> None:
        del self._pending[p.name]
        self._settled.append(ParamWrite(p.name, p.value, p.param_type, failure))


class SessionClient:
    """What every client of one :class:`MavlinkSession` shows of it (the parameter client, the
    companion's link): the connection, the autopilot's system id and armed flag, and ``close``."""

    def __init__(self, session: MavlinkSession) -> None:
        self.session = session

    def close(self) -> None:
        """Close the link."""
        self.session.close()

    @property
    def connection(self) -> str:
        return self.session.connection

    @property
    def target_system(self) -> int:
        """The autopilot's system id."""
        return self.session.target_system

    @property
    def armed(self) -> bool:
        """Whether the autopilot's last heartbeat said armed."""
        return self.session.armed
