"""The job manager's answers the routes rely on: which running job writes a recording (a delete is
refused while one does), and a job's recording named after it."""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

from bench.service.jobs import JobContext, JobManager, job_of_recording, recording_name
from bench.service.live import LiveHub
from bench.service.store import JobStore


def test_the_running_job_that_writes_a_recording_is_found_until_it_ends(tmp_path: Path) -> None:
    store = JobStore(tmp_path / "jobs.sqlite")
    jobs = JobManager(store, LiveHub())
    started, release = threading.Event(), threading.Event()

    def work(ctx: JobContext) -> tuple[str, dict[str, Any]]:
        store.update(ctx.job_id, recording=recording_name(ctx.job_id, "hover.mcap"))
        started.set()
        release.wait(10)
        return "succeeded", {}

    job = jobs.start("hover", "vehicle", {}, work)
    try:
        assert started.wait(10)
        name = recording_name(job["id"], "hover.mcap")
        assert jobs.writing(name) == ("vehicle", job["id"])
        assert jobs.writing("job-999-hover.mcap") is None and jobs.writing("stand_sweep.mcap") is None
    finally:
        release.set()
        jobs.join(10)
    assert jobs.writing(name) is None  # it ended: the recording is its own again
    assert store.get(job["id"])["recording"] == name  # the history still says who made it
    store.close()


def test_a_recording_name_says_its_job() -> None:
    assert recording_name(7, "hover.mcap") == "job-7-hover.mcap"
    assert job_of_recording("job-7-hover.mcap") == 7
    assert job_of_recording(recording_name(12, "stand_sweep.mcap")) == 12
    for other in ("stand_sweep.mcap", "job-x-hover.mcap", "job-.mcap", "jobs-7-hover.mcap", "hover-job-7.mcap"):
        assert job_of_recording(other) is None, other
