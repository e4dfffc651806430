"""What each job does: the same functions the CLI commands call, with the service's progress,
live state and stop hooks around them. Each ``submit_*`` checks its request first - every string
one SQLite and JSON can hold as given (:func:`~bench.service.store.check_storable`), then the spec
(a bad one is a 422 before any job exists) - and each ``*_work`` returns the job's work function.
A job's recording never takes the name of a file that is there already (:func:`~.history.unused`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import re
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from bench.connect import open_stand
from bench.errors import SpecError, UserError
from bench.service.config import ServiceConfig
from bench.service.devices import Devices, stand_sample
from bench.service.history import unused
from bench.service.jobs import JobContext, JobManager, Work, recording_name
from bench.service.models import SPEC_NAME, CalibrationRequest, SweepRequest, TrialRequest
from bench.service.rerun_live import JobLiveView, LiveViews, Reservation
from bench.service.store import JobStore, check_storable, plain
from bench.shipped import SWEEPS, TRIALS
from bench.tomlspec import read_toml
from bench.trials.calibration.spec import SweepSpec, load_sweep_spec, parse_sweep_spec
from bench.trials.calibration.store import rerecord
from bench.trials.spec import TrialSpec, parse_trial_spec
from bench.trials.trial import TrialControl, run_trial

#: the shipped specs a request may name (package data, :mod:`bench.shipped`)
TRIALS_DIR = TRIALS
SWEEPS_DIR = SWEEPS
#: a trial's climb and landing beside its hold, for the progress fraction, s
TRIAL_OVERHEAD_S = 20.0
LIVE_STAND_HZ = 20.0
#: a calibration job's figure in its outputs folder (``calibrate_stand`` writes it)
CALIBRATION_PLOT = "calibration.png"


def shipped(folder: Path, name: str, what: str, field: str) -> Path:
    """``folder/NAME.toml`` of a shipped spec; a name is never a path (the pattern has no / or ..)."""
    path = folder / f"{name}.toml"
    if not re.fullmatch(SPEC_NAME, name) or not path.is_file():
        known = ", ".join(sorted(p.stem for p in folder.glob("*.toml")))
        raise SpecError(f"{field}: no {what} named {name!r} (there are: {known})", field=field)
    return path


def shipped_names(folder: Path) -> list[str]:
    return sorted(p.stem for p in folder.glob("*.toml"))


def shipped_specs() -> dict[str, list[str]]:
    """The shipped specs a request may name: ``trials/`` (``base``) and ``sweeps/`` (``sweep``, ``grid``)."""
    return {"trials": shipped_names(TRIALS_DIR), "sweeps": shipped_names(SWEEPS_DIR)}


def job_outputs(config: ServiceConfig, job_id: int) -> Path:
    """The folder of job ``job_id``'s files (a calibration's fit and plot, a sweep's results)."""
    return config.outputs / str(job_id)


def calibration_plot(config: ServiceConfig, job_id: int) -> Path | None:
    """Calibration job ``job_id``'s figure (the fit over the plateaus), None when it has none."""
    path = job_outputs(config, job_id) / CALIBRATION_PLOT
    return path if path.is_file() else None


# --- starting each kind of job: the request checked in full, then the job -------------------
def submit_trial(
    req: TrialRequest, devices: Devices, jobs: JobManager, views: LiveViews | None = None
) -> dict[str, Any]:
    """Start a hover or grasp trial as a job on the vehicle; with ``live``, a live view's slot is
    taken first (after the device is seen free: a busy vehicle is the 409 it would be without)."""
    check_storable(req.model_dump(exclude_none=True))
    reservation: Reservation | None = None
    if req.live:
        if views is None:
            raise UserError("live: this service streams no job live", field="live")
        jobs.check_free("vehicle")
        reservation = views.reserve()
    try:
        spec, work = trial_work(req, devices, jobs.store, (views, reservation) if views and reservation else None)
        request = {"spec": spec.to_dict(), **req.model_dump(exclude_none=True)}
        return jobs.start(
            spec.kind, "vehicle", request, work, on_end=reservation.release if reservation is not None else None
        )
    except BaseException:  # no job: the slot is free again at once
        if reservation is not None:
            reservation.release()
        raise


