"""Flights as jobs: a hover or grasp trial (``POST /api/trials``) and the hover grid (``POST /api/sweeps``)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from bench.service import runners
from bench.service.auth import Operator
from bench.service.dependencies import DevicesDep, JobsDep
from bench.service.models import JobOut, SweepRequest, TrialRequest
from bench.service.problems import P401, P409, P422, P503

router = APIRouter(tags=["trials"])


@router.post(
    "/api/trials",
    status_code=202,
    response_model=JobOut,
    dependencies=[Operator],
    responses={**P401, **P409, **P422, **P503},
)
def start_trial(req: TrialRequest, devices: DevicesDep, jobs: JobsDep) -> dict[str, Any]:
    """Start a hover or grasp trial (the trial spec as JSON) as a job on the vehicle."""
    return runners.submit_trial(req, devices, jobs)


@router.post(
    "/api/sweeps",
    status_code=202,
    response_model=JobOut,
    dependencies=[Operator],
    responses={**P401, **P409, **P422, **P503},
)
def start_sweep(req: SweepRequest, devices: DevicesDep, jobs: JobsDep) -> dict[str, Any]:
    """Start the hover grid (lockstep simulation, every core) as a job."""
    return runners.submit_sweep(req, devices, jobs)
