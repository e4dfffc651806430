"""A full disk under a running ``bench serve``: the data folder on a small tmpfs of its own, filled
while a calibration runs. The job's end cannot be written: it must keep its device and show
``failed`` with why, nothing new may start on that device, a new job elsewhere is a one-line 503
(no job made), cancel says what happened; once there is room again the true end is written and the
device is free, and the history file says so after the service stops."""

from __future__ import annotations

import contextlib
import errno
import os
import sqlite3
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.service.conftest import Service, start_service, stop_service
from tests.service.test_history_service import running_calibration

pytestmark = pytest.mark.slow
FS_SIZE = "48m"


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A tmpfs of :data:`FS_SIZE` mounted for the test (skipped where mounting is not allowed)."""
    mount = tmp_path / "disk"
    mount.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={FS_SIZE}", "tmpfs", str(mount)], capture_output=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here (needs root or CAP_SYS_ADMIN): {done.stderr.decode().strip()}")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)


def fill(folder: Path) -> Path:
    """A file that takes every free byte of ``folder``'s filesystem."""
    filler = folder / "filler"
    with open(filler, "wb") as f:
        block = b"\0" * (1 << 20)
        with contextlib.suppress(OSError):
            while True:
                f.write(block)
                f.flush()
        for size in (4096, 512, 1):  # the last pages
            with contextlib.suppress(OSError):
                while True:
                    os.write(f.fileno(), b"\0" * size)
    st = os.statvfs(folder)
    assert st.f_bavail == 0, st
    with pytest.raises(OSError) as full, open(folder / "probe", "wb") as probe:
        probe.write(b"x" * 8192)
        probe.flush()
    assert full.value.errno == errno.ENOSPC
    return filler


def job(svc: Service, job_id: int) -> dict[str, Any]:
    with svc.client() as c:
        got: dict[str, Any] = c.get(f"/api/jobs/{job_id}").json()
        return got


def test_a_full_disk_keeps_the_device_and_shows_the_job_failed_until_its_end_is_written(small_disk: Path) -> None:
    (small_disk / "store").mkdir()
    svc = start_service(small_disk / "data", small_disk / "store", small_disk.parent / "serve.log")
    try:
        cal = running_calibration(svc)
        filler = fill(small_disk)
        with svc.client() as c:
            assert c.post(f"/api/jobs/{cal['id']}/cancel", headers=svc.auth).status_code == 200
            deadline = time.monotonic() + 30
            while (now := job(svc, cal["id"]))["status"] == "running" and time.monotonic() < deadline:
                time.sleep(0.2)
            # its end is not in the history: shown as failed, and why
            assert now["status"] == "failed", now
            assert "history could not be written" in now["error"] and "ended cancelled" in now["error"], now
            listed = c.get("/api/jobs")
            assert listed.status_code == 200 and listed.json()[0]["status"] == "failed"
            # the device stays reserved: no new job on it
            again = c.post("/api/calibrations", json={"sweep": "quick"}, headers=svc.auth)
            assert again.status_code == 409 and again.json()["field"] == "device", again.text
            assert f"job {cal['id']}" in again.json()["detail"]
            # a job elsewhere cannot be made: one line, no job
            trial = c.post("/api/trials", json={"kind": "hover"}, headers=svc.auth)
            assert trial.status_code == 503 and "full" in trial.json()["detail"], trial.text
            assert len(c.get("/api/jobs").json()) == 1
            cancel = c.post(f"/api/jobs/{cal['id']}/cancel", headers=svc.auth)
            assert cancel.status_code == 409 and "has ended" in cancel.json()["detail"], cancel.text
            # room again: the true end is written and the device is free
            filler.unlink()
            deadline = time.monotonic() + 20
            while (now := job(svc, cal["id"]))["status"] == "failed" and time.monotonic() < deadline:
                time.sleep(0.2)
            assert now["status"] == "cancelled", now
            free = c.post("/api/calibrations", json={"sweep": "quick"}, headers=svc.auth)
            assert free.status_code == 202, free.text
            assert svc.wait_job(free.json()["id"])["status"] == "succeeded"
    finally:
        stop_service(svc)
    with sqlite3.connect(f"file:{svc.data / 'jobs.sqlite'}?mode=ro", uri=True) as db:
        rows = dict(db.execute("SELECT id, status FROM jobs").fetchall())
    assert rows == {cal["id"]: "cancelled", cal["id"] + 1: "succeeded"}
    assert "Traceback" not in (small_disk.parent / "serve.log").read_text()
