"""The service: ``create_app(config)`` (``bench serve`` runs it with uvicorn).

It builds the service's state (the devices, the job history, the live hub, the jobs) onto
``app.state``, where :mod:`.dependencies` hands it to the routes; answers every error as a Problem
(:mod:`.problems`); and includes one router per resource (:mod:`.routers`). Who may call what is
:mod:`.auth`: read routes are open on loopback, everything that can move a motor or a servo,
change the vehicle's parameters or delete needs ``Authorization: Bearer TOKEN`` (and so does
everything beyond loopback, ``/docs`` and ``/openapi.json`` included); the e-stop needs no token.
In front of it all, :class:`~bench.service.browser.BrowserGuard` checks ``Host`` and ``Origin``.
The operator page (``/``, ``/static``) is static and open: it holds no data, and what it shows comes
from the routes above, with the token the operator types into it.
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
import sys
from collections.abc import AsyncIterator

from fastapi import FastAPI
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import HTMLResponse, JSONResponse

from bench.service.auth import Reader
from bench.service.browser import BrowserGuard
from bench.service.config import ServiceConfig
from bench.service.devices import Devices
from bench.service.estop import Estop
from bench.service.history import open_history
from bench.service.jobs import JobManager
from bench.service.limits import Limits, bound_the_pool
from bench.service.live import LiveHub
from bench.service.problems import add_problem_handlers
from bench.service.rerun_live import LiveViews
from bench.service.routers import calibrations, devices, jobs, live, page, params, recordings, trials

#: how long the shutdown waits for stopped jobs to land and close their recordings, s
SHUTDOWN_JOIN_S = 30.0
#: the interpreter's thread switch interval while the service runs, s (Python's default: 5 ms). The
#: event loop that answers the e-stop shares the interpreter with the job threads (a simulated
#: autopilot at 1 kHz, the stand) and the sync routes; each time it waits on a socket it must take
#: the interpreter lock back, and a busy thread gives it up only at the interval, so under load an
#: HTTP round trip waits some intervals for it: 0.5 ms ones are shorter waits (docs/performance.md)
SWITCH_INTERVAL_S = 0.0005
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
    switch_interval_s = sys.getswitchinterval()
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    bound_the_pool()
    # what was made to start (the modules, the app: ~130 000 objects) lives as long as the service:
    # out of the collector's reach, a full collection no longer stops every thread for 100-300 ms
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()
        sys.setswitchinterval(switch_interval_s)
        app.state.limits.close()
        broadcaster.cancel()
        await hub.close()
        if job_manager.estop("the service is shutting down"):
            await asyncio.to_thread(job_manager.join, SHUTDOWN_JOIN_S)
        devices: Devices = app.state.devices
        for stopper in (devices.vehicle_stopper, devices.arms_stopper):  # an e-stop still on its way out
            await asyncio.to_thread(stopper.join, 10.0)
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
        docs_url=None,
        redoc_url=None,
        openapi_url=None,
    )
    app.state.config, app.state.devices, app.state.store, app.state.hub = config, bench_devices, store, hub
    app.state.jobs = JobManager(store, hub)
    app.state.estop = Estop(bench_devices, app.state.jobs)
    app.state.limits = Limits()
    app.state.live_views = LiveViews(config)
    app.state.history_notes = opened.notes
    add_problem_handlers(app)
    for router in ROUTERS:
        app.include_router(router)
    add_docs(app)
    app.add_middleware(BrowserGuard, config=config)
    return app


def add_docs(app: FastAPI) -> None:
    """``/openapi.json`` and ``/docs`` as read routes: open on loopback, the token beyond it."""

    @app.get("/openapi.json", include_in_schema=False, dependencies=[Reader])
    async def openapi() -> JSONResponse:
        return JSONResponse(app.openapi())

    @app.get("/docs", include_in_schema=False, dependencies=[Reader])
    async def docs() -> HTMLResponse:
        return get_swagger_ui_html(openapi_url="/openapi.json", title=f"{app.title}: API")
