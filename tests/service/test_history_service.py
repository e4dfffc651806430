"""The history against what happens to a running ``bench serve`` (its own process, reached over real
HTTP): a second service on the same data folder, a kill -9 in the middle of a calibration, a damaged
history file, and parameter requests racing each other and a trial for the vehicle."""

from __future__ import annotations

import datetime as _dt
import json
import os
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import httpx
import pytest

from bench.telemetry.reader import open_recording
from tests.service.conftest import TOKEN, Service, free_tcp_port, long_sweep, start_service, stop_service

pytestmark = pytest.mark.slow


def serve_once(data: Path, *extra: str, timeout_s: float = 60.0) -> subprocess.CompletedProcess[str]:
    """``bench serve`` on ``data`` that is expected to refuse to start: its exit status and output."""
    cmd = [sys.executable, "-m", "bench.cli", "serve", "--port", str(free_tcp_port()), "--data", str(data)]
    env = {k: v for k, v in os.environ.items() if k != "BENCH_TOKEN"}
    return subprocess.run([*cmd, "--token", TOKEN, *extra], capture_output=True, text=True, timeout=timeout_s, env=env)


def running_calibration(svc: Service, steps: int = 40) -> dict[str, Any]:
    """A long stand sweep on the simulated stand, once the history says it runs and it has made progress."""
    with svc.client() as c:
        job = c.post("/api/calibrations", json={"spec": long_sweep(steps)}, headers=svc.auth)
        assert job.status_code == 202, job.text
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            now: dict[str, Any] = c.get(f"/api/jobs/{job.json()['id']}").json()
            if now["status"] == "running" and now["progress"] > 0:
                return now
            time.sleep(0.2)
    raise AssertionError(f"the calibration never got going: {now}")


def utc(text: str) -> _dt.datetime:
    return _dt.datetime.fromisoformat(text.replace("Z", "+00:00"))


def test_a_second_service_on_the_same_data_folder_exits_naming_the_owner(tmp_path: Path) -> None:
    (tmp_path / "store").mkdir()
    first = start_service(tmp_path / "data", tmp_path / "store", tmp_path / "first.log")
    try:
        job = running_calibration(first)
        second = serve_once(first.data)
        lines = second.stderr.strip().splitlines()
        assert second.returncode == 2, second.stderr
        assert len(lines) == 1 and "Traceback" not in second.stderr, second.stderr
        port = first.url.rsplit(":", 1)[1]
        assert f"pid {first.proc.pid}" in lines[0] and f":{port}/" in lines[0], lines[0]
        with first.client() as c:
            now = c.get(f"/api/jobs/{job['id']}").json()
            assert now["status"] == "running" and now["error"] is None  # untouched, still cancellable
            assert c.post(f"/api/jobs/{job['id']}/cancel", headers=first.auth).status_code == 200
        assert first.wait_job(job["id"])["status"] == "cancelled"
    finally:
        stop_service(first)


def test_after_kill_9_the_cut_calibration_is_recovered_into_the_recordings_and_ends_when_last_alive(
    tmp_path: Path,
) -> None:
    (tmp_path / "store").mkdir()
    svc = start_service(tmp_path / "data", tmp_path / "store", tmp_path / "serve.log")
    try:
        job = running_calibration(svc)
        time.sleep(1.5)  # a few flushes of the recording
    finally:
        stop_service(svc, kill=True)
    killed = _dt.datetime.now(_dt.UTC)
    time.sleep(1.5)  # the restart is later than the kill: a finished_utc of the restart would show
    assert list((svc.data / "jobs" / str(job["id"])).glob("*.mcap"))  # stranded there by the kill
    again = start_service(svc.data, svc.store, tmp_path / "again.log")
    try:
        with again.client() as c:
            cut = c.get(f"/api/jobs/{job['id']}").json()
            listed = {r["name"]: r for r in c.get("/api/recordings").json()}
    finally:
        stop_service(again)
    assert cut["status"] == "interrupted"
    assert utc(cut["started_utc"]) <= utc(cut["finished_utc"]) <= killed, (cut["finished_utc"], killed)
    name = cut["recording"]
    assert name == f"job-{job['id']}-stand_sweep.mcap"
    assert not list((svc.data / "jobs" / str(job["id"])).glob("*.mcap"))  # nothing stranded
    assert listed[name]["truncated"] is False
    rec = open_recording(svc.data / "recordings" / name)
    assert not rec.truncated and rec.summary().message_count > 0
    log = (tmp_path / "again.log").read_text()
    assert f"job {job['id']}: its recording stand_sweep.mcap moved" in log
    assert "lock was left by a service that is gone" in log  # the kill -9 left it: taken over


