"""The service: ``create_app(config)`` (``bench serve`` runs it with uvicorn).

It builds the service's state (the devices, the job history, the live hub, the jobs) onto
``app.state``, where :mod:`.dependencies` hands it to the routes; answers every error as a Problem
(:mod:`.problems`); and includes one router per resource (:mod:`.routers`). Who may call what is
:mod:`.auth`: read routes are open on loopback, everything that can move a motor or a servo,
change the vehicle's parameters or delete needs ``Authorization: Bearer TOKEN`` (and so does
everything beyond loopback); the e-stop needs no token.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator

from fastapi import FastAPI

from bench.service.config import ServiceConfig
from bench.service.devices import Devices
from bench.service.history import open_history
from bench.service.jobs import JobManager
from bench.service.live import LiveHub
from bench.service.problems import add_problem_handlers
from bench.service.routers import calibrations, devices, jobs, live, page, params, recordings, trials

#: how long the shutdown waits for stopped jobs to land and close their recordings, s
SHUTDOWN_JOIN_S = 30.0
ROUTERS = (
    page.router,
    devices.router,
    jobs.router,
    trials.router,
    calibrations.router,
    recordings.router,
    params.router,
    live.router,
)


@contextlib.asynccontextmanager
async def lifespan(app: FastAPI) -> AsyncIterator[None]:
    """The live stream's broadcaster while the service runs; at shutdown every job is e-stopped (a
    flight lands, the stand stops) and given :data:`SHUTDOWN_JOIN_S` to end, then the history closes."""
    hub: LiveHub = app.state.hub
    job_manager: JobManager = app.state.jobs
    broadcaster = asyncio.create_task(hub.run())
    try:
        yield
    finally:
        broadcaster.cancel()
        await hub.close()
        if job_manager.estop("the service is shutting down"):
            await asyncio.to_thread(job_manager.join, SHUTDOWN_JOIN_S)
        app.state.store.close()


def create_app(config: ServiceConfig) -> FastAPI:
    """The service over ``config``'s backend and data folder (a bad connection string is refused
    before anything is written)."""
    bench_devices = Devices(config)
    opened = open_history(config)  # the history, with what a killed service left put right
    store = opened.store
    hub = LiveHub()
    config.recordings.mkdir(parents=True, exist_ok=True)
    app = FastAPI(
        title="morphing-bench service",
        version="1",
        summary="The morphing-quadrotor test bench over HTTP: stand calibrations, trials, recordings, e-stop.",
        lifespan=lifespan,
    )
    app.state.config, app.state.devices, app.state.store, app.state.hub = config, bench_devices, store, hub
    app.state.jobs = JobManager(store, hub)
    app.state.history_notes = opened.notes
    add_problem_handlers(app)
    for router in ROUTERS:
        app.include_router(router)
    return app
