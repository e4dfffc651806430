"""The routes: ``create_app(config)`` is the whole service (``bench serve`` runs it with uvicorn).

Read-only routes are open on loopback; everything that can move a motor or a servo, change the
vehicle's parameters or delete needs ``Authorization: Bearer TOKEN`` (and so does everything when
the service listens beyond loopback). The e-stop needs no token: stopping must never wait for one.
Every error is a :class:`~bench.service.models.Problem`: one line and the field it is about.
"""

import asyncio
import contextlib
import datetime as _dt
import logging
import secrets
import tempfile
import time
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Annotated, Any

from fastapi import Depends, FastAPI, HTTPException, Query, Request, WebSocket, WebSocketDisconnect
from fastapi import Path as PathParam
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from bench.errors import BenchError, UserError
from bench.service.config import ServiceConfig
from bench.service.devices import Devices, NoDevice
from bench.service.jobs import Busy, JobManager
from bench.service.live import LiveHub
from bench.service.models import (
    RECORDING_NAME,
    CalibrationOut,
    CalibrationRequest,
    EstopOut,
    JobOut,
    ParamDiffOut,
    ParamPullOut,
    ParamPushOut,
    Problem,
    RecordingOut,
    SweepRequest,
    TrialRequest,
)
from bench.service.runners import SWEEPS_DIR, TRIALS_DIR, calibration_work, grid_work, shipped_names, trial_work
from bench.service.store import JobStore

log = logging.getLogger(__name__)
STATIC = Path(__file__).parent / "static"
#: how long the shutdown waits for stopped jobs to land and close their recordings, s
SHUTDOWN_JOIN_S = 30.0

P401: dict[int | str, dict[str, Any]] = {401: {"model": Problem, "description": "no or wrong bearer token"}}
P404: dict[int | str, dict[str, Any]] = {404: {"model": Problem, "description": "no such thing"}}
P409: dict[int | str, dict[str, Any]] = {
    409: {"model": Problem, "description": "the device is busy with another job, or the backend lacks it"}
}
P422: dict[int | str, dict[str, Any]] = {
    422: {"model": Problem, "description": "the body or a parameter is invalid (the field is named)"}
}


class Problemish(HTTPException):
    def __init__(self, status: int, detail: str, field: str | None = None, headers: dict[str, str] | None = None):
        super().__init__(status, detail, headers)
        self.field = field