def submit_calibration(req: CalibrationRequest, devices: Devices, jobs: JobManager) -> dict[str, Any]:
    """Start a stand sweep and its fit as a job on the stand."""
    check_storable(req.model_dump(exclude_none=True))
    _spec, work = calibration_work(req, devices, jobs.store)
    return jobs.start("calibration", "stand", req.model_dump(exclude_none=True), work)


def submit_sweep(req: SweepRequest, devices: Devices, jobs: JobManager) -> dict[str, Any]:
    """Start the hover grid (lockstep simulation) as a job on the simulator."""
    check_storable(req.model_dump(exclude_none=True))
    _grid, work = grid_work(req, devices)
    return jobs.start("sweep", "simulator", req.model_dump(exclude_none=True), work)


# --- trials ----------------------------------------------------------------------------------
def trial_spec(req: TrialRequest) -> TrialSpec:
    """The request as a validated spec: the shipped ``base`` with the request's fields over it."""
    doc: dict[str, Any] = {}
    if req.base is not None:
        doc, _text = read_toml(shipped(TRIALS_DIR, req.base, "trial spec", "base"), "trial spec")
    for key, value in req.spec_doc().items():
        if isinstance(value, dict):
            table = doc.setdefault(key, {})
            table.update(value)
        else:
            doc[key] = value
    return parse_trial_spec(doc, kind=req.kind)


def trial_work(
    req: TrialRequest, devices: Devices, store: JobStore, live: tuple[LiveViews, Reservation] | None = None
) -> tuple[TrialSpec, Work]:
    """The trial's spec and work; with ``live``, the flight streamed to a Rerun viewer of the job's own
    (:mod:`bench.service.rerun_live`), open from before the flight until it is over."""
    spec = trial_spec(req)
    connect, arms = devices.trial_links()
    expected_s = TRIAL_OVERHEAD_S + (
        spec.hover_s if spec.kind == "hover" else spec.settle_s + spec.carry_s + spec.after_s
    )

    def work(ctx: JobContext) -> tuple[str, dict[str, Any]]:
        control = TrialControl()
        ctx.on_stop(lambda reason, estop: control.estop(reason) if estop else control.abort(reason))
        view: JobLiveView | None = None
        if live is not None:  # first (a viewer that does not start fails the job before anything else), and on
            ctx.report(None, "starting the live view")  # this thread: its server ends with the thread at worst
            view = JobLiveView(*live, ctx.job_id)
            ctx.show_live_view(view.open())
        try:
            record = unused(devices.config.recordings / recording_name(ctx.job_id, f"{spec.kind}.mcap"))
            record.parent.mkdir(parents=True, exist_ok=True)
            store.update(ctx.job_id, recording=record.name)  # written before the recording is begun
            sim_params = devices.sim_params if connect is None and devices.sim_params.is_file() else None

            def to_hub(sample: dict[str, Any]) -> None:
                ctx.hub.update("vehicle", {"job": ctx.job_id, **sample})
                ctx.report(sample["t_s"] / expected_s, f"{sample['t_s']:.0f} s  {sample['phase']}")

            summary = run_trial(
                spec,
                record,
                connect=connect,
                arms=arms,
                progress=lambda line: ctx.report(None, line.strip()),
                control=control,
                live=to_hub,
                sim_params=sim_params,
                on_recorder=view.view.attach if view is not None else None,
            )
        finally:
            if view is not None:  # the flight is over, however it ended: closed before the job's end is written
                ctx.show_live_view(None)
                sent = view.close()
        if view is not None:
            summary["live"] = sent
        summary["recording"] = record.name  # the data folder's name, not this machine's path
        return ("aborted" if summary["aborted"] else "succeeded"), summary

    return spec, work


# --- calibrations ----------------------------------------------------------------------------
def sweep_spec(req: CalibrationRequest) -> SweepSpec:
    if req.sweep is not None and req.spec is not None:
        raise SpecError("give sweep (a shipped spec's name) or spec (a whole spec), not both", field="spec")
    if req.spec is not None:
        return parse_sweep_spec(req.spec)
    return load_sweep_spec(shipped(SWEEPS_DIR, req.sweep or "default", "sweep spec", "sweep"))