@pytest.mark.parametrize(
    ("content", "said"),
    [
        (b"", "is empty (0 bytes)"),
        (b"this is not a database\n" * 50, "not an SQLite file"),
        (b"SQLite format 3\x00" + bytes(range(256)) * 16, "jobs.sqlite"),
    ],
    ids=["empty", "foreign", "damaged"],
)
def test_a_damaged_history_is_refused_in_one_line_or_kept_aside(tmp_path: Path, content: bytes, said: str) -> None:
    data = tmp_path / "data"
    data.mkdir()
    (data / "jobs.sqlite").write_bytes(content)
    refused = serve_once(data)
    assert refused.returncode == 2 and "Traceback" not in refused.stderr, refused.stderr
    (line,) = refused.stderr.strip().splitlines()
    assert said in line and str(data / "jobs.sqlite") in line and "--new-history" in line, line
    assert (data / "jobs.sqlite").read_bytes() == content  # refused, not touched
    (tmp_path / "store").mkdir()
    port = free_tcp_port()
    cmd = [sys.executable, "-m", "bench.cli", "serve", "--port", str(port), "--data", str(data), "--token", TOKEN]
    log = tmp_path / "serve.log"
    with open(log, "w") as out:
        proc = subprocess.Popen([*cmd, "--new-history"], stdout=out, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                if httpx.get(f"http://127.0.0.1:{port}/api/jobs", timeout=1).json() == []:
                    break
            except httpx.HTTPError:
                time.sleep(0.2)
        else:
            raise AssertionError(log.read_text())
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(30)
    (kept,) = [p for p in data.glob("jobs.sqlite.damaged-*") if not p.name.endswith(("-wal", "-shm"))]
    assert kept.read_bytes() == content
    assert f"kept as {kept.name}" in log.read_text() and "Traceback" not in log.read_text()


def test_parameter_requests_hold_the_vehicle_against_each_other_and_a_trial(service: Service) -> None:
    """Six pushes at once: one holds the vehicle, five get 409, and so does a trial asked meanwhile.

    The trial is asked once a 409 naming the push is back (the winner holds the vehicle then). A
    round proves something only if the winner's answer came back after the trial's: one where the
    winner answered before or while the trial was asked is flown again (a push takes far longer
    than a 409)."""
    for _round in range(3):
        answers: list[tuple[httpx.Response, float]] = []  # each push's answer and when it came back
        go = threading.Barrier(6)

        def push(answers: list[tuple[httpx.Response, float]] = answers, go: threading.Barrier = go) -> None:
            go.wait()
            with service.client() as c:
                answer = c.post("/api/params/push", headers=service.auth)
                answers.append((answer, time.monotonic()))

        pushes = [threading.Thread(target=push) for _ in range(6)]
        for t in pushes:
            t.start()
        deadline = time.monotonic() + 30.0
        while not any(a.status_code == 409 for a, _t in answers) and time.monotonic() < deadline:
            time.sleep(0.005)
        with service.client() as c:
            trial = c.post("/api/trials", json={"kind": "hover", "flight": {"hover_s": 5}}, headers=service.auth)
            trial_back = time.monotonic()
            if trial.status_code == 202:  # a flight beside the pushes (the defect, unless the winner ended first)
                c.post("/api/estop")
                service.wait_job(trial.json()["id"])
        for t in pushes:
            t.join(60)
        if any(a.status_code == 200 and back <= trial_back for a, back in answers):  # the winner ended first
            continue
        codes = sorted(a.status_code for a, _t in answers)
        assert trial.status_code == 409 and trial.json()["field"] == "device", trial.text
        assert codes == [200, 409, 409, 409, 409, 409], [a.text for a, _t in answers]
        assert all("parameter push" in a.json()["detail"] for a, _t in answers if a.status_code == 409)
        return
    pytest.fail("in 3 rounds the winning push answered before the trial was answered beside it")


def test_a_pulled_parameter_file_never_takes_an_existing_name(service: Service) -> None:
    folder = service.data / "params"
    folder.mkdir(parents=True, exist_ok=True)
    now = _dt.datetime.now(_dt.UTC)
    earlier = {}  # what an earlier pull of each of the next seconds would have left, by the old naming
    for k in range(-2, 90):
        name = f"pulled-{(now + _dt.timedelta(seconds=k)).strftime('%Y%m%dT%H%M%SZ')}.params"
        earlier[name] = f"# an earlier pull {k}\n"
        (folder / name).write_text(earlier[name])
    with service.client() as c:
        first = c.post("/api/params/pull", headers=service.auth).json()
        second = c.post("/api/params/pull", headers=service.auth).json()
    assert first["file"] != second["file"]
    assert first["file"] not in earlier and second["file"] not in earlier
    assert all((folder / name).read_text() == text for name, text in earlier.items())
    assert (folder / first["file"]).is_file() and (folder / second["file"]).is_file()


def test_the_lock_names_the_service_and_is_emptied_when_it_stops(tmp_path: Path) -> None:
    """The data folder's lock is written as JSON naming the service, and emptied when it stops in order."""
    (tmp_path / "store").mkdir()
    svc = start_service(tmp_path / "data", tmp_path / "store", tmp_path / "serve.log")
    try:
        doc = json.loads((svc.data / "service.lock").read_text())
        assert doc["pid"] == svc.proc.pid and doc["port"] == int(svc.url.rsplit(":", 1)[1])
    finally:
        stop_service(svc)
    assert (svc.data / "service.lock").read_text() == ""
    with sqlite3.connect(svc.data / "jobs.sqlite") as db:
        assert db.execute("PRAGMA quick_check").fetchone()[0] == "ok"
