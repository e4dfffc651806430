"""The MAVLink face of the simulated vehicle: PX4-like autopilot (sysid 1, compid 1) on UDP.

:class:`MavlinkServer` owns the endpoints and, each time :meth:`MavlinkServer.service` is
called (every millisecond by :mod:`bench.sim.sitl`), it

1. reads every queued frame of every endpoint and acts on it: GCS heartbeats, COMMAND_LONG /
   COMMAND_INT (acked to the sender), SET_POSITION_TARGET_LOCAL_NED, the parameter protocol,
   PING and TIMESYNC;
2. sends what is due: HEARTBEAT at 1 Hz of wall time (and at once on an arm or mode change),
   the telemetry streams of each endpoint (sim time), STATUSTEXT for the vehicle's events,
   PARAM_VALUEs of a PARAM_REQUEST_LIST in progress.

It never raises on input: bad frames are dropped by the endpoints, and a message that makes a
handler fail is logged and counted (:attr:`ServerStats.handler_errors`). All calls must come
from one thread (the sim loop), which also steps the vehicle. See ``docs/mavlink.md``.
"""

from __future__ import annotations

import logging
import math
import time
from collections import deque
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

from bench.devices.vehicle import param_codec
from bench.devices.vehicle.mavlink_dialect import mavlink as M
from bench.devices.vehicle.params_file import ParamEntry
from bench.sim.mavlink.commands import Command, CommandHandler, CommandOutcome
from bench.sim.mavlink.endpoint import UdpEndpoint
from bench.sim.mavlink.mission import MissionProtocol
from bench.sim.mavlink.param_table import ParamTable
from bench.sim.mavlink.telemetry import StreamSchedule, TelemetryPacker
from bench.telemetry.messages import MavlinkFrame

if TYPE_CHECKING:
    from bench.sim.vehicle.vehicle import SimVehicle

log = logging.getLogger(__name__)

HEARTBEAT_PERIOD_S = 1.0
#: sim seconds between checks for mode changes (-> heartbeat at once) and vehicle events (-> STATUSTEXT);
#: the commander changes modes on its own at 100 Hz, so this loses nothing
CHECK_PERIOD_S = 0.01
#: PARAM_VALUEs of a PARAM_REQUEST_LIST sent per endpoint per service call
PARAMS_PER_SERVICE = 10
#: at most one "setpoint rejected" STATUSTEXT per this many seconds
SETPOINT_WARNING_PERIOD_S = 2.0
STATUSTEXT_LEN = 50
MAVLINK_TOPIC = "/mavlink"

#: frames worth recording: commands, acks, parameters, text (not the telemetry streams)
RECORDED_TYPES = frozenset(
    {
        "COMMAND_LONG",
        "COMMAND_INT",
        "COMMAND_ACK",
        "PARAM_REQUEST_READ",
        "PARAM_REQUEST_LIST",
        "PARAM_SET",
        "PARAM_VALUE",
        "STATUSTEXT",
        "AUTOPILOT_VERSION",
        # the mission protocol (not MISSION_CURRENT / MISSION_ITEM_REACHED, which stream)
        "MISSION_COUNT",
        "MISSION_REQUEST_INT",
        "MISSION_REQUEST_LIST",
        "MISSION_ITEM_INT",
        "MISSION_ACK",
        "MISSION_CLEAR_ALL",
        "MISSION_SET_CURRENT",
    }
)


class FrameRecorder(Protocol):
    """What the server needs of a recorder: :class:`bench.telemetry.recorder.Recorder` fits."""

    def write(self, topic: str, msg: Any, log_time_ns: int | None = None) -> None: ...


@dataclass
class ServerStats:
    """Counters over the server's life."""

    commands: int = 0
    handler_errors: int = 0
    setpoints: int = 0
    setpoints_rejected: int = 0
    param_sets: int = 0
    record_errors: int = 0


@dataclass
class _Link:
    """Per-endpoint state: streams, a parameter list in progress, heartbeat timer."""

    endpoint: UdpEndpoint
    schedule: StreamSchedule = field(default_factory=StreamSchedule)
    param_queue: deque[int] = field(default_factory=deque)
    next_heartbeat_s: float = 0.0


