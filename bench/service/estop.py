"""The e-stop: everything stopped now, nothing waited on (``POST /api/estop``, docs/service.md).

:class:`Estop` is called on the event loop itself (the route is ``async`` and its dependencies are
too), so no request a client can start, however many, queues in front of it: the heavy reads run in
threads of their own, bounded (:mod:`.limits`), and the shared thread pool is never asked for a
thread. Its work only writes a few bytes or schedules: nothing it does waits on a device.

1. the stand (:meth:`~bench.service.devices.Devices.stand_estop`): on the open driver, or straight to
   the port when no sweep holds it;
2. every running job is asked to end ``stopped``: a trial's hook lands the vehicle and holds the arms
   (:class:`~bench.trials.trial.TrialControl`), a sweep's sends the stand the same two lines again;
3. a vehicle and arms that no trial holds are reached on their own links (hw backend): the vehicle
   told to land, the servos held where they are (:class:`~bench.service.devices.DeviceStopper`).

Asked a second time (within :data:`ESCALATE_S` of the last, or again during the same trial), the
vehicle is not told to land again but to stop its motors: MAV_CMD_DO_FLIGHTTERMINATION, PX4's flight
termination, in the air too.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

from bench.service.devices import Devices
from bench.service.jobs import JobManager
from bench.service.models import EstopOut

REASON = "e-stop"
#: a second e-stop this soon after the last one escalates: the vehicle's motors are stopped, s
ESCALATE_S = 30.0


class Estop:
    """The service's e-stop (one per app, :func:`bench.service.api.create_app`); thread-safe."""

    def __init__(self, devices: Devices, jobs: JobManager, clock: Callable[[], float] = time.monotonic) -> None:
        self.devices = devices
        self.jobs = jobs
        self._clock = clock
        self._lock = threading.Lock()
        self._last_s = -math.inf
        #: e-stops asked during each trial (job id -> count): the second one terminates its flight
        self._per_trial: dict[int, int] = {}

    def __call__(self, reason: str = REASON) -> EstopOut:
        """Stop the stand, the vehicle, the arms and every running job; what was done, and how fast."""
        t0_s = time.perf_counter()
        running = self.jobs.running()
        flying = running.get("vehicle")
        with self._lock:
            now_s = self._clock()
            again = now_s - self._last_s <= ESCALATE_S
            self._last_s = now_s
            if flying is not None:
                self._per_trial[flying] = self._per_trial.get(flying, 0) + 1
                again = self._per_trial[flying] >= 2
        stand = self.devices.stand_estop(reason)
        ids = self.jobs.estop(reason)  # a trial's hook counts its e-stops too: its second terminates
        if flying is not None:
            vehicle = f"flight termination: motors stopped (job {flying})" if again else f"landing (job {flying})"
            arms = f"holding (job {flying})"
        else:
            vehicle = self.devices.vehicle_estop(terminate=again)
            arms = self.devices.arms_estop()
        return EstopOut(
            elapsed_ms=round((time.perf_counter() - t0_s) * 1000, 3),
            stand=stand,
            vehicle=vehicle,
            arms=arms,
            jobs=ids,
        )
