"""The bench's devices: their state and health (``GET /api/devices``) and the e-stop (``POST /api/estop``).

Both run on the event loop (``async``, with the ``async`` dependencies of
:mod:`bench.service.dependencies`, which read ``app.state``): no thread of the shared pool is
needed to answer them, so no load a client can make delays the e-stop or the health the operator
watches (:mod:`bench.service.estop`, :mod:`bench.service.limits`). A probe opens devices, so it
runs on a thread of its own, one at a time.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Query

from bench.service.auth import Reader
from bench.service.dependencies import DevicesDep, EstopDep, HubDep, JobsDep
from bench.service.limits import LimitsDep
from bench.service.models import EstopOut
from bench.service.problems import P401, P422, P503

router = APIRouter(tags=["devices"])


@router.get("/api/devices", dependencies=[Reader], responses={**P401, **P422, **P503})
async def get_devices(
    devices: DevicesDep,
    jobs: JobsDep,
    hub: HubDep,
    limits: LimitsDep,
    probe: Annotated[bool, Query(description="also open each idle device and ask it how it is")] = False,
) -> dict[str, Any]:
    """The backend in use, each device's connection state and health, which job holds it, and what the
    last e-stop did to a device no job held (``estop``)."""
    out = devices.status(hub.snapshot().get("vehicle"), jobs.running())
    if probe:
        out["probe"] = await limits.probes.run(devices.probe, jobs.running(), jobs.reserve)
    return out


@router.post("/api/estop", response_model=EstopOut)
async def estop(stop: EstopDep) -> EstopOut:
    """Stop everything now: the stand's motor to minimum and latched, the vehicle landed (asked again:
    its motors stopped, PX4's flight termination), the arms held where they are, whether a job holds
    them or not; every running job ends ``stopped``. Needs no token and never waits on a device."""
    return stop()
