"""The bench's one connection-string grammar, as MAVSDK's ``udpin://`` or cflib's ``radio://``.

    serial:///dev/ttyUSB0?baud=1000000        a serial port: the hardware, or a simulated twin's pty
    udpin://0.0.0.0:14540                    MAVLink over UDP: listen on HOST:PORT, answer the sender
    udpout://127.0.0.1:14550                 MAVLink over UDP: send to HOST:PORT
    tcp://127.0.0.1:5760                     MAVLink over TCP: connect to HOST:PORT
    sim://?seed=3&fault=overload             start the simulated twin, reach it through the real driver
    replay://recordings/stand.mcap?timing=fast   the recorded-log backend

A bare path is a serial port (``/dev/ttyACM0``), or a recording if it ends in ``.mcap``. There is
no other spelling: ``udpin:HOST:PORT`` (pymavlink's and PX4's own form) is refused with a hint.
Each library's own form is derived here, not written by hand elsewhere:
:meth:`ConnectionString.mavsdk_address` (MAVSDK's ``add_any_connection``) and
:meth:`ConnectionString.mavutil_device` (pymavlink's ``mavlink_connection``).

:func:`parse` gives a :class:`ConnectionString`; each device says which schemes and options it
takes, and :mod:`bench.connect` turns ``sim://`` into a started twin.
"""

from __future__ import annotations

import re
import socket
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import TypeVar
from urllib.parse import parse_qsl, urlsplit

from bench.checks import check_int, check_number, short, short_text
from bench.errors import BadConnectionString

SCHEMES = ("serial", "sim", "replay", "udpin", "udpout", "tcp")
#: schemes whose target is HOST:PORT
NETWORK_SCHEMES = ("udpin", "udpout", "tcp")
#: schemes a live MAVLink link takes (MAVSDK's and pymavlink's spellings derive from them)
MAVLINK_SCHEMES = (*NETWORK_SCHEMES, "serial")
DEFAULT_SERIAL_BAUD = 57600
#: the fastest serial line any of the bench's devices speaks is 4.5 Mbaud (the XM430's); 20 allows USB-serial chips
MAX_BAUD = 20_000_000
_N = TypeVar("_N", int, float)
_SINGLE_COLON = re.compile(r"^(serial|sim|replay|udpin|udpout|tcp):(?!//)", re.IGNORECASE)


