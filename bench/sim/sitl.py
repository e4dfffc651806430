"""Software-in-the-loop runner: the simulated vehicle in real time behind its MAVLink endpoints.

:class:`Sitl` steps the vehicle at 1 kHz scaled by ``speed`` against a monotonic clock: the
number of steps due is computed from the start time, so the simulation never drifts; when it
is late it catches up in batches of at most ``max_batch_steps`` and services MAVLink between
batches. Between wake-ups it waits in ``select`` on the sockets, so a command is handled as soon as
it arrives without busy-waiting. Everything runs in one thread: the vehicle is only touched from there.

The physics steps 1 ms at a time, but the loop wakes on its own only every ``wake_period_s`` of
wall time (default :data:`WAKE_PERIOD_S`, 4 ms) and runs the steps due then: PX4's own SITL worlds
step Gazebo at 4 ms (``<max_step_size>0.004</max_step_size>``, ``real_time_update_rate`` 250 in
PX4-SITL_gazebo-classic's ``worlds/empty.world``), and on this machine a wake-up costs more than a
step, so waking every 1 ms spent most of the loop's CPU in ``select`` itself (docs/performance.md).
A message that arrives wakes it at once, so a command's latency is unchanged; the vehicle's state
is then at most one period behind the wall clock.

Extra simulated devices (the Dynamixel bus, the thrust stand) attach as :class:`SimDevice`:
started before the loop (their connection text goes in the ready line), polled in the loop
thread after every service tick, stopped after it.

:func:`bench.sim.build.build_sim` makes one from a :class:`~bench.sim.build.SimSpec`.
"""

from __future__ import annotations

import select
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import TracebackType
from typing import TYPE_CHECKING, Protocol

from bench.checks import check_number
from bench.sim.mavlink.server import MavlinkServer

if TYPE_CHECKING:
    from bench.sim.vehicle.vehicle import SimVehicle

MIN_SPEED, MAX_SPEED = 0.05, 50.0
#: wall time between the loop's own wake-ups (s): PX4 SITL's 250 Hz world step
WAKE_PERIOD_S = 0.004


class SimDevice(Protocol):
    """A simulated device served beside the autopilot, driven from the sim thread."""

    name: str

    def start(self, vehicle: SimVehicle) -> str:
        """Open the device's port; return how to reach it (for the ready line)."""
        ...

    def poll(self, vehicle: SimVehicle) -> None:
        """Exchange state with the vehicle; called in the sim thread about every millisecond."""
        ...

    def stop(self) -> None:
        """Close the port (idempotent)."""
        ...


@dataclass
class SitlStats:
    """How well the loop kept real time."""

    steps: int = 0
    iterations: int = 0
    #: largest backlog seen, in wall seconds (steps due but not yet run)
    max_lag_s: float = 0.0
    #: iterations that could not run all due steps at once
    late_iterations: int = 0

    def sim_time_s(self, dt_s: float) -> float:
        return self.steps * dt_s


class Sitl:
    """Runs a vehicle and its MAVLink server in real time (see the module docstring).

    :param speed: simulated seconds per wall second
    :param max_batch_steps: most steps run before servicing I/O when catching up (at least the
        steps of one wake period)
    :param wake_period_s: wall time between the loop's own wake-ups (I/O wakes it sooner)
    """

    def __init__(
        self,
        vehicle: SimVehicle,
        server: MavlinkServer,
        *,
        speed: float = 1.0,
        devices: Sequence[SimDevice] = (),
        max_batch_steps: int = 20,
        clock: Callable[[], float] = time.monotonic,
        wake_period_s: float = WAKE_PERIOD_S,
    ) -> None:
        check_number("speed", speed, ge=MIN_SPEED, le=MAX_SPEED)
        check_number("wake_period_s", wake_period_s, ge=0.0, le=0.05)
        self.wake_period_s = wake_period_s
        self.vehicle = vehicle
        self.server = server
        self.speed = speed
        self.devices = list(devices)
        self.max_batch_steps = max_batch_steps
        self.stats = SitlStats()
        self._clock = clock
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._device_links: list[str] = []

    @property
    def device_links(self) -> list[str]:
        """What each started device returned from ``start`` (for the ready line)."""
        return list(self._device_links)

    def start_devices(self) -> None:
        """Start every attached device (stopping those already started if one fails)."""
        started: list[SimDevice] = []
        try:
            for device in self.devices:
                self._device_links.append(device.start(self.vehicle))
                started.append(device)
        except BaseException:
            for device in started:
                device.stop()
            raise

    def stop(self) -> None:
        """Ask the loop to end (thread-safe; from a signal handler too)."""
        self._stop.set()

    def run(self) -> SitlStats:
        """Run in the calling thread until :meth:`stop`."""
        wall_per_step = self.vehicle.dt_s / self.speed
        per_wake = max(1, round(self.wake_period_s / wall_per_step))  # steps between timed wake-ups
        batch = max(self.max_batch_steps, per_wake)
        fds = self.server.fileno_list()
        t0 = self._clock()
        stats = self.stats
        readable: list[int] | None = None  # the first service reads every endpoint
        while not self._stop.is_set():
            now = self._clock()
            due = int((now - t0) / wall_per_step) - stats.steps
            if due > 0:
                n = min(due, batch)
                self.vehicle.step(n)
                stats.steps += n
                if due > n:
                    stats.late_iterations += 1
                    stats.max_lag_s = max(stats.max_lag_s, (due - n) * wall_per_step)
            stats.iterations += 1
            self.server.service(readable)
            for device in self.devices:
                device.poll(self.vehicle)
            wait_s = t0 + (stats.steps + per_wake) * wall_per_step - self._clock()
            # a datagram that arrived since is found by this select, which then returns at once
            readable, _, _ = select.select(fds, [], [], max(wait_s, 0.0))
        return stats

    # --- in a thread (tests, embedding) ----------------------------------------------------
    def __enter__(self) -> Sitl:
        self.start_devices()
        self._stop.clear()
        self._thread = threading.Thread(target=self.run, name="sitl", daemon=True)
        self._thread.start()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def close(self, timeout_s: float = 5.0) -> None:
        """Stop the loop (joining its thread, if any), the devices and the endpoints."""
        self.stop()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None
        for device in self.devices:
            device.stop()
        self.server.close()
