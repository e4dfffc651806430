"""The data folder's recordings (``/api/recordings``): list, download the MCAP or its Rerun ``.rrd``, delete.

The downloads and the conversion are bounded (:mod:`bench.service.limits`): they wait on the event
loop for a slot of their own and run on threads of their own, never the shared pool's; past the
bound they are a 503 with ``Retry-After``.
"""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import FileResponse

from bench.dashboards.rrd_cache import delete_recording as delete_with_rrd
from bench.dashboards.rrd_cache import ensure_rrd, has_rrd
from bench.service.auth import Operator, Reader
from bench.service.dependencies import ConfigDep, JobsDep, RecordingDep
from bench.service.limits import LimitsDep
from bench.service.models import RecordingOut
from bench.service.problems import P401, P404, P409, P422, P503, HTTPProblem
from bench.telemetry.listing import list_recordings as listed_recordings

router = APIRouter(tags=["recordings"])


@router.get("/api/recordings", response_model=list[RecordingOut], dependencies=[Reader], responses=P401)
def list_recordings(config: ConfigDep, jobs: JobsDep) -> list[RecordingOut]:
    """The data folder's recordings, newest first, with their metadata and topics; one cut by a crash says
    ``truncated``."""
    return [
        RecordingOut.of(r, rrd=has_rrd(r.path), writing=jobs.writing(r.name) is not None)
        for r in listed_recordings(config.recordings)
    ]


@router.get(
    "/api/recordings/{name}",
    dependencies=[Reader],
    responses={**P401, **P404, **P422, **P503},
    response_class=FileResponse,
)
async def download_recording(recording: RecordingDep, limits: LimitsDep) -> FileResponse:
    """The MCAP file."""
    return await limits.downloads.file(recording.path, media_type="application/octet-stream", filename=recording.name)


@router.get(
    "/api/recordings/{name}/rrd",
    dependencies=[Reader],
    responses={**P401, **P404, **P422, **P503},
    response_class=FileResponse,
)
async def download_rrd(recording: RecordingDep, limits: LimitsDep) -> FileResponse:
    """The recording in Rerun with the bench's dashboard (``bench replay --save``), made on first asking."""
    rrd = await limits.conversions.run(ensure_rrd, recording.path)
    return await limits.downloads.file(rrd, media_type="application/octet-stream", filename=rrd.name)


@router.delete(
    "/api/recordings/{name}",
    status_code=204,
    dependencies=[Operator],
    responses={**P401, **P404, **P409, **P422},
)
def delete_recording(recording: RecordingDep, jobs: JobsDep) -> None:
    """Delete the recording (and its .rrd); refused while a running job writes it."""
    writer = jobs.writing(recording.name)
    if writer is not None:
        device, job_id = writer
        raise HTTPProblem(409, f"job {job_id} on the {device} is writing {recording.name}", "name")
    delete_with_rrd(recording.path)
