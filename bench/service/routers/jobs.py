"""The job history (``/api/jobs``): list, one job, cancel; and the shipped specs a job may name (``/api/specs``)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Query

from bench.service import runners
from bench.service.auth import Operator, Reader
from bench.service.dependencies import ExistingJob, JobsDep, existing_job
from bench.service.models import JobOut
from bench.service.problems import P401, P404, P409, P422, P503, HTTPProblem

router = APIRouter(tags=["jobs"])
#: a job's status or kind in a filter
Word = Annotated[str | None, Query(pattern=r"^[a-z]{1,16}$")]


@router.get("/api/specs", dependencies=[Reader], responses=P401)
def get_specs() -> dict[str, list[str]]:
    """The shipped specs a request may name: ``trials/`` (``base``) and ``sweeps/`` (``sweep``, ``grid``)."""
    return runners.shipped_specs()


@router.get("/api/jobs", response_model=list[JobOut], dependencies=[Reader], responses={**P401, **P422, **P503})
def list_jobs(
    jobs: JobsDep,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    status: Word = None,
    kind: Word = None,
) -> list[dict[str, Any]]:
    """The history, newest first (it survives a restart; jobs a restart cut short say ``interrupted``; a job
    whose end could not be written yet says ``failed`` and why)."""
    return jobs.history(limit=limit, status=status, kind=kind)


@router.get(
    "/api/jobs/{job_id}", response_model=JobOut, dependencies=[Reader], responses={**P401, **P404, **P422, **P503}
)
def get_job(job: ExistingJob) -> dict[str, Any]:
    """One job: status, progress, its last progress line, the result (a trial's summary, a fit)."""
    return job


@router.post(
    "/api/jobs/{job_id}/cancel",
    response_model=JobOut,
    dependencies=[Operator],
    responses={**P401, **P404, **P409, **P422, **P503},
)
def cancel_job(job: ExistingJob, jobs: JobsDep) -> dict[str, Any]:
    """Ask a running job to stop: a trial lands, a sweep e-stops the stand. It ends ``cancelled``."""
    if not jobs.cancel(job["id"]):
        now = existing_job(job["id"], jobs)
        if now.get("unsaved"):
            why = f"job {job['id']} has ended; its end is not in the history yet ({now['unsaved']})"
            raise HTTPProblem(409, why, "job_id")
        raise HTTPProblem(409, f"job {job['id']} is {now['status']}, not running", "job_id")
    return existing_job(job["id"], jobs)
