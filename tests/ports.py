"""Ports for the tests that need one nobody uses."""

from __future__ import annotations

import random
import socket
from pathlib import Path


def quiet_port() -> int:
    """A port, free for TCP and UDP, that no other test's twin or server can be given.

    The suite's links and servers take their ports from the kernel (bind to port 0), which hands
    out the ephemeral range (``/proc/sys/net/ipv4/ip_local_port_range``, 32768-60999 here). A port
    taken that way and released is soon another worker's simulated vehicle, and then "nobody
    sends here" pulled 69 parameters (a clean-clone CI run). So the port comes from below that
    range, and away from every fixed port the bench uses (14540-14580, 8000, 9876).
    """
    low, _ = (int(v) for v in Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split())
    top = min(low, 32000)
    candidates = [p for p in range(max(1024, top - 8000), top) if not (8000 <= p < 10000 or 14500 <= p < 14600)]
    for port in random.Random().sample(candidates, min(200, len(candidates))):
        try:
            with (
                socket.socket(socket.AF_INET, socket.SOCK_STREAM) as t,
                socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as u,
            ):
                t.bind(("127.0.0.1", port))
                u.bind(("127.0.0.1", port))
        except OSError:
            continue
        return port
    raise RuntimeError("no free port below the ephemeral range")
