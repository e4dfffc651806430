"""The companion computer's link with the flight controller, on the bench's one MAVLink session.

What it reads and sets for the companion (:mod:`bench.companion`): as a companion computer it is
the flight controller's own system (1) with component 191 (MAV_COMP_ID_ONBOARD_COMPUTER) and a
MAV_TYPE_ONBOARD_CONTROLLER heartbeat each second (PX4 takes exactly that for its onboard partner;
system 255 would be a ground station). At connect it reads the flight controller's whole parameter
list (PARAM_REQUEST_LIST): the names it has (:attr:`CompanionLink.param_names`; the companion never
sends another, :meth:`CompanionLink.set_params` drops it), which firmware that is
(:attr:`CompanionLink.firmware`: ``modified`` when every ``MQ_*`` name of the model contract is
listed, else ``stock``) and CA_ROTORn_CT (thrust at full output per rotor). Then it asks the
streams it needs with SET_MESSAGE_INTERVAL: ACTUATOR_OUTPUT_STATUS (the four
normalised motor outputs u_i; thrust f_i = CA_ROTORn_CT u_i^2), ATTITUDE, LOCAL_POSITION_NED and
EXTENDED_SYS_STATE (landed state).

After connect nothing blocks: :meth:`CompanionLink.poll` drains what has arrived and returns a
:class:`~.flight_sample.FlightSample` when new motor outputs came in. Parameter pushes
(:meth:`CompanionLink.set_params`) are sent at once and settled later by their PARAM_VALUE echo
(:meth:`CompanionLink.take_echoes`); unconfirmed ones are re-sent after
:data:`~.mavlink_session.ECHO_TIMEOUT_S`, at most :data:`~.mavlink_session.RETRIES` times (the rules
are :meth:`.MavlinkSession.start_write`'s).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from typing import Any

from bench.devices.vehicle.firmware import Firmware, firmware_of
from bench.devices.vehicle.flight_sample import FlightSample, thrust_from_outputs
from bench.devices.vehicle.mavlink_session import Identity, MavlinkSession, SessionClient
from bench.devices.vehicle.params_file import ParamEntry
from bench.errors import DeviceError

#: system 1 (the flight controller's own), MAV_COMP_ID_ONBOARD_COMPUTER, MAV_TYPE_ONBOARD_CONTROLLER
IDENTITY = Identity(system=1, component=191, mav_type=18)
MAV_LANDED_STATE_IN_AIR = 2
#: the rates the companion asks for (Hz): the estimator samples the outputs at 50 Hz
STREAMS_HZ = {
    "ACTUATOR_OUTPUT_STATUS": 50.0,
    "ATTITUDE": 50.0,
    "LOCAL_POSITION_NED": 50.0,
    "EXTENDED_SYS_STATE": 5.0,
}
#: no autopilot heartbeat for this long: the link is lost
LINK_TIMEOUT_S = 2.0
#: MAV_RESULTs of SET_MESSAGE_INTERVAL that mean the stream will not come
_REFUSED = {1: "TEMPORARILY_REJECTED", 2: "DENIED", 3: "UNSUPPORTED", 4: "FAILED"}


class CompanionLink(SessionClient):
    """The companion's session with one flight controller. Build it with :meth:`connect`."""

    def __init__(self, session: MavlinkSession, *, clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__(session)
        self._clock = clock
        #: MAV_LANDED_STATE of the last EXTENDED_SYS_STATE (0 undefined, 1 on ground, 2 in air, ...)
        self.landed_state = 0
        self._attitude: Any = None
        self._position: Any = None
        #: CA_ROTORn_CT: thrust at full output per rotor (N), read at connect
        self.thrust_full_n: tuple[float, ...] = ()
        #: the flight controller's parameters as listed at connect (name -> entry)
        self.params: dict[str, ParamEntry] = {}
        #: pushes not sent because the flight controller does not list the name
        self.unlisted: list[str] = []

    @classmethod
    def connect(
        cls, connection: str, *, timeout_s: float = 10.0, clock: Callable[[], float] = time.monotonic
    ) -> CompanionLink:
        """Open the link, wait for the autopilot, read its parameter list and ask for the streams.

        DeviceTimeout when the autopilot or its whole parameter list does not come within
        ``timeout_s``; DeviceError when the autopilot refuses a stream, lacks a CA_ROTORn_CT or gives
        a thrust coefficient that is not one.
        """
        session = MavlinkSession.open(connection, IDENTITY, timeout_s=timeout_s, clock=clock)
        link = cls(session, clock=clock)
        try:
            link.params = {e.name: e for e in session.read_param_list(timeout_s=timeout_s)}
            link.thrust_full_n = tuple(link._thrust_coefficient(n) for n in range(4))
            for name, hz in STREAMS_HZ.items():
                result = session.set_message_interval(name, hz)
                # no ack at all is let pass (the stream may still come; poll() then waits for it)
                if result in _REFUSED:
                    raise DeviceError(
                        f"{connection}: the flight controller refused to stream {name} at {hz:g} Hz "
                        f"(MAV_RESULT_{_REFUSED[result]})"
                    )
        except BaseException:
            session.close()
            raise
        return link

    def _thrust_coefficient(self, rotor: int) -> float:
        name = f"CA_ROTOR{rotor}_CT"
        entry = self.params.get(name)
        if entry is None:
            raise DeviceError(f"{self.connection}: the flight controller lists no {name} (is it a PX4 multicopter?)")
        if not (math.isfinite(entry.value) and entry.value > 0):
            raise DeviceError(f"{self.connection}: {name} = {entry.value:g} N is not a thrust coefficient (> 0)")
        return entry.value

    @property
    def param_names(self) -> frozenset[str]:
        """The names the flight controller listed at connect."""
        return frozenset(self.params)

    @property
    def firmware(self) -> Firmware:
        """``modified`` when the flight controller lists the whole MQ_* model contract, else ``stock``."""
        return firmware_of(self.params)

    # --- state (the connection, target system and armed flag: SessionClient's) ----------------
    @property
    def last_heartbeat_s(self) -> float:
        """When the autopilot's last heartbeat came (the link's clock)."""
        return self.session.last_heartbeat_s

    @property
    def alive(self) -> bool:
        """An autopilot heartbeat within :data:`LINK_TIMEOUT_S`."""
        return self.session.heartbeat_age_s <= LINK_TIMEOUT_S

    def poll(self) -> FlightSample | None:
        """Drain the received messages; a sample when new motor outputs arrived (None otherwise)."""
        sample: FlightSample | None = None
        for msg in self.session.drain():
            kind = msg.get_type()
            if kind == "ATTITUDE":
                self._attitude = msg
            elif kind == "LOCAL_POSITION_NED":
                self._position = msg
            elif kind == "EXTENDED_SYS_STATE":
                self.landed_state = int(msg.landed_state)
            elif kind == "ACTUATOR_OUTPUT_STATUS":
                sample = self._sample(msg) or sample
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
            armed=self.armed,
        )

    # --- parameters ---------------------------------------------------------------------------
    def set_params(self, values: Mapping[str, float]) -> list[str]:
        """Send each value now, in the type the flight controller listed; the names it did not list
        are not sent (returned, and kept in :attr:`unlisted`). Confirmation comes through
        :meth:`take_echoes`."""
        dropped = [name for name in values if name not in self.params]
        self.unlisted.extend(dropped)
        for name, value in values.items():
            if name in self.params:
                self.session.start_write(name, float(value), self.params[name].type)
        return dropped

    def take_echoes(self) -> list[tuple[str, float, str]]:
        """(name, value, "ok" | "failed: ...") for every push settled since the last call."""
        return [
            (w.name, w.value, "ok" if w.failure is None else f"failed: {w.failure}") for w in self.session.take_writes()
        ]

    @property
    def unconfirmed(self) -> int:
        """Pushes sent and not settled yet."""
        return self.session.pending_writes
