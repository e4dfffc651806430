"""The simulated autopilot for the MAVLink session's tests, started in one place.

It is built as every simulated bench is (``build_sim(sim_spec(...))``, real time on a thread, no
sensor noise). :class:`FrameLog` is the server's frame recorder kept in memory: what the sim received and
sent (commands, acks, parameter messages), decoded back, so a test can count the PARAM_SETs that
reached the autopilot.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator
from typing import Any

from bench.devices.vehicle.mavlink_dialect import mavlink
from bench.sim.build import build_sim, sim_spec
from bench.sim.sitl import Sitl
from bench.telemetry.messages import MavlinkFrame


class FrameLog:
    """A recorder for the sim's MAVLink server that keeps the frames (thread-safe)."""

    def __init__(self) -> None:
        self._frames: list[MavlinkFrame] = []
        self._lock = threading.Lock()

    def write(self, topic: str, msg: Any, log_time_ns: int | None = None) -> None:
        with self._lock:
            self._frames.append(msg)

    def received(self, kind: str, param_id: str | None = None) -> list[Any]:
        """The decoded messages of type ``kind`` the sim received (of one ``param_id``, if given)."""
        with self._lock:
            frames = [f for f in self._frames if f.direction == MavlinkFrame.DIRECTION_RX and f.msg_name == kind]
        out = []
        for f in frames:
            parser = mavlink.MAVLink(None)
            msg = parser.parse_buffer(f.raw)[0]
            if param_id is None or str(msg.param_id) == param_id:
                out.append(msg)
        return out


@contextlib.contextmanager
def simulated_autopilot(*endpoints: str, recorder: FrameLog | None = None) -> Iterator[Sitl]:
    """The simulated autopilot serving ``endpoints`` (``udpin://`` / ``udpout://``) until the block ends."""
    runner = build_sim(sim_spec(links=endpoints, noise=False), recorder=recorder).sitl
    assert runner is not None
    with runner:
        yield runner
