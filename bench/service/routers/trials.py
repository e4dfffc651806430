"""Flights as jobs: a hover or grasp trial (``POST /api/trials``) and the hover grid (``POST /api/sweeps``)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from bench.service import runners
from bench.service.auth import Operator
from bench.service.dependencies import DevicesDep, JobsDep, LiveViewsDep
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
def start_trial(req: TrialRequest, devices: DevicesDep, jobs: JobsDep, views: LiveViewsDep) -> dict[str, Any]:
    """Start a hover or grasp trial (the trial spec as JSON) as a job on the vehicle; with ``"live": true``
    streamed to a Rerun web viewer on 127.0.0.1 while it flies (the job's ``live_url`` once it is up)."""
    return runners.submit_trial(req, devices, jobs, views)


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
