"""The companion's one MAVLink stack (pymavlink): what it reads from the flight controller and the
parameters it sets, confirmed by their echo.

As a companion computer it speaks MAVLink 2 as system 1's neighbour (system 255 would be a ground
station), component 191 (MAV_COMP_ID_ONBOARD_COMPUTER), sends a heartbeat each second (type
MAV_TYPE_ONBOARD_CONTROLLER) and asks the rates it needs with SET_MESSAGE_INTERVAL:
ACTUATOR_OUTPUT_STATUS (the four normalised motor outputs u_i; thrust f_i = CA_ROTORn_CT u_i^2),
ATTITUDE, LOCAL_POSITION_NED and EXTENDED_SYS_STATE (landed state).

Everything is non-blocking: :meth:`CompanionLink.poll` drains what has arrived and returns a
:class:`~bench.companion.samples.FlightSample` when a new output sample came in. Parameter pushes
(:meth:`CompanionLink.set_params`) are sent at once and confirmed later by the PARAM_VALUE echo
(:meth:`CompanionLink.take_echoes`); unconfirmed ones are re-sent after :data:`ECHO_TIMEOUT_S`, at
most :data:`RETRIES` times.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from bench.companion.samples import FlightSample, thrust_from_outputs
from bench.devices.vehicle import param_codec
from bench.devices.vehicle.mavlink_dialect import mavlink
from bench.devices.vehicle.mavlink_session import AUTOPILOT_COMPONENT, open_connection
from bench.errors import DeviceTimeout

SOURCE_SYSTEM = 1
SOURCE_COMPONENT = 191  # MAV_COMP_ID_ONBOARD_COMPUTER
MAV_TYPE_ONBOARD_CONTROLLER = 18
MAV_AUTOPILOT_INVALID = 8
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_LANDED_STATE_IN_AIR = 2
MAV_PARAM_TYPE_REAL32 = 9
#: the rates the companion asks for (Hz): the estimator samples the outputs at 50 Hz
STREAMS_HZ = {
    "ACTUATOR_OUTPUT_STATUS": 50.0,
    "ATTITUDE": 50.0,
    "LOCAL_POSITION_NED": 50.0,
    "EXTENDED_SYS_STATE": 5.0,
}
HEARTBEAT_PERIOD_S = 1.0
#: no autopilot heartbeat for this long: the link is lost
LINK_TIMEOUT_S = 2.0
ECHO_TIMEOUT_S = 0.5
RETRIES = 3


@dataclass
class _Pending:
    value: float
    sent_s: float
    tries: int


class CompanionLink:
    """A pymavlink session of the companion with one flight controller. Build it with :meth:`connect`."""

    def __init__(self, connection: str, conn: Any, target_system: int, clock: Callable[[], float]) -> None:
        self.connection = connection
        self._conn = conn
        self.target_system = target_system
        self._clock = clock
        self._next_heartbeat_s = 0.0
        self.last_heartbeat_s = clock()
        self.armed = False
        self.landed_state = 0
        self._attitude: Any = None
        self._position: Any = None
        self._pending: dict[str, _Pending] = {}
        self._echoes: list[tuple[str, float, str]] = []
        #: CA_ROTORn_CT: thrust at full output per rotor (N), read at connect
        self.thrust_full_n: tuple[float, ...] = ()

    @classmethod
    def connect(
        cls, connection: str, *, timeout_s: float = 10.0, clock: Callable[[], float] = time.monotonic
    ) -> CompanionLink:
        """Open the link, wait for the autopilot, read CA_ROTORn_CT and ask for the streams."""
        conn = open_connection(connection, SOURCE_SYSTEM, SOURCE_COMPONENT)
        link = cls(connection, conn, 0, clock)
        try:
            link._wait_autopilot(timeout_s)
            link.thrust_full_n = tuple(link._read_param(f"CA_ROTOR{n}_CT", timeout_s) for n in range(4))
            for name, hz in STREAMS_HZ.items():
                msg_id = int(getattr(mavlink, "MAVLINK_MSG_ID_" + name))
                conn.mav.command_long_send(
                    link.target_system,
                    AUTOPILOT_COMPONENT,
                    MAV_CMD_SET_MESSAGE_INTERVAL,
                    0,
                    msg_id,
                    1e6 / hz,
                    0,
                    0,
                    0,
                    0,
                    0,
                )
        except BaseException:
            conn.close()
            raise
        return link

    def close(self) -> None:
        self._conn.close()

    # --- state --------------------------------------------------------------------------------
    @property
    def alive(self) -> bool:
        """An autopilot heartbeat within :data:`LINK_TIMEOUT_S`."""
        return self._clock() - self.last_heartbeat_s <= LINK_TIMEOUT_S

    def poll(self) -> FlightSample | None:
        """Drain the received messages; a sample when new motor outputs arrived (None otherwise)."""
        self._heartbeat()
        sample: FlightSample | None = None
        while (msg := self._conn.recv_match(blocking=False)) is not None:
            if msg.get_srcSystem() != self.target_system or msg.get_srcComponent() != AUTOPILOT_COMPONENT:
                continue
            kind = msg.get_type()
            if kind == "HEARTBEAT":
                self.last_heartbeat_s = self._clock()
                self.armed = bool(msg.base_mode & 128)
            elif kind == "ATTITUDE":
                self._attitude = msg
            elif kind == "LOCAL_POSITION_NED":
                self._position = msg
            elif kind == "EXTENDED_SYS_STATE":
                self.landed_state = int(msg.landed_state)
            elif kind == "PARAM_VALUE":
                self._on_param_value(msg)
            elif kind == "ACTUATOR_OUTPUT_STATUS":
                sample = self._sample(msg) or sample
        self._retry()
        return sample

    def _sample(self, msg: Any) -> FlightSample | None:
        att, pos = self._attitude, self._position
        if att is None or pos is None or len(self.thrust_full_n) != 4:
            return None
        return FlightSample(
            time_s=self._clock(),
            rotor_thrust_n=thrust_from_outputs([float(v) for v in msg.actuator[:4]], self.thrust_full_n),
            roll_rad=float(att.roll),
            pitch_rad=float(att.pitch),
            rates_body_rad_s=(float(att.rollspeed), float(att.pitchspeed), float(att.yawspeed)),
            vel_ned_m_s=(float(pos.vx), float(pos.vy), float(pos.vz)),
            airborne=self.armed and self.landed_state == MAV_LANDED_STATE_IN_AIR,
        )

    # --- parameters ---------------------------------------------------------------------------
    def set_params(self, values: Mapping[str, float]) -> None:
        """Send each value now (REAL32); confirmation comes through :meth:`take_echoes`."""
        now = self._clock()
        for name, value in values.items():
            self._send_param(name, float(value))
            self._pending[name] = _Pending(float(value), now, 1)

    def take_echoes(self) -> list[tuple[str, float, str]]:
        """(name, value, "ok" | "failed: ...") for every push settled since the last call."""
        out, self._echoes = self._echoes, []
        return out

    @property
    def unconfirmed(self) -> int:
        return len(self._pending)

    def _send_param(self, name: str, value: float) -> None:
        wire = param_codec.encode(value, MAV_PARAM_TYPE_REAL32)
        self._conn.mav.param_set_send(
            self.target_system, AUTOPILOT_COMPONENT, name.encode("ascii"), wire, MAV_PARAM_TYPE_REAL32
        )

    def _on_param_value(self, msg: Any) -> None:
        name = str(msg.param_id)
        pending = self._pending.get(name)
        if pending is None:
            return
        echoed = param_codec.decode(msg.param_value, msg.param_type)
        if param_codec.same_value(echoed, pending.value, MAV_PARAM_TYPE_REAL32):
            self._echoes.append((name, pending.value, "ok"))
        else:
            self._echoes.append((name, pending.value, f"failed: the flight controller kept {echoed:g}"))
        del self._pending[name]

    def _retry(self) -> None:
        now = self._clock()
        for name, p in list(self._pending.items()):
            if now - p.sent_s < ECHO_TIMEOUT_S:
                continue
            if p.tries > RETRIES:
                self._echoes.append((name, p.value, f"failed: no echo after {p.tries} tries"))
                del self._pending[name]
                continue
            self._send_param(name, p.value)
            p.sent_s, p.tries = now, p.tries + 1

    def _read_param(self, name: str, timeout_s: float) -> float:
        deadline = self._clock() + timeout_s
        next_ask = 0.0
        while self._clock() < deadline:
            if self._clock() >= next_ask:
                self._conn.mav.param_request_read_send(
                    self.target_system, AUTOPILOT_COMPONENT, name.encode("ascii"), -1
                )
                next_ask = self._clock() + 0.5
            msg = self._conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.1)
            if msg is not None and str(msg.param_id) == name:
                value = float(param_codec.decode(msg.param_value, msg.param_type))
                if math.isfinite(value) and value > 0:
                    return value
        raise DeviceTimeout(f"{self.connection}: the flight controller did not give {name} within {timeout_s:g} s")

    # --- housekeeping -------------------------------------------------------------------------
    def _heartbeat(self) -> None:
        now = self._clock()
        if now >= self._next_heartbeat_s:
            self._conn.mav.heartbeat_send(MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 0, 0, 0)
            self._next_heartbeat_s = now + HEARTBEAT_PERIOD_S

    def _wait_autopilot(self, timeout_s: float) -> None:
        deadline = self._clock() + timeout_s
        while self._clock() < deadline:
            self._heartbeat()
            msg = self._conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.2)
            if msg is not None and msg.autopilot != MAV_AUTOPILOT_INVALID:
                self.target_system = msg.get_srcSystem()
                self.last_heartbeat_s = self._clock()
                self.armed = bool(msg.base_mode & 128)
                return
        raise DeviceTimeout(f"no autopilot heartbeat on {self.connection} within {timeout_s:g} s")
