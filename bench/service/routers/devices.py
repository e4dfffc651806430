"""The bench's devices: their state and health (``GET /api/devices``) and the e-stop (``POST /api/estop``).

Both run on the event loop (``async``, with ``async`` dependencies of their own that read
``app.state``): no thread of the shared pool is needed to answer them, so no load a client can make
delays the e-stop or the health the operator watches (:mod:`bench.service.estop`,
:mod:`bench.service.limits`). A probe opens devices, so it runs on a thread of its own, one at a time.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Query
from fastapi.requests import HTTPConnection

from bench.service.auth import Reader
from bench.service.devices import Devices
from bench.service.estop import Estop
from bench.service.jobs import JobManager
from bench.service.limits import LimitsDep
from bench.service.live import LiveHub
from bench.service.models import EstopOut
from bench.service.problems import P401, P422, P503

router = APIRouter(tags=["devices"])


async def _devices(conn: HTTPConnection) -> Devices:
    devices: Devices = conn.app.state.devices
    return devices


async def _jobs(conn: HTTPConnection) -> JobManager:
    jobs: JobManager = conn.app.state.jobs
    return jobs


async def _hub(conn: HTTPConnection) -> LiveHub:
    hub: LiveHub = conn.app.state.hub
    return hub


async def _estop(conn: HTTPConnection) -> Estop:
    estop: Estop = conn.app.state.estop
    return estop


@router.get("/api/devices", dependencies=[Reader], responses={**P401, **P422, **P503})
async def get_devices(
    devices: Annotated[Devices, Depends(_devices)],
    jobs: Annotated[JobManager, Depends(_jobs)],
    hub: Annotated[LiveHub, Depends(_hub)],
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
async def estop(stop: Annotated[Estop, Depends(_estop)]) -> EstopOut:
    """Stop everything now: the stand's motor to minimum and latched, the vehicle landed (asked again:
    its motors stopped, PX4's flight termination), the arms held where they are, whether a job holds
    them or not; every running job ends ``stopped``. Needs no token and never waits on a device."""
    return stop()