class MavlinkServer:
    """The simulated autopilot's MAVLink interface over one or more UDP endpoints.

    :param vehicle: the simulated vehicle (stepped by the caller, in the same thread)
    :param endpoints: open endpoints; the server closes them in :meth:`close`
    :param params: the parameter store (its values are the vehicle's parameters)
    :param recorder: optional sink of :class:`MavlinkFrame` on topic ``/mavlink``
    :param wall_clock: monotonic seconds (heartbeat timing)
    """

    def __init__(
        self,
        vehicle: SimVehicle,
        endpoints: Sequence[UdpEndpoint],
        params: ParamTable,
        *,
        recorder: FrameRecorder | None = None,
        uid: int = 0x4D51,
        wall_clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.vehicle = vehicle
        self.params = params
        self.recorder = recorder
        self.stats = ServerStats()
        self._clock = wall_clock
        self._links = [_Link(ep) for ep in endpoints]
        self.packer = TelemetryPacker(vehicle.home_lat_lon_alt, params=vehicle.params, uid=uid)
        self.commands = CommandHandler(vehicle, self.packer)
        self._last_mode: tuple[bool, int, int] | None = None
        self._next_check_s = -1.0
        self._state: Any = None
        self._next_setpoint_warning_s = 0.0
        self._statustext_id = 0
        self._dispatch: dict[str, Callable[[_Link, Any], None]] = {
            "HEARTBEAT": self._on_heartbeat,
            "COMMAND_LONG": self._on_command,
            "COMMAND_INT": self._on_command,
            "SET_POSITION_TARGET_LOCAL_NED": self._on_setpoint,
            "PARAM_REQUEST_READ": self._on_param_request_read,
            "PARAM_REQUEST_LIST": self._on_param_request_list,
            "PARAM_SET": self._on_param_set,
            "PING": self._on_ping,
            "TIMESYNC": self._on_timesync,
        }
        self.mission = MissionProtocol(
            vehicle,
            self.packer,
            send=self._send,
            broadcast=self.broadcast,
            statustext=self.statustext,
            clock=wall_clock,
        )
        self._dispatch.update(self.mission.handlers)

    @property
    def endpoints(self) -> list[UdpEndpoint]:
        """The endpoints served, in the order given."""
        return [link.endpoint for link in self._links]

    def fileno_list(self) -> list[int]:
        """Socket descriptors to wait on (``select``) between service calls."""
        return [link.endpoint.fileno() for link in self._links]

    # --- the service tick ----------------------------------------------------------------------
    def _snapshot(self) -> Any:
        """The vehicle's state, taken at most once per service call unless a handler changed it."""
        if self._state is None:
            self._state = self.vehicle.state
        return self._state

    def service(self, readable: Collection[int] | None = None) -> None:
        """Handle all received frames, then send everything that is due. Never raises on input.

        ``readable``: the descriptors a ``select`` on :meth:`fileno_list` found readable; the
        others are not read (a read of an empty socket is a system call that finds nothing).
        None reads every endpoint.
        """
        self._state = None
        handled = False
        for link in self._links:
            if readable is not None and link.endpoint.fileno() not in readable:
                continue
            for msg in link.endpoint.receive():
                handler = self._dispatch.get(msg.get_type())
                if handler is None:
                    continue
                handled = True
                self._record(MavlinkFrame.DIRECTION_RX, msg, bytes(msg.get_msgbuf()))
                try:
                    handler(link, msg)
                except Exception:
                    self.stats.handler_errors += 1
                    log.exception("MAVLink %s from %s failed", msg.get_type(), link.endpoint.address)
                self._state = None  # the handler may have changed the vehicle
        self._send_due(check_now=handled)

    def _send_due(self, *, check_now: bool) -> None:
        """Heartbeats, streams, parameter lists; the mode / event check after a message or every 10 ms."""
        now_wall = self._clock()
        now_sim = self.vehicle.time_s
        mode_changed = False
        if check_now or now_sim >= self._next_check_s:
            self._next_check_s = now_sim + CHECK_PERIOD_S
            state = self._snapshot()
            mode = (bool(state.armed), int(state.main_mode), int(state.sub_mode))
            mode_changed, self._last_mode = mode != self._last_mode, mode
            self.packer.integrate(state)
            self.packer.prearm_ok = self._prearm_ok(state)
            self._flush_events()
        self.mission.service(now_sim)
        for link in self._links:
            if link.endpoint.peer is None:
                continue
            if mode_changed or now_wall >= link.next_heartbeat_s:
                self._send(link, self.packer.heartbeat(self._snapshot()))
                link.next_heartbeat_s = now_wall + HEARTBEAT_PERIOD_S
            for msg_id in link.schedule.due(now_sim):
                msg = self.packer.build(msg_id, self._snapshot())
                if msg is not None:
                    self._send(link, msg)
            for _ in range(min(PARAMS_PER_SERVICE, len(link.param_queue))):
                self._send(link, self._param_value(link.param_queue.popleft()))

    def _prearm_ok(self, state: Any) -> bool:
        crit = self.vehicle.get_param("BAT_CRIT_THR")
        return state.crashed is None and (crit is None or state.battery_remaining > crit)

    # --- sending -------------------------------------------------------------------------------
    def _send(self, link: _Link, msg: Any) -> None:
        raw = link.endpoint.send(msg)
        if raw is not None:
            self._record(MavlinkFrame.DIRECTION_TX, msg, raw)

    def broadcast(self, msg: Any) -> None:
        """Send ``msg`` on every endpoint that has a peer."""
        for link in self._links:
            self._send(link, msg)

    def statustext(self, severity: int, text: str) -> None:
        """Broadcast STATUSTEXT; text longer than 50 characters goes in chunks (id, chunk_seq)."""
        data = text.encode("utf-8", "replace")
        chunks = [data[i : i + STATUSTEXT_LEN] for i in range(0, len(data), STATUSTEXT_LEN)] or [b""]
        if len(chunks) == 1:
            self.broadcast(M.MAVLink_statustext_message(severity, chunks[0], 0, 0))
            return
        self._statustext_id = self._statustext_id % 65535 + 1
        for seq, chunk in enumerate(chunks):
            self.broadcast(M.MAVLink_statustext_message(severity, chunk, self._statustext_id, seq))

    def _record(self, direction: MavlinkFrame.Direction, msg: Any, raw: bytes) -> None:
        if self.recorder is None or msg.get_type() not in RECORDED_TYPES:
            return
        frame = MavlinkFrame(
            direction=direction,
            msg_id=msg.get_msgId(),
            msg_name=msg.get_type(),
            sysid=msg.get_srcSystem(),
            compid=msg.get_srcComponent(),
            raw=raw,
        )
        frame.timestamp.FromNanoseconds(time.time_ns())
        try:
            self.recorder.write(MAVLINK_TOPIC, frame)
        except Exception:
            self.stats.record_errors += 1
            if self.stats.record_errors == 1:
                log.exception("recording MAVLink frames failed; the sim goes on without")

    # --- handlers ------------------------------------------------------------------------------
    @staticmethod
    def _for_us(target_system: int, target_component: int) -> bool:
        return target_system in (0, 1) and target_component in (0, 1)

    def _on_heartbeat(self, link: _Link, msg: Any) -> None:
        if msg.type == M.MAV_TYPE_GCS:
            self.vehicle.gcs_heartbeat()

    def _on_command(self, link: _Link, msg: Any) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            return
        self.stats.commands += 1
        cmd = Command.from_message(msg)
        try:
            outcome: CommandOutcome = self.commands.handle(cmd, link.schedule, self._snapshot())
        except Exception:
            self.stats.handler_errors += 1
            log.exception("MAV_CMD %d failed", cmd.command)
            outcome = CommandOutcome(M.MAV_RESULT_FAILED)
        self._send(
            link,
            M.MAVLink_command_ack_message(cmd.command, outcome.result, 0, 0, cmd.source_system, cmd.source_component),
        )
        for reply in outcome.replies:
            self._send(link, reply)
        events = self._flush_events()  # the vehicle's own texts, right after the ack
        if outcome.reason and outcome.reason not in events:
            self.statustext(M.MAV_SEVERITY_WARNING, outcome.reason)

    def _flush_events(self) -> list[str]:
        """Send the vehicle's queued events as STATUSTEXT; their texts."""
        events = self.vehicle.pop_events()
        for severity, text in events:
            self.statustext(severity, text)
        return [text for _severity, text in events]

    def _on_setpoint(self, link: _Link, msg: Any) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            return
        self.stats.setpoints += 1
        mask = int(msg.type_mask)
        if msg.coordinate_frame != M.MAV_FRAME_LOCAL_NED:
            self._reject_setpoint(f"offboard: frame {msg.coordinate_frame} unsupported, use LOCAL_NED (1)")
            return
        vel_ignored = mask & 0b111000 == 0b111000
        yaw = math.nan if mask & M.POSITION_TARGET_TYPEMASK_YAW_IGNORE else float(msg.yaw)
        ok = self.vehicle.set_position_setpoint(
            (float(msg.x), float(msg.y), float(msg.z)),
            yaw_rad=yaw,
            vel_ned_m_s=None if vel_ignored else (float(msg.vx), float(msg.vy), float(msg.vz)),
            type_mask=mask,
        )
        if not ok:
            self._reject_setpoint("offboard: setpoint rejected (not finite or beyond 10 km)")

    def _reject_setpoint(self, text: str) -> None:
        self.stats.setpoints_rejected += 1
        now_s = self.vehicle.time_s
        if now_s >= self._next_setpoint_warning_s:
            self._next_setpoint_warning_s = now_s + SETPOINT_WARNING_PERIOD_S
            self.statustext(M.MAV_SEVERITY_WARNING, text)

    def _on_ping(self, link: _Link, msg: Any) -> None:
        if msg.target_system == 0 and msg.target_component == 0:
            self._send(
                link, M.MAVLink_ping_message(msg.time_usec, msg.seq, msg.get_srcSystem(), msg.get_srcComponent())
            )

    def _on_timesync(self, link: _Link, msg: Any) -> None:
        if msg.tc1 == 0:
            self._send(link, M.MAVLink_timesync_message(time.monotonic_ns(), msg.ts1))

    # --- parameter protocol --------------------------------------------------------------------
    def _param_value(self, index: int) -> Any:
        entry = self.params.at(index)
        assert entry is not None
        return self._param_value_of(entry, index)

    def _param_value_of(self, entry: ParamEntry, index: int) -> Any:
        return M.MAVLink_param_value_message(
            entry.name.encode("ascii"), param_codec.encode(entry.value, entry.type), entry.type, len(self.params), index
        )

    def _on_param_request_read(self, link: _Link, msg: Any) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            return
        if msg.param_index >= 0:
            if self.params.at(msg.param_index) is not None:
                self._send(link, self._param_value(msg.param_index))
            return
        name = str(msg.param_id)
        if name in self.params:  # unknown names get no reply, as PX4
            self._send(link, self._param_value(self.params.index_of(name)))

    def _on_param_request_list(self, link: _Link, msg: Any) -> None:
        if self._for_us(msg.target_system, msg.target_component):
            link.param_queue = deque(range(len(self.params)))

    def _on_param_set(self, link: _Link, msg: Any) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            return
        name = str(msg.param_id)
        entry = self.params.get(name)
        if entry is None:
            # PX4 v1.14 (src/modules/mavlink/mavlink_parameters.cpp, PARAM_SET): an unknown name gets no
            # PARAM_VALUE, only this text at severity INFO (newer PX4 sends PARAM_ERROR instead)
            self.statustext(M.MAV_SEVERITY_INFO, f"[pm] unknown param: {name}")
            return
        index = self.params.index_of(name)
        if msg.param_type != entry.type:
            self.statustext(
                M.MAV_SEVERITY_WARNING,
                f"param {name}: type {msg.param_type} sent, it is {param_codec.TYPE_NAMES[entry.type]}",
            )
            self._send(link, self._param_value_of(entry, index))
            return
        value = param_codec.decode(msg.param_value, entry.type)
        if not param_codec.is_valid_value(value, entry.type) or (
            name in self.vehicle.params and not self.vehicle.set_param(name, value)
        ):
            why = self.vehicle.why_invalid(name, value) if name in self.vehicle.params else None
            self.statustext(M.MAV_SEVERITY_WARNING, f"param {name} rejected: {why or f'{value:g} is invalid'}")
            self._send(link, self._param_value_of(entry, index))
            return
        self.stats.param_sets += 1
        self.broadcast(self._param_value_of(self.params.set(name, value), index))
        for other in self._sync_from_vehicle():  # parameters the firmware derived from this one
            self.broadcast(self._param_value(other))

    def _sync_from_vehicle(self) -> list[int]:
        """Copy values the vehicle changed on its own (derived geometry) into the table; their indices."""
        changed = []
        for name, value in self.vehicle.params.items():
            entry = self.params.get(name)
            if entry is not None and not param_codec.same_value(entry.value, value, entry.type):
                self.params.set(name, value)
                changed.append(self.params.index_of(name))
        return changed

    def close(self) -> None:
        """Close every endpoint."""
        for link in self._links:
            link.endpoint.close()
