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

The link itself (opening it, the heartbeat, the wait for the autopilot, reads by name and writes
confirmed by their echo) is the bench's one :class:`~.mavlink_session.MavlinkSession`; this module
adds the whole-table operations. Values are decoded as PX4 encodes them (bytewise INT32, see
:mod:`.param_codec`). Every wait has a deadline; a vehicle that is not there raises
:class:`bench.errors.DeviceTimeout`. The MAVLink 2 dialect is handed to pymavlink per connection;
the process environment is left alone.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from types import TracebackType

from bench.devices.vehicle.mavlink_session import (
    ECHO_TIMEOUT_S,
    RETRIES,
    Identity,
    MavlinkSession,
    Progress,
    SessionClient,
)
from bench.devices.vehicle.params_file import ParamEntry

#: system 255, MAV_COMP_ID_MISSIONPLANNER, MAV_TYPE_GENERIC: not a GCS (see the module docstring)
IDENTITY = Identity(system=255, component=190, mav_type=0)


@dataclass
class PushReport:
    """What a push did: confirmed names, and failures name -> reason."""

    confirmed: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.failed


class ParamClient(SessionClient):
    """A pymavlink session with one vehicle's autopilot for the parameter protocol."""

    @classmethod
    def connect(cls, connection: str = "udpin://0.0.0.0:14550", *, timeout_s: float = 10.0) -> ParamClient:
        """Open the link and wait (at most ``timeout_s``) for an autopilot's heartbeat."""
        return cls(MavlinkSession.open(connection, IDENTITY, timeout_s=timeout_s))

    def __enter__(self) -> ParamClient:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    # --- the operations ----------------------------------------------------------------------
    def get(self, name: str, *, timeout_s: float = ECHO_TIMEOUT_S, retries: int = RETRIES) -> ParamEntry | None:
        """One parameter by name, or None when the vehicle does not answer (unknown name)."""
        return self.session.read_param(name, timeout_s=timeout_s, retries=retries)

    def pull(
        self, *, timeout_s: float = 60.0, gap_s: float = 1.0, progress: Progress | None = None
    ) -> list[ParamEntry]:
        """Every parameter, in index order (PARAM_REQUEST_LIST, then missing indices one by one).

        ``gap_s`` of silence in the stream triggers the re-requests; the whole pull must finish
        within ``timeout_s`` (DeviceTimeout otherwise, saying how many arrived).
        """
        return self.session.read_param_list(timeout_s=timeout_s, gap_s=gap_s, progress=progress)

    def push(
        self,
        entries: Iterable[ParamEntry],
        *,
        timeout_s: float = ECHO_TIMEOUT_S,
        retries: int = RETRIES,
        progress: Progress | None = None,
    ) -> PushReport:
        """Set each parameter and confirm it by the PARAM_VALUE echo (same name, type and value).

        A parameter is retried ``retries`` times when no echo comes within ``timeout_s``; an echo
        with another value means the vehicle refused it (out of range), and it is not retried
        (:meth:`.MavlinkSession.start_write` has the rules).
        """
        todo = list(entries)
        report = PushReport()
        for n, entry in enumerate(todo, start=1):
            result = self.session.write_param(entry, timeout_s=timeout_s, retries=retries)
            if result.failure is None:
                report.confirmed.append(entry.name)
            else:
                report.failed[entry.name] = result.failure
            if progress is not None:
                progress(n, len(todo))
        return report
