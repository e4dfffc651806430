"""The vehicle's firmware parameters (``/api/params``) against ``firmware_params/morphing_quad.params``:
diff, push, pull, through :mod:`bench.service.firmware_params` (the functions ``bench params`` uses).
Each is refused (409) while a job flies the vehicle."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Depends

from bench.service import firmware_params
from bench.service.auth import Operator, Reader
from bench.service.dependencies import DevicesDep, vehicle_free
from bench.service.models import ParamDiffOut, ParamPullOut, ParamPushOut
from bench.service.problems import P401, P409

router = APIRouter(tags=["params"])
VehicleFree = Depends(vehicle_free)


@router.get(
    "/api/params/diff", response_model=ParamDiffOut, dependencies=[Reader, VehicleFree], responses={**P401, **P409}
)
def params_diff(devices: DevicesDep) -> dict[str, Any]:
    """The vehicle's parameters against ``firmware_params/morphing_quad.params``."""
    return firmware_params.diff(devices)


@router.post(
    "/api/params/push", response_model=ParamPushOut, dependencies=[Operator, VehicleFree], responses={**P401, **P409}
)
def params_push(devices: DevicesDep) -> dict[str, Any]:
    """Set ``firmware_params/morphing_quad.params`` on the vehicle, each confirmed by its echo."""
    return firmware_params.push(devices)


@router.post(
    "/api/params/pull", response_model=ParamPullOut, dependencies=[Operator, VehicleFree], responses={**P401, **P409}
)
def params_pull(devices: DevicesDep) -> dict[str, Any]:
    """Read every parameter of the vehicle into ``DATA/params/pulled-TIME.params``."""
    return firmware_params.pull(devices)
