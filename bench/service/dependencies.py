"""What a route gets from the service, as FastAPI dependencies: its shared state and the things a path names.

:func:`~bench.service.api.create_app` puts the service's state on ``app.state`` (``config``,
``store``, ``jobs``, ``hub``, ``devices``, ``estop``, ``live_views``); ``get_*`` read it back for a request or a
WebSocket, so a route declares what it uses (``jobs: JobsDep``) and a test app can hold a state of
its own. They are async: reading ``app.state`` never needs one of the shared pool's threads, so an
async route (the e-stop, the device status) that uses them never waits for one.
:func:`existing_job` and :func:`named_recording` turn a path's id or name into the thing, or a 404;
A request that works on a device holds it with :meth:`~bench.service.jobs.JobManager.reserve`
(the check and the reservation in one step), not with a check here.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

from fastapi import Depends
from fastapi import Path as PathParam
from fastapi.requests import HTTPConnection

from bench.service.config import ServiceConfig
from bench.service.devices import Devices
from bench.service.estop import Estop
from bench.service.jobs import JobManager
from bench.service.live import LiveHub
from bench.service.models import RECORDING_NAME
from bench.service.problems import HTTPProblem
from bench.service.rerun_live import LiveViews
from bench.service.store import JobStore
from bench.telemetry.listing import recording_in


async def get_config(conn: HTTPConnection) -> ServiceConfig:
    config: ServiceConfig = conn.app.state.config
    return config


async def get_store(conn: HTTPConnection) -> JobStore:
    store: JobStore = conn.app.state.store
    return store


async def get_jobs(conn: HTTPConnection) -> JobManager:
    jobs: JobManager = conn.app.state.jobs
    return jobs


async def get_hub(conn: HTTPConnection) -> LiveHub:
    hub: LiveHub = conn.app.state.hub
    return hub


async def get_devices(conn: HTTPConnection) -> Devices:
    devices: Devices = conn.app.state.devices
    return devices


async def get_estop(conn: HTTPConnection) -> Estop:
    estop: Estop = conn.app.state.estop
    return estop


async def get_live_views(conn: HTTPConnection) -> LiveViews:
    views: LiveViews = conn.app.state.live_views
    return views


ConfigDep = Annotated[ServiceConfig, Depends(get_config)]
StoreDep = Annotated[JobStore, Depends(get_store)]
JobsDep = Annotated[JobManager, Depends(get_jobs)]
HubDep = Annotated[LiveHub, Depends(get_hub)]
DevicesDep = Annotated[Devices, Depends(get_devices)]
EstopDep = Annotated[Estop, Depends(get_estop)]
LiveViewsDep = Annotated[LiveViews, Depends(get_live_views)]

#: a job's id in a path
JobId = Annotated[int, PathParam(ge=1, le=2**62)]
#: a recording's file name in a path (no path can be spelled with it)
RecordingName = Annotated[str, PathParam(pattern=RECORDING_NAME)]


def existing_job(job_id: JobId, jobs: JobsDep) -> dict[str, Any]:
    """The job ``job_id`` of the history, as it is (404 naming ``job_id`` when there is none)."""
    job = jobs.get(job_id)
    if job is None:
        raise HTTPProblem(404, f"no job {job_id}", "job_id")
    return job


ExistingJob = Annotated[dict[str, Any], Depends(existing_job)]


@dataclass(frozen=True)
class NamedRecording:
    """A recording of the data folder: the name the request gave and its file."""

    name: str
    path: Path


def named_recording(name: RecordingName, config: ConfigDep) -> NamedRecording:
    """The recording ``name`` in the data folder's recordings (404 naming ``name`` when there is none)."""
    path = recording_in(config.recordings, name)
    if path is None:
        raise HTTPProblem(404, f"no recording {name}", "name")
    return NamedRecording(name, path)


RecordingDep = Annotated[NamedRecording, Depends(named_recording)]
