"""The rotor calibration: a stand sweep and its fit as a job, the job's plot, and the calibration store
(its records, newest first, and which one the model uses)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter
from fastapi import Path as PathParam
from fastapi.responses import FileResponse

from bench.errors import CalibrationError
from bench.service import runners
from bench.service.auth import Operator, Reader
from bench.service.dependencies import ConfigDep, DevicesDep, ExistingJob, JobsDep
from bench.service.models import CalibrationOut, CalibrationRequest, JobOut
from bench.service.problems import P401, P404, P409, P422, P503, HTTPProblem, without_paths
from bench.trials.calibration.store import StoreEntry, current_record, scan_store
from bench.trials.calibration.store import make_current as make_record_current

router = APIRouter(tags=["calibrations"])
#: a record's name in the store (its file name, ``.toml`` optional)
RecordName = Annotated[str, PathParam(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,127}$")]


@router.post(
    "/api/calibrations",
    status_code=202,
    response_model=JobOut,
    dependencies=[Operator],
    responses={**P401, **P409, **P422, **P503},
)
def start_calibration(req: CalibrationRequest, devices: DevicesDep, jobs: JobsDep) -> dict[str, Any]:
    """Start a thrust-stand sweep and the fit P = gamma f^1.5 (eq 3) as a job on the stand."""
    return runners.submit_calibration(req, devices, jobs)


@router.get(
    "/api/jobs/{job_id}/plot",
    dependencies=[Reader],
    responses={**P401, **P404, **P422},
    response_class=FileResponse,
)
def job_plot(job: ExistingJob, config: ConfigDep) -> FileResponse:
    """A calibration job's figure (the fit over the plateaus), PNG."""
    path = runners.calibration_plot(config, job["id"])
    if path is None:
        raise HTTPProblem(404, f"job {job['id']} has no calibration plot", "job_id")
    return FileResponse(path, media_type="image/png")


@router.get("/api/calibrations", response_model=list[CalibrationOut], dependencies=[Reader], responses={**P401, **P422})
def list_calibrations() -> list[CalibrationOut]:
    """The store's records (``BENCH_CALIBRATION_DIR``), newest first, and which one is current; a record that
    cannot be read is listed after them as ``damaged``, with why (one damaged file hides no good one)."""
    good, damaged = scan_store()
    try:
        current = current_record()
    except CalibrationError:  # current.toml names a damaged record: it is listed damaged, none is current
        current = None
    current_name = current[0].stem if current else None
    out = [CalibrationOut.of(StoreEntry(path, record, path.stem == current_name)) for path, record in reversed(good)]
    return out + [CalibrationOut.unreadable(path.stem, without_paths(str(exc))) for path, exc in damaged]


@router.post(
    "/api/calibrations/{name}/current",
    response_model=CalibrationOut,
    dependencies=[Operator],
    responses={**P401, **P404, **P422},
)
def make_current(name: RecordName) -> CalibrationOut:
    """Make a stored record (accepted by the quality gates) the calibration the model uses."""
    entry = make_record_current(name)
    if entry is None:
        raise HTTPProblem(404, f"no calibration record {name}", "name")
    return CalibrationOut.of(entry)
