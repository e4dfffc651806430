"""One MAVLink 2 UDP endpoint of the simulated autopilot, as PX4's ``mavlink start -u/-o``.

``udpin://HOST:PORT`` binds HOST:PORT and answers whoever sent the latest valid frame (PX4's
GCS link on 14550 waits for the ground station like this); ``udpout://HOST:PORT`` sends to a
fixed address from an ephemeral port and takes replies there (PX4's offboard link to
MAVSDK's ``udpin://0.0.0.0:14540``). The grammar is :mod:`bench.devices.uri`'s.

The socket is non-blocking: :meth:`UdpEndpoint.receive` returns whatever frames are queued
and never waits. Each datagram is parsed on its own (a frame never spans datagrams), so a
truncated or corrupted datagram costs only itself: bad prefixes, bad CRCs and wrong lengths
are counted in :attr:`EndpointStats.bad_frames` and dropped, never raised.
"""

from __future__ import annotations

import errno
import socket
from dataclasses import dataclass
from typing import Literal

from bench.devices.uri import parse
from bench.devices.vehicle.mavlink_dialect import mavlink
from bench.errors import BadConnectionString

MAX_DATAGRAM = 65535
_MODES = ("udpin", "udpout")


@dataclass(frozen=True)
class EndpointAddress:
    """A parsed ``udpin://HOST:PORT`` / ``udpout://HOST:PORT``."""

    mode: Literal["udpin", "udpout"]
    host: str
    port: int

    @classmethod
    def parse(cls, text: str) -> EndpointAddress:
        """Parse ``udpin://0.0.0.0:14550`` or ``udpout://127.0.0.1:14540`` (BadConnectionString if not)."""
        cs = parse(text, allowed=_MODES)
        cs.check_options(())
        host, port = cs.host_port()
        return cls("udpin" if cs.scheme == "udpin" else "udpout", host, port)

    def __str__(self) -> str:
        return f"{self.mode}://{self.host}:{self.port}"


@dataclass
class EndpointStats:
    """Counters of one endpoint."""

    frames_in: int = 0
    frames_out: int = 0
    bad_frames: int = 0
    #: frames of message ids the dialect does not know (CRC unchecked): ignored
    unknown_frames: int = 0
    send_errors: int = 0


class _LastWrite:
    """The ``file`` of a pymavlink MAVLink object: keeps the last packed frame."""

    data: bytes = b""

    def write(self, data: bytes) -> None:
        self.data = bytes(data)


class UdpEndpoint:
    """A non-blocking UDP MAVLink 2 link; sends as ``system_id``/``component_id``."""

    def __init__(self, address: EndpointAddress, *, system_id: int = 1, component_id: int = 1) -> None:
        self.address = address
        self._out = _LastWrite()
        self._mav = mavlink.MAVLink(self._out, srcSystem=system_id, srcComponent=component_id)
        self._system_id, self._component_id = system_id, component_id
        self.stats = EndpointStats()
        self.peer: tuple[str, int] | None = None
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            if address.mode == "udpin":
                # no SO_REUSEADDR: with it a second sim binds the same UDP port and the two split the traffic
                self._sock.bind((address.host, address.port))
            else:
                self._sock.bind(("0.0.0.0", 0))
                self.peer = (socket.gethostbyname(address.host), address.port)
        except OSError as exc:
            self._sock.close()
            why = "port in use; another bench sim?" if exc.errno == errno.EADDRINUSE else exc.strerror or str(exc)
            raise BadConnectionString(f"{address}: cannot open UDP socket ({why})", field="mavlink") from None
        self._sock.setblocking(False)

    def fileno(self) -> int:
        """The socket's file descriptor (for ``select``)."""
        return self._sock.fileno()

    @property
    def local_port(self) -> int:
        """The UDP port this endpoint receives on."""
        return int(self._sock.getsockname()[1])

    def receive(self) -> list[mavlink.MAVLink_message]:
        """Every valid frame received since the last call (never blocks, never raises on bad input)."""
        messages: list[mavlink.MAVLink_message] = []
        while True:
            try:
                data, sender = self._sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return messages
            except OSError:  # ICMP port unreachable from an earlier send, and the like
                self.stats.send_errors += 1
                continue
            good = self._parse_datagram(data)
            if good and self.address.mode == "udpin":
                self.peer = sender
            messages.extend(good)

    def _parse_datagram(self, data: bytes) -> list[mavlink.MAVLink_message]:
        parser = mavlink.MAVLink(None, srcSystem=self._system_id, srcComponent=self._component_id)
        parser.robust_parsing = True
        try:
            parsed = parser.parse_buffer(data) or []
        except Exception:
            parsed = [mavlink.MAVLink_bad_data(bytearray(data), "unparseable")]
        good = [m for m in parsed if not isinstance(m, (mavlink.MAVLink_bad_data, mavlink.MAVLink_unknown))]
        unknown = sum(isinstance(m, mavlink.MAVLink_unknown) for m in parsed)
        truncated_tail = 1 if parser.buf_len() > 0 else 0
        self.stats.frames_in += len(good)
        self.stats.unknown_frames += unknown
        self.stats.bad_frames += len(parsed) - len(good) - unknown + truncated_tail
        return good

    def send(self, msg: mavlink.MAVLink_message) -> bytes | None:
        """Pack and send ``msg`` to the peer; the frame's bytes, or None if there is no peer yet."""
        if self.peer is None:
            return None
        self._mav.send(msg)
        try:
            self._sock.sendto(self._out.data, self.peer)
        except OSError:  # nobody listening (ECONNREFUSED) or the buffer is full: UDP drops it
            self.stats.send_errors += 1
            return None
        self.stats.frames_out += 1
        return self._out.data

    def close(self) -> None:
        """Close the socket (idempotent)."""
        self._sock.close()
