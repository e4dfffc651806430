"""The e-stop: everything stopped now, nothing waited on (``POST /api/estop``, docs/service.md).

The stand first and straight (:meth:`~bench.service.devices.Devices.stand_estop`: on the open
driver, or to the port when no sweep holds it); then every running job is asked to end ``stopped``,
and its stop hooks land a flying vehicle and hold the arms. A sweep's own hook sends the stand the
same two lines again, which is harmless.
"""

from __future__ import annotations

import time

from bench.service.devices import Devices
from bench.service.jobs import JobManager
from bench.service.models import EstopOut

REASON = "e-stop"


def estop_everything(devices: Devices, jobs: JobManager) -> EstopOut:
    """Stop the stand, the vehicle and the arms and every running job; what was done, and how fast."""
    t0_s = time.perf_counter()
    running = jobs.running()
    stand = devices.stand_estop(REASON)
    ids = jobs.estop(REASON)
    flying = running.get("vehicle")
    return EstopOut(
        elapsed_ms=round((time.perf_counter() - t0_s) * 1000, 3),
        stand=stand,
        vehicle=f"landing (job {flying})" if flying is not None else "no trial is flying",
        arms=f"holding (job {flying})" if flying is not None else "not moving",
        jobs=ids,
    )