def create_app(config: ServiceConfig) -> FastAPI:
    devices = Devices(config)  # a bad connection string is refused before anything is written
    store = JobStore(config.data / "jobs.sqlite")
    hub = LiveHub()
    jobs = JobManager(store, hub)
    config.recordings.mkdir(parents=True, exist_ok=True)
    bearer = HTTPBearer(auto_error=False, description="the token `bench serve` was started with (or printed)")

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        broadcaster = asyncio.create_task(hub.run())
        try:
            yield
        finally:
            broadcaster.cancel()
            await hub.close()
            ids = jobs.estop("the service is shutting down")  # a flight lands, the stand stops
            if ids:
                await asyncio.to_thread(jobs.join, SHUTDOWN_JOIN_S)
            store.close()

    app = FastAPI(
        title="morphing-bench service",
        version="1",
        summary="The morphing-quadrotor test bench over HTTP: stand calibrations, trials, recordings, e-stop.",
        lifespan=lifespan,
    )
    app.state.store, app.state.jobs, app.state.hub, app.state.devices = store, jobs, hub, devices

    # --- errors: one line and the field ---------------------------------------------------------
    @app.exception_handler(RequestValidationError)
    async def _invalid(_request: Request, exc: RequestValidationError) -> JSONResponse:
        first = exc.errors()[0] if exc.errors() else {"loc": (), "msg": "invalid request"}
        loc = [str(p) for p in first.get("loc", ()) if p not in ("body", "query", "path")]
        field = ".".join(loc) or None
        return JSONResponse({"detail": f"{field or 'body'}: {first.get('msg')}", "field": field}, status_code=422)

    @app.exception_handler(HTTPException)
    async def _http(_request: Request, exc: HTTPException) -> JSONResponse:
        return JSONResponse(
            {"detail": str(exc.detail), "field": getattr(exc, "field", None)},
            status_code=exc.status_code,
            headers=exc.headers,
        )

    async def _conflict(_request: Request, exc: Exception) -> JSONResponse:
        return JSONResponse({"detail": str(exc), "field": getattr(exc, "field", None)}, status_code=409)

    app.add_exception_handler(Busy, _conflict)  # a device held by a job
    app.add_exception_handler(NoDevice, _conflict)  # a device the backend lacks

    @app.exception_handler(UserError)
    async def _user(_request: Request, exc: UserError) -> JSONResponse:
        return JSONResponse({"detail": str(exc), "field": exc.field}, status_code=422)

    @app.exception_handler(BenchError)
    async def _bench(_request: Request, exc: BenchError) -> JSONResponse:
        return JSONResponse({"detail": str(exc), "field": getattr(exc, "field", None)}, status_code=409)

    # --- who may do what --------------------------------------------------------------------------
    def _token_ok(given: str) -> bool:
        return secrets.compare_digest(given.encode(), config.token.encode())

    def _check(credentials: HTTPAuthorizationCredentials | None) -> None:
        if credentials is None or not _token_ok(credentials.credentials):
            raise Problemish(
                401,
                "needs Authorization: Bearer TOKEN (the token bench serve printed or was given)",
                "authorization",
                {"WWW-Authenticate": "Bearer"},
            )

    def operator(credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)]) -> None:
        _check(credentials)

    def reader(credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)]) -> None:
        if not config.loopback:
            _check(credentials)

    Operator = [Depends(operator)]
    Reader = [Depends(reader)]

    # --- the page ------------------------------------------------------------------------------------
    @app.get("/", response_class=HTMLResponse, include_in_schema=False)
    def page() -> HTMLResponse:
        return HTMLResponse((STATIC / "index.html").read_text(encoding="utf-8"))

    @app.get("/static/{name}", include_in_schema=False)
    def static(name: Annotated[str, PathParam(pattern=r"^[a-z0-9_-]+\.(js|css)$")]) -> FileResponse:
        path = STATIC / name
        if not path.is_file():
            raise Problemish(404, f"no static file {name}", "name")
        return FileResponse(path)

    # --- the bench -----------------------------------------------------------------------------------
    @app.get("/api/devices", dependencies=Reader, responses={**P401, **P422}, tags=["devices"])
    def get_devices(
        probe: Annotated[bool, Query(description="also open each idle device and ask it how it is")] = False,
    ) -> dict[str, Any]:
        """The backend in use, each device's connection state and health, and which job holds it."""
        live = hub.snapshot()
        running = jobs.running()
        out = devices.status(live.get("vehicle"), running)
        if probe:
            out["probe"] = devices.probe(running)
        return out

    @app.get("/api/specs", dependencies=Reader, responses=P401, tags=["jobs"])
    def get_specs() -> dict[str, list[str]]:
        """The shipped specs a request may name: ``trials/`` (``base``) and ``sweeps/`` (``sweep``, ``grid``)."""
        return {"trials": shipped_names(TRIALS_DIR), "sweeps": shipped_names(SWEEPS_DIR)}

    @app.post("/api/estop", response_model=EstopOut, tags=["devices"])
    def estop() -> EstopOut:
        """Stop everything now: the stand's motor to minimum and latched, a flying vehicle landed (its
        motors cut if it cannot land), the arms held where they are; every running job ends ``stopped``.
        Needs no token and never waits on a device."""
        t0 = time.perf_counter()
        running = jobs.running()
        # the stand first, straight: a sweep's own stop hook sends the same two lines again (harmless),
        # and with no sweep running this is the only path that reaches the stand (hw: the port)
        stand = devices.stand_estop("e-stop")
        ids = jobs.estop("e-stop")
        flying = running.get("vehicle")
        return EstopOut(
            elapsed_ms=round((time.perf_counter() - t0) * 1000, 3),
            stand=stand,
            vehicle=f"landing (job {flying})" if flying is not None else "no trial is flying",
            arms=f"holding (job {flying})" if flying is not None else "not moving",
            jobs=ids,
        )

    # --- jobs ----------------------------------------------------------------------------------------
    def _job(job_id: int) -> dict[str, Any]:
        job = store.get(job_id)
        if job is None:
            raise Problemish(404, f"no job {job_id}", "job_id")
        return job

    JobId = Annotated[int, PathParam(ge=1, le=2**62)]

    @app.post(
        "/api/calibrations",
        status_code=202,
        response_model=JobOut,
        dependencies=Operator,
        responses={**P401, **P409, **P422},
        tags=["calibrations"],
    )
    def start_calibration(req: CalibrationRequest) -> dict[str, Any]:
        """Start a thrust-stand sweep and the fit P = gamma f^1.5 (eq 3) as a job on the stand."""
        _spec, work = calibration_work(req, devices, store)
        return jobs.start("calibration", "stand", req.model_dump(exclude_none=True), work)

    @app.post(
        "/api/trials",
        status_code=202,
        response_model=JobOut,
        dependencies=Operator,
        responses={**P401, **P409, **P422},
        tags=["trials"],
    )
    def start_trial(req: TrialRequest) -> dict[str, Any]:
        """Start a hover or grasp trial (the trial spec as JSON) as a job on the vehicle."""
        spec, work = trial_work(req, devices, store)
        return jobs.start(spec.kind, "vehicle", {"spec": spec.to_dict(), **req.model_dump(exclude_none=True)}, work)

    @app.post(
        "/api/sweeps",
        status_code=202,
        response_model=JobOut,
        dependencies=Operator,
        responses={**P401, **P409, **P422},
        tags=["trials"],
    )
    def start_sweep(req: SweepRequest) -> dict[str, Any]:
        """Start the hover grid (lockstep simulation, every core) as a job."""
        _grid, work = grid_work(req, devices)
        return jobs.start("sweep", "simulator", req.model_dump(exclude_none=True), work)

    @app.get("/api/jobs", response_model=list[JobOut], dependencies=Reader, responses={**P401, **P422}, tags=["jobs"])
    def list_jobs(
        limit: Annotated[int, Query(ge=1, le=1000)] = 100,
        status: Annotated[str | None, Query(pattern=r"^[a-z]{1,16}$")] = None,
        kind: Annotated[str | None, Query(pattern=r"^[a-z]{1,16}$")] = None,
    ) -> list[dict[str, Any]]:
        """The history, newest first (it survives a restart; jobs a restart cut short say ``interrupted``)."""
        return store.list(limit=limit, status=status, kind=kind)

    @app.get(
        "/api/jobs/{job_id}",
        response_model=JobOut,
        dependencies=Reader,
        responses={**P401, **P404, **P422},
        tags=["jobs"],
    )
    def get_job(job_id: JobId) -> dict[str, Any]:
        """One job: status, progress, its last progress line, the result (a trial's summary, a fit)."""
        return _job(job_id)

    @app.post(
        "/api/jobs/{job_id}/cancel",
        response_model=JobOut,
        dependencies=Operator,
        responses={**P401, **P404, **P409, **P422},
        tags=["jobs"],
    )
    def cancel_job(job_id: JobId) -> dict[str, Any]:
        """Ask a running job to stop: a trial lands, a sweep e-stops the stand. It ends ``cancelled``."""
        job = _job(job_id)
        if not jobs.cancel(job_id):
            raise Problemish(409, f"job {job_id} is {job['status']}, not running", "job_id")
        return _job(job_id)

    @app.get(
        "/api/jobs/{job_id}/plot",
        dependencies=Reader,
        responses={**P401, **P404, **P422},
        response_class=FileResponse,
        tags=["calibrations"],
    )
    def job_plot(job_id: JobId) -> FileResponse:
        """A calibration job's figure (the fit over the plateaus), PNG."""
        _job(job_id)
        path = config.outputs / str(job_id) / "calibration.png"
        if not path.is_file():
            raise Problemish(404, f"job {job_id} has no calibration plot", "job_id")
        return FileResponse(path, media_type="image/png")

    # --- the calibration store ---------------------------------------------------------------------
    @app.get(
        "/api/calibrations",
        response_model=list[CalibrationOut],
        dependencies=Reader,
        responses=P401,
        tags=["calibrations"],
    )
    def list_calibrations() -> list[dict[str, Any]]:
        """The store's records (``BENCH_CALIBRATION_DIR``), newest first, and which one is current."""
        from bench.trials.calibration.store import current_record, list_records

        current = current_record()
        current_name = current[0].stem if current else None
        out = []
        for path, r in reversed(list_records()):
            out.append(
                {
                    "name": path.stem,
                    "gamma_w_per_n1_5": r.gamma_w_per_n1_5,
                    "r2": r.r2,
                    "n_points": r.n_points,
                    "status": r.status,
                    "current": path.stem == current_name,
                    "created_utc": r.created_utc,
                    "source": r.source,
                    "stand_id": r.stand_id,
                }
            )
        return out

    @app.post(
        "/api/calibrations/{name}/current",
        response_model=CalibrationOut,
        dependencies=Operator,
        responses={**P401, **P404, **P422},
        tags=["calibrations"],
    )
    def make_current(name: Annotated[str, PathParam(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,127}$")]) -> dict[str, Any]:
        """Make a stored record (accepted by the quality gates) the calibration the model uses."""
        from bench.trials.calibration.store import check_store, set_current

        if not (check_store() / f"{name.removesuffix('.toml')}.toml").is_file():
            raise Problemish(404, f"no calibration record {name}", "name")
        set_current(name)
        return next(c for c in list_calibrations() if c["name"] == name.removesuffix(".toml"))

    # --- recordings --------------------------------------------------------------------------------
    RecName = Annotated[str, PathParam(pattern=RECORDING_NAME)]

    def _recording(name: str) -> Path:
        root = config.recordings.resolve()
        path = (root / name).resolve()
        if path.parent != root or not path.is_file():  # the pattern has no "/", this is the second lock
            raise Problemish(404, f"no recording {name}", "name")
        return path

    @app.get(
        "/api/recordings", response_model=list[RecordingOut], dependencies=Reader, responses=P401, tags=["recordings"]
    )
    def list_recordings() -> list[RecordingOut]:
        """The data folder's recordings, newest first, with their metadata and topics."""
        from bench.telemetry.reader import open_recording

        out = []
        for path in sorted(config.recordings.glob("*.mcap"), key=lambda p: p.stat().st_mtime, reverse=True):
            stat = path.stat()
            item = RecordingOut(
                name=path.name,
                size_bytes=stat.st_size,
                modified_utc=_dt.datetime.fromtimestamp(stat.st_mtime, _dt.UTC).isoformat(timespec="seconds"),
                rrd=path.with_suffix(".rrd").is_file(),
            )
            if path.name.startswith("job-"):
                with contextlib.suppress(ValueError):
                    item.job_id = int(path.name.split("-")[1])
            with contextlib.suppress(BenchError, OSError):
                summary = open_recording(path).summary()
                item.metadata = {k: v for group in summary.metadata.values() for k, v in group.items()}
                item.topics = {t: s.count for t, s in summary.topics.items()}
                item.duration_s = summary.duration_s
            out.append(item)
        return out

    @app.get(
        "/api/recordings/{name}",
        dependencies=Reader,
        responses={**P401, **P404, **P422},
        response_class=FileResponse,
        tags=["recordings"],
    )
    def download_recording(name: RecName) -> FileResponse:
        """The MCAP file."""
        return FileResponse(_recording(name), media_type="application/octet-stream", filename=name)

    @app.get(
        "/api/recordings/{name}/rrd",
        dependencies=Reader,
        responses={**P401, **P404, **P422},
        response_class=FileResponse,
        tags=["recordings"],
    )
    def download_rrd(name: RecName) -> FileResponse:
        """The recording in Rerun with the bench's dashboard (``bench replay --save``), made on first asking."""
        from bench.dashboards.replay import build_replay, save_rrd

        path = _recording(name)
        rrd = path.with_suffix(".rrd")
        if not rrd.is_file() or rrd.stat().st_mtime < path.stat().st_mtime:
            with tempfile.NamedTemporaryFile(dir=rrd.parent, suffix=".rrd", delete=False) as tmp:
                part = Path(tmp.name)
            try:
                save_rrd(build_replay([path]), part)
                part.replace(rrd)
            finally:
                part.unlink(missing_ok=True)
        return FileResponse(rrd, media_type="application/octet-stream", filename=rrd.name)

    @app.delete(
        "/api/recordings/{name}",
        status_code=204,
        dependencies=Operator,
        responses={**P401, **P404, **P409, **P422},
        tags=["recordings"],
    )
    def delete_recording(name: RecName) -> None:
        """Delete the recording (and its .rrd); refused while a running job writes it."""
        path = _recording(name)
        for device, job_id in jobs.running().items():
            job = store.get(job_id)
            if job and job.get("recording") == name:
                raise Problemish(409, f"job {job_id} on the {device} is writing {name}", "name")
        path.unlink()
        path.with_suffix(".rrd").unlink(missing_ok=True)

    # --- firmware parameters --------------------------------------------------------------------------
    from bench.service import params as P

    @app.get(
        "/api/params/diff",
        response_model=ParamDiffOut,
        dependencies=Reader,
        responses={**P401, **P409},
        tags=["params"],
    )
    def params_diff() -> dict[str, Any]:
        """The vehicle's parameters against ``firmware_params/morphing_quad.params``."""
        jobs.check_free("vehicle")
        return P.diff(devices)

    @app.post(
        "/api/params/push",
        response_model=ParamPushOut,
        dependencies=Operator,
        responses={**P401, **P409},
        tags=["params"],
    )
    def params_push() -> dict[str, Any]:
        """Set ``firmware_params/morphing_quad.params`` on the vehicle, each confirmed by its echo."""
        jobs.check_free("vehicle")
        return P.push(devices)

    @app.post(
        "/api/params/pull",
        response_model=ParamPullOut,
        dependencies=Operator,
        responses={**P401, **P409},
        tags=["params"],
    )
    def params_pull() -> dict[str, Any]:
        """Read every parameter of the vehicle into ``DATA/params/pulled-TIME.params``."""
        jobs.check_free("vehicle")
        return P.pull(devices)

    # --- the live stream ---------------------------------------------------------------------------
    @app.websocket("/api/live")
    async def live(ws: WebSocket) -> None:
        """The bench's state at ~20 Hz as JSON: jobs and their progress, the vehicle (rotor thrusts, arm
        angles, position, estimate), the stand. A client a second behind is dropped (close code 1013)."""
        if not config.loopback:
            auth = ws.headers.get("authorization", "")
            token = ws.query_params.get("token", "")
            given = auth.removeprefix("Bearer ").strip() or token
            if not _token_ok(given):
                await ws.close(code=1008, reason="needs the bearer token")
                return
        await ws.accept()
        client = hub.subscribe()
        try:
            while True:
                text = await client.queue.get()
                if text is None:
                    await ws.close(code=1013, reason="too slow: dropped" if client.dropped else "service stopping")
                    return
                await ws.send_text(text)
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            hub.unsubscribe(client)

    return app
