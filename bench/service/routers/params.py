"""The vehicle's firmware parameters (``/api/params``) against ``firmware_params/morphing_quad.params``:
diff, push, pull, through :mod:`bench.service.firmware_params` (the functions ``bench params`` uses).
Each holds the vehicle while it works: refused (409) while a job flies it or another request holds it."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from bench.service import firmware_params
from bench.service.auth import Operator, Reader
from bench.service.dependencies import DevicesDep, JobsDep
from bench.service.models import ParamDiffOut, ParamPullOut, ParamPushOut
from bench.service.problems import P401, P409

router = APIRouter(tags=["params"])


@router.get("/api/params/diff", response_model=ParamDiffOut, dependencies=[Reader], responses={**P401, **P409})
def params_diff(devices: DevicesDep, jobs: JobsDep) -> dict[str, Any]:
    """The vehicle's parameters against ``firmware_params/morphing_quad.params``."""
    return firmware_params.diff(devices, jobs)


@router.post("/api/params/push", response_model=ParamPushOut, dependencies=[Operator], responses={**P401, **P409})
def params_push(devices: DevicesDep, jobs: JobsDep) -> dict[str, Any]:
    """Set ``firmware_params/morphing_quad.params`` on the vehicle, each confirmed by its echo."""
    return firmware_params.push(devices, jobs)


@router.post("/api/params/pull", response_model=ParamPullOut, dependencies=[Operator], responses={**P401, **P409})
def params_pull(devices: DevicesDep, jobs: JobsDep) -> dict[str, Any]:
    """Read every parameter of the vehicle into ``DATA/params/pulled-TIME.params``."""
    return firmware_params.pull(devices, jobs)