def calibration_work(req: CalibrationRequest, devices: Devices, store: JobStore) -> tuple[SweepSpec, Work]:
    spec = sweep_spec(req)
    url = devices.stand_url()
    if req.activate and devices.backend != "hw":
        raise UserError(
            "activate: only a calibration on the real stand (backend hw) may become current", field="activate"
        )

    def work(ctx: JobContext) -> tuple[str, dict[str, Any]]:
        from bench.trials.calibration.calibrate import calibrate_stand

        out = job_outputs(devices.config, ctx.job_id)
        with open_stand(url, limits=spec.limits, slew_us_per_s=spec.slew_us_per_s, watchdog_s=spec.watchdog_s) as stand:
            ctx.on_stop(lambda reason, _estop: stand.estop(reason))
            devices.stand_opened(stand, ctx.job_id)
            try:
                with _stand_to_live(stand, ctx):
                    outcome = calibrate_stand(
                        stand,
                        spec,
                        out,
                        source_path=url,
                        activate=req.activate,
                        progress=lambda fraction, text: ctx.report(fraction, text),
                        drop_outliers=req.drop_outliers,
                    )
            finally:
                devices.stand_closed()
        summary = outcome.summary()
        summary["recording"] = _into_recordings(outcome.recording_path, devices, ctx.job_id)
        store.update(ctx.job_id, recording=summary["recording"])
        if outcome.record_path is not None and summary["recording"]:  # the record names where the file is now
            rerecord(outcome.record_path, devices.config.recordings / str(summary["recording"]))
        summary["plot"] = f"/api/jobs/{ctx.job_id}/plot" if outcome.plot_path else None
        for key in ("record", "plateaus_csv"):
            summary[key] = Path(str(summary[key])).name if summary.get(key) else None
        sweep = outcome.sweep
        if sweep is not None and sweep.stopped_by is not None:
            summary["error"] = f"sweep stopped: {sweep.stopped_by}"
            return "aborted", summary
        if outcome.rejected:
            summary["error"] = f"fit rejected, not made current: {'; '.join(outcome.rejected_because)}"
            return "failed", summary
        return "succeeded", summary

    return spec, work


@contextlib.contextmanager
def _stand_to_live(stand: Any, ctx: JobContext) -> Iterator[None]:
    """The stand's latest sample into the live stream at :data:`LIVE_STAND_HZ` while the block runs."""
    done = threading.Event()

    def pump() -> None:
        while not done.wait(1.0 / LIVE_STAND_HZ):
            sample = getattr(stand, "last_sample", None)
            if sample is not None:
                ctx.hub.update("stand", {"job": ctx.job_id, **stand_sample(sample)})

    thread = threading.Thread(target=pump, name="stand-live", daemon=True)
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join(1.0)


def _into_recordings(path: Path | None, devices: Devices, job_id: int) -> str | None:
    """Move a job's recording into the recordings folder (where the API lists it); its new name."""
    if path is None or not path.is_file():
        return None
    target = unused(devices.config.recordings / recording_name(job_id, path.name))
    target.parent.mkdir(parents=True, exist_ok=True)
    path.replace(target)
    return target.name


# --- the hover grid --------------------------------------------------------------------------
def grid_work(req: SweepRequest, devices: Devices) -> tuple[Any, Work]:
    from bench.trials.sweep.grid import load_grid, parse_grid

    if req.grid is not None and req.spec is not None:
        raise SpecError("give grid (a shipped grid's name) or spec (a whole grid), not both", field="spec")
    grid = (
        parse_grid(req.spec)
        if req.spec is not None
        else load_grid(shipped(SWEEPS_DIR, req.grid or "paper_hover_grid", "grid spec", "grid"))
    )
    total = len(grid.runs()) + (1 if grid.grasp_enabled else 0)

    def work(ctx: JobContext) -> tuple[str, dict[str, Any]]:
        from bench.trials.sweep.runner import run_sweep

        def progress(line: str) -> None:
            m = re.match(r"\[(\d+)/(\d+)\]", line)
            ctx.progress(int(m.group(1)) / int(m.group(2)) if m else None, line)  # raises once stopped

        report = run_sweep(grid, job_outputs(devices.config, ctx.job_id), workers=req.workers, progress=progress)
        out = plain(dataclasses.asdict(report))
        out["runs"] = total
        return "succeeded", out

    return grid, work
