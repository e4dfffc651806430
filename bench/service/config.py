"""What the service runs with: where it listens, its token, its backend and its data folder."""

from __future__ import annotations

import ipaddress
import secrets
from dataclasses import dataclass
from pathlib import Path

from bench.errors import UserError

BACKENDS = ("sim", "hw", "replay")


@dataclass(frozen=True)
class ServiceConfig:
    """``data`` holds the job history (``jobs.sqlite``), the recordings and every job's output."""

    data: Path
    host: str = "127.0.0.1"
    port: int = 8000
    token: str = ""
    backend: str = "sim"
    #: the devices of the ``hw`` backend (connection strings, :mod:`bench.devices.uri`)
    stand_url: str | None = None
    vehicle_url: str | None = None
    arms_url: str | None = None
    #: the ``replay`` backend's stand recording
    replay_recording: Path | None = None
    #: trial jobs streamed to Rerun at once (``"live": true``, :mod:`bench.service.rerun_live`); 0: none.
    #: One: the bench has one vehicle, and each view is a Rerun server process
    live_jobs: int = 1

    @property
    def loopback(self) -> bool:
        return is_loopback(self.host)

    @property
    def recordings(self) -> Path:
        return self.data / "recordings"

    @property
    def outputs(self) -> Path:
        return self.data / "jobs"


def is_loopback(host: str) -> bool:
    """Whether ``host`` is this machine only (``localhost``, 127.0.0.0/8, ::1)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def resolve_token(host: str, token: str | None) -> tuple[str, bool]:
    """The bearer token and whether it was generated here (to be printed once).

    Binding beyond loopback without a token given is refused: a generated one would be printed
    to whoever started the service, but every read-only endpoint would be open to the network
    until someone noticed.
    """
    if token is not None:
        if len(token) < 8:
            raise UserError("--token must be at least 8 characters", field="token")
        return token, False
    if not is_loopback(host):
        raise UserError(
            f"--host {host} is reachable from other machines: give --token (or BENCH_TOKEN) to bind there",
            field="host",
        )
    return secrets.token_urlsafe(24), True
