"""The bench's devices: their state and health (``GET /api/devices``) and the e-stop (``POST /api/estop``)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Query

from bench.service.auth import Reader
from bench.service.dependencies import DevicesDep, HubDep, JobsDep
from bench.service.estop import estop_everything
from bench.service.models import EstopOut
from bench.service.problems import P401, P422

router = APIRouter(tags=["devices"])


@router.get("/api/devices", dependencies=[Reader], responses={**P401, **P422})
def get_devices(
    devices: DevicesDep,
    jobs: JobsDep,
    hub: HubDep,
    probe: Annotated[bool, Query(description="also open each idle device and ask it how it is")] = False,
) -> dict[str, Any]:
    """The backend in use, each device's connection state and health, and which job holds it."""
    return devices.status(hub.snapshot().get("vehicle"), jobs.running(), probe=probe)


@router.post("/api/estop", response_model=EstopOut)
def estop(devices: DevicesDep, jobs: JobsDep) -> EstopOut:
    """Stop everything now: the stand's motor to minimum and latched, a flying vehicle landed (its
    motors cut if it cannot land), the arms held where they are; every running job ends ``stopped``.
    Needs no token and never waits on a device."""
    return estop_everything(devices, jobs)
