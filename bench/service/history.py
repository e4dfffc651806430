"""The data folder's history opened true: ids above every file's, and what a killed service left put right.

:func:`open_history` opens ``DATA/jobs.sqlite`` (:class:`~bench.service.store.JobStore`) with

* an id floor: the highest job id any file of the data folder carries (``recordings/job-ID-*``,
  ``jobs/ID/``), so a new history (the old one reset or set aside) never gives a new job the name of
  an old job's recording or outputs;
* when each job a killed service left running was last known alive: the later of its last write
  and its recording's last write (the recorder flushes every ~0.2 s);

then puts right the files of the jobs it marked ``interrupted``: a recording cut by the kill is
rewritten whole (:func:`bench.telemetry.recover.recover`, as ``bench recover``; every readable
message kept), a calibration's recording left in its ``jobs/ID/`` folder is moved into the
recordings (where the API lists it) and the job names it. What was done is one line each in
``notes``, which ``bench serve`` prints.
"""

from __future__ import annotations

import datetime as _dt
import logging
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bench.errors import RecordingError
from bench.service.config import ServiceConfig
from bench.service.jobs import recording_name
from bench.service.store import HistoryError, JobStore, move_aside

log = logging.getLogger(__name__)

HISTORY = "jobs.sqlite"
_JOB_FILE = re.compile(r"^job-(\d{1,18})-")


@dataclass
class Opened:
    store: JobStore
    #: one line per thing put right at start
    notes: list[str] = field(default_factory=list)


def history_path(config: ServiceConfig) -> Path:
    return config.data / HISTORY


def highest_file_id(config: ServiceConfig) -> int:
    """The highest job id a file of the data folder is named after (0 with none)."""
    ids = [0]
    for folder, pattern in ((config.recordings, _JOB_FILE), (config.outputs, re.compile(r"^(\d{1,18})$"))):
        try:
            names = os.listdir(folder)
        except OSError:
            continue
        ids += [int(m.group(1)) for n in names if (m := pattern.match(n))]
    return max(ids)


def set_aside(config: ServiceConfig) -> Path | None:
    """``bench serve --new-history``: a damaged history kept as ``jobs.sqlite.damaged-TIME`` (its new
    path), None when the history is sound or there is none."""
    path = history_path(config)
    if not path.exists():
        return None
    try:
        JobStore.check_file(path)
    except HistoryError:
        return move_aside(path)
    return None


def open_history(config: ServiceConfig) -> Opened:
    """The history of ``config``'s data folder, with the files of interrupted jobs put right."""

    def alive(job: dict[str, Any]) -> str | None:
        times = [_mtime_utc(p) for p in _job_recordings(config, job)]
        return max((t for t in times if t), default=None)

    store = JobStore(history_path(config), id_floor=highest_file_id(config), alive=alive)
    opened = Opened(store)
    for job_id in store.interrupted_at_start:
        job = store.get(job_id)
        if job is not None:
            _put_right(config, opened, job)
    return opened


def _job_recordings(config: ServiceConfig, job: dict[str, Any]) -> list[Path]:
    """The recordings a job wrote: the one the history names, and any its outputs folder holds."""
    found = []
    if job.get("recording"):
        path = config.recordings / str(job["recording"])
        if path.is_file() and not path.is_symlink():
            found.append(path)
    outputs = config.outputs / str(job["id"])
    if outputs.is_dir():
        found += sorted(p for p in outputs.glob("*.mcap") if p.is_file() and not p.is_symlink())
    return found


def _put_right(config: ServiceConfig, opened: Opened, job: dict[str, Any]) -> None:
    """An interrupted job's recordings: stranded ones moved into the recordings, cut ones made whole."""
    store, job_id = opened.store, job["id"]
    named = job.get("recording")
    for path in _job_recordings(config, job):
        if path.parent != config.recordings:  # stranded in jobs/ID/: into the recordings, under the job's name
            target = unused(config.recordings / recording_name(job_id, path.name))
            config.recordings.mkdir(parents=True, exist_ok=True)
            path.replace(target)
            opened.notes.append(f"job {job_id}: its recording {path.name} moved from jobs/{job_id}/ to {target.name}")
            path = target
            if not named:
                named = target.name
                store.update(job_id, recording=named, alive_utc=job.get("finished_utc"))
        opened.notes.extend(_made_whole(path, job_id))


def _made_whole(path: Path, job_id: int) -> list[str]:
    """A recording cut by a kill, rewritten whole in place (every readable message); what was done."""
    from bench.telemetry.reader import open_recording
    from bench.telemetry.recover import recover

    try:
        if not open_recording(path).truncated:
            return []
    except RecordingError:
        pass  # nothing readable through the summary: the scan below says what there is
    part = path.with_name(f".{path.name}.recovering")
    try:
        result = recover(path, part)
    except RecordingError as exc:
        part.unlink(missing_ok=True)
        return [f"job {job_id}: its recording {path.name} is cut and could not be recovered ({exc})"]
    stat = path.stat()
    os.replace(part, path)
    os.utime(path, (stat.st_atime, stat.st_mtime))  # it still ends when the job was last heard of
    return [f"job {job_id}: its recording {path.name} was cut by the stop; recovered {result.messages} messages"]


def unused(path: Path) -> Path:
    """``path``, or ``NAME-2.mcap``, ``NAME-3.mcap`` ... when a file has that name: nothing is overwritten."""
    k = 1
    candidate = path
    while candidate.exists() or candidate.is_symlink():
        k += 1
        candidate = path.with_name(f"{path.stem}-{k}{path.suffix}")
    return candidate


def _mtime_utc(path: Path) -> str | None:
    try:
        t = path.stat().st_mtime
    except OSError:
        return None
    return _dt.datetime.fromtimestamp(t, _dt.UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")