@dataclass(frozen=True)
class ConnectionString:
    """A parsed connection string: scheme, the path or host:port, and the query options."""

    scheme: str
    target: str  # device path, recording path or host:port ("" for sim://)
    options: dict[str, str] = field(default_factory=dict)
    raw: str = ""

    @property
    def shown(self) -> str:
        """The string as written, cut short enough for a one-line message."""
        return short_text(self.raw)

    def option(self, name: str, default: str | None = None) -> str | None:
        return self.options.get(name, default)

    def int_option(self, name: str, default: int, *, ge: int | None = None, le: int | None = None) -> int:
        """The option ``name`` as an integer within ``[ge, le]`` (``default`` when absent)."""
        value = self.options.get(name)
        if value is None:
            return default
        try:
            number = int(value)
        except ValueError:
            raise BadConnectionString(
                f"{self.shown}: option {name}={short(value)} is not an integer", field=name
            ) from None
        return self._checked(check_int, name, number, ge=ge, le=le)

    def float_option(
        self,
        name: str,
        default: float,
        *,
        gt: float | None = None,
        ge: float | None = None,
        le: float | None = None,
    ) -> float:
        """The option ``name`` as a finite number within the bounds (``default`` when absent)."""
        value = self.options.get(name)
        if value is None:
            return default
        try:
            number = float(value)
        except ValueError:
            raise BadConnectionString(
                f"{self.shown}: option {name}={short(value)} is not a number", field=name
            ) from None
        return self._checked(check_number, name, number, gt=gt, ge=ge, le=le)

    def _checked(self, check: Callable[..., _N], name: str, value: float, **bounds: float | None) -> _N:
        try:
            return check(name, value, error=BadConnectionString, **bounds)
        except BadConnectionString as exc:
            raise BadConnectionString(f"{self.shown}: option {exc}", field=name) from None

    def check_options(self, allowed: Iterable[str]) -> None:
        """Refuse options this device does not take, naming the ones it does."""
        known = sorted(set(allowed))
        unknown = sorted(set(self.options) - set(known))
        if unknown:
            raise BadConnectionString(
                f"{self.shown}: unknown option {short_text(', '.join(unknown), 60)} for {self.scheme}://; "
                f"expected {', '.join(known) or 'none'}",
                field="connect",
            )

    def host_port(self) -> tuple[str, int]:
        """(host, port) of a network connection string (BadConnectionString if malformed)."""
        host, _, port = self.target.rpartition(":")
        if self.scheme not in NETWORK_SCHEMES or not host or not port.isdigit():
            raise BadConnectionString(f"{self.shown}: expected {self.scheme}://HOST:PORT", field="connect")
        if not 0 < int(port) < 65536:
            raise BadConnectionString(
                f"{self.shown}: port {short(int(port))} is out of range 1..65535", field="connect"
            )
        return host, int(port)

    def baud(self, default: int = DEFAULT_SERIAL_BAUD) -> int:
        """The ``baud`` option of a serial port (``default`` when absent), 1..20 Mbaud."""
        return self.int_option("baud", default, ge=1, le=MAX_BAUD)

    def _check_mavlink_options(self) -> None:
        """A live MAVLink link takes no options but a serial port's baud."""
        self.check_options(("baud",) if self.scheme == "serial" else ())

    def mavsdk_address(self) -> str:
        """This link in MAVSDK's spelling (``udpin://H:P``, ``tcpout://H:P``, ``serial:///dev/X:BAUD``)."""
        self._check_mavlink_options()
        if self.scheme == "serial":
            return f"serial://{self.target}:{self.baud()}"
        host, port = self.host_port()
        return f"{'tcpout' if self.scheme == 'tcp' else self.scheme}://{host}:{port}"

    def mavutil_device(self) -> tuple[str, int]:
        """(device, baud) in pymavlink's spelling (``udpin:H:P``, ``tcp:H:P``, ``/dev/X``)."""
        self._check_mavlink_options()
        if self.scheme == "serial":
            return self.target, self.baud()
        host, port = self.host_port()
        return f"{self.scheme}:{host}:{port}", DEFAULT_SERIAL_BAUD


def parse(text: str, *, allowed: tuple[str, ...] = SCHEMES) -> ConnectionString:
    """Parse ``scheme://target?opt=value``; a bare path is taken as ``serial://`` (a .mcap as ``replay://``)."""
    if not isinstance(text, str) or not text.strip():
        raise BadConnectionString("empty connection string", field="connect")
    text = text.strip()
    single = _SINGLE_COLON.match(text)
    if single:
        scheme = single.group(1).lower()
        raise BadConnectionString(
            f"{short_text(text)}: write {scheme}://{text[single.end() :]} (connection strings always use scheme://)",
            field="connect",
        )
    if "://" not in text:
        scheme = "replay" if text.endswith(".mcap") else "serial"
        text = f"{scheme}://{text}"
    parts = urlsplit(text)
    scheme = parts.scheme.lower()
    if scheme not in allowed:
        expected = ", ".join(s + "://" for s in allowed)
        raise BadConnectionString(
            f"{short_text(text)}: {scheme}:// is not accepted here; expected {expected}"
            if scheme in SCHEMES
            else f"{short_text(text)}: unknown scheme {short(scheme)}; expected one of {expected}",
            field="connect",
        )
    target = (parts.netloc + parts.path) if scheme in ("serial", "replay") else (parts.netloc or parts.path)
    try:
        options = dict(parse_qsl(parts.query, keep_blank_values=True, strict_parsing=bool(parts.query)))
    except ValueError:
        raise BadConnectionString(
            f"{short_text(text)}: malformed options {short(parts.query)}", field="connect"
        ) from None
    if scheme in ("serial", "replay") and not target:
        raise BadConnectionString(f"{short_text(text)}: {scheme}:// needs a path", field="connect")
    cs = ConnectionString(scheme=scheme, target=target, options=options, raw=text)
    if scheme in NETWORK_SCHEMES:
        cs.host_port()  # validated now, so every user of a network link gets the same error
    return cs


def free_udp_port(host: str = "127.0.0.1") -> int:
    """A UDP port on ``host`` that nothing uses right now (bound and released), for a local twin."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])
