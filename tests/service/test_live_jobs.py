"""A trial job streamed to Rerun while it flies (``POST /api/trials`` with ``"live": true``).

Through the real service (``bench serve`` in its own process, real HTTP) and a real Rerun client:
Rerun's own ``rerun GRPC_URL --save F.rrd`` connects to the job's stream mid-flight and writes what
it receives, read with Rerun's reader (``rerun.chunk.RrdReader``) while the vehicle flies. Two
flights: one to its end (the rows grow while it flies, end as ``bench replay`` of the job's MCAP,
the servers gone once the job has ended), one e-stopped (the e-stop answers while the view is still
up: it never waits on it; the servers gone once the job has ended). The limit, a bad ``live`` and a
viewer that does not start are answered by the app in this process, without a flight.
"""

from __future__ import annotations

import subprocess
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from fastapi.testclient import TestClient

from bench.dashboards import layout as L
from bench.dashboards.convert import build_replay, save_rrd
from bench.dashboards.live import _rerun_executable
from bench.service.api import create_app
from bench.service.config import ServiceConfig
from bench.service.rerun_live import LiveViews
from tests.dashboards.rrd_rows import rows_by_entity
from tests.service.conftest import SHORT_HOVER, TOKEN, Service, free_tcp_port
from tests.trials.test_live_trial import listening_addresses

LOOPBACK = {"0100007F"}  # 127.0.0.1, as /proc/net/tcp writes it


def wait_live(c: httpx.Client, job_id: int, timeout_s: float = 30.0) -> dict[str, Any]:
    """The job once its live view is up."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        job: dict[str, Any] = c.get(f"/api/jobs/{job_id}").json()
        if job["live_url"] is not None:
            return job
        assert job["status"] in ("queued", "running"), job
        time.sleep(0.1)
    raise AssertionError(f"job {job_id} has no live view after {timeout_s} s")


@pytest.fixture
def rerun_client(tmp_path: Path) -> Iterator[Any]:
    """Start Rerun's own client on a job's stream: ``start(grpc_url) -> (process, rrd)``."""
    procs: list[subprocess.Popen[bytes]] = []
    exe = _rerun_executable()
    assert exe is not None

    def start(grpc_url: str) -> tuple[subprocess.Popen[bytes], Path]:
        rrd = tmp_path / f"client-{len(procs)}.rrd"
        cmd = [exe, grpc_url, "--save", str(rrd), "--bind", "127.0.0.1", "--port", str(free_tcp_port())]
        procs.append(subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        return procs[-1], rrd

    yield start
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_a_bad_live_is_a_422_naming_it(service: Service) -> None:
    with service.client() as c:
        before = len(c.get("/api/jobs").json())
        for bad in ("yes", 1, None, {"mode": "web"}):
            r = c.post("/api/trials", json={**SHORT_HOVER, "live": bad}, headers=service.auth)
            assert r.status_code == 422 and r.json()["field"] == "live", (bad, r.text)
        assert len(c.get("/api/jobs").json()) == before  # no job was made


def test_a_live_job_streams_while_it_flies_ends_as_its_replay_and_its_servers_end_with_it(
    service: Service, rerun_client: Any, tmp_path: Path
) -> None:
    with service.client() as c:
        t0 = time.monotonic()
        r = c.post("/api/trials", json={**SHORT_HOVER, "live": True}, headers=service.auth)
        assert r.status_code == 202, r.text
        job_id = r.json()["id"]
        assert r.json()["request"]["live"] is True
        job = wait_live(c, job_id)
        up_s = time.monotonic() - t0
        live = job["live"]
        assert job["live_url"] == live["url"] and live["host"] == "127.0.0.1"
        assert live["url"].startswith(f"http://127.0.0.1:{live['web_port']}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A")
        assert live["grpc_url"] == f"rerun+http://127.0.0.1:{live['grpc_port']}/proxy"
        assert "ssh -N" in live["reach"] and "127.0.0.1 only" in live["reach"]
        ports = (live["web_port"], live["grpc_port"])
        for port in ports:
            assert listening_addresses(port) == LOOPBACK, port  # never beyond loopback
        with urllib.request.urlopen(live["url"], timeout=10) as page:
            assert page.status == 200 and b"<html" in page.read(4096).lower()
        listed = next(j for j in c.get("/api/jobs").json() if j["id"] == job_id)
        assert listed["live_url"] == live["url"]
        # another live trial now: the vehicle is busy, said as without live (the device first)
        busy = c.post("/api/trials", json={**SHORT_HOVER, "live": True}, headers=service.auth)
        assert busy.status_code == 409 and busy.json()["field"] == "device", busy.text

        client, rrd = rerun_client(live["grpc_url"])  # a viewer that connects mid-flight
        looks: list[tuple[float, int, str]] = []
        deadline = time.monotonic() + 60
        while len(looks) < 2 and time.monotonic() < deadline:
            time.sleep(0.5)
            job = c.get(f"/api/jobs/{job_id}").json()
            assert job["status"] == "running", f"the flight ended before the second look: {looks}"
            if rrd.exists() and rrd.stat().st_size:
                rows = rows_by_entity(rrd, tmp_path / "look.rrd").get(L.VEHICLE, 0)
                if rows and (not looks or time.monotonic() > t0 + looks[-1][0] + 2.0):
                    looks.append((time.monotonic() - t0, rows, job["message"]))
        job = service.wait_job(job_id)
        ended_s = time.monotonic() - t0
        gone = {port: listening_addresses(port) for port in ports}  # looked at as soon as the job says it ended
    print(f"live view up {up_s:.1f} s after the request; {L.VEHICLE} rows at the looks (s, rows, phase): {looks}")
    print(f"job ended {ended_s:.1f} s after the request: {job['result']['live']}")
    assert len(looks) == 2 and 0 < looks[0][1] < looks[1][1], looks  # growing while it flies
    assert job["status"] == "succeeded", job
    assert job["live_url"] is None and job["live"] is None  # it ended: no view to point at
    assert gone == {port: set() for port in ports}  # its servers ended before its end was written
    assert client.wait(15) == 0  # the client saw the stream end
    line = job["result"]["live"]
    assert line.startswith("live view: ") and "dropped" not in line and "stopped" not in line, line
    received = rows_by_entity(rrd, tmp_path / "final.rrd")
    record = service.data / "recordings" / job["recording"]
    replay = rows_by_entity(save_rrd(build_replay([record]), tmp_path / "replay.rrd"), tmp_path / "r.rrd")
    assert set(received) == set(replay)
    assert received[L.VEHICLE] == replay[L.VEHICLE] > looks[1][1]


def test_the_estop_never_waits_on_a_live_view_and_the_view_ends_with_the_job(service: Service) -> None:
    with service.client() as c:
        r = c.post("/api/trials", json={**SHORT_HOVER, "live": True}, headers=service.auth)
        assert r.status_code == 202, r.text
        job_id = r.json()["id"]
        live = wait_live(c, job_id)["live"]
        ports = (live["web_port"], live["grpc_port"])
        deadline = time.monotonic() + 60
        while "takeoff" not in c.get(f"/api/jobs/{job_id}").json()["message"] and time.monotonic() < deadline:
            time.sleep(0.2)
        t0 = time.monotonic()
        stop = c.post("/api/estop")
        answered_s = time.monotonic() - t0
        still_up = {port: listening_addresses(port) for port in ports}
        assert stop.status_code == 200 and job_id in stop.json()["jobs"], stop.text
        job = service.wait_job(job_id)
        gone = {port: listening_addresses(port) for port in ports}
    print(f"e-stop answered in {answered_s * 1000:.0f} ms ({stop.json()['elapsed_ms']} ms inside), the view still up")
    assert still_up == {port: LOOPBACK for port in ports}  # it answered before the view was closed
    assert job["status"] == "stopped" and job["result"]["landed"] is True, job
    assert job["live_url"] is None and gone == {port: set() for port in ports}
    assert job["result"]["live"].startswith("live view: "), job["result"]


# --- the app in this process: no flight ----------------------------------------------------------
def app_client(data: Path, **config: Any) -> TestClient:
    app = create_app(ServiceConfig(data=data, token=TOKEN, **config))
    return TestClient(app, base_url="http://127.0.0.1", headers={"Authorization": f"Bearer {TOKEN}"})


def test_beyond_the_live_limit_is_a_503_naming_live_and_no_job(tmp_path: Path) -> None:
    with app_client(tmp_path / "none", live_jobs=0) as c:
        r = c.post("/api/trials", json={**SHORT_HOVER, "live": True})
        assert r.status_code == 503 and r.json()["field"] == "live", r.text
        assert "--live-jobs 0" in r.json()["detail"]
        assert c.get("/api/jobs").json() == []
    with app_client(tmp_path / "one", live_jobs=1) as c:
        views: LiveViews = c.app.state.live_views  # type: ignore[attr-defined]
        held = views.reserve()  # a live view in use (as a job's would be, the vehicle aside)
        held.job_id = 41
        r = c.post("/api/trials", json={**SHORT_HOVER, "live": True})
        assert r.status_code == 503 and r.json()["field"] == "live", r.text
        assert "at most 1 live job at once" in r.json()["detail"] and "job 41" in r.json()["detail"]
        assert r.headers["Retry-After"] == "10"
        assert c.get("/api/jobs").json() == [] and views.in_use == 1
        held.release()
        held.release()  # again: nothing
        assert views.in_use == 0
        views.reserve().release()  # free again


def test_a_live_job_whose_viewer_does_not_start_fails_before_it_flies_and_holds_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr("bench.dashboards.live._rerun_executable", lambda: None)
    with app_client(tmp_path / "data") as c:
        views: LiveViews = c.app.state.live_views  # type: ignore[attr-defined]
        r = c.post("/api/trials", json={**SHORT_HOVER, "live": True})
        assert r.status_code == 202, r.text
        deadline = time.monotonic() + 30
        while (job := c.get(f"/api/jobs/{r.json()['id']}").json())["status"] in ("queued", "running"):
            assert time.monotonic() < deadline, job
            time.sleep(0.1)
        assert job["status"] == "failed" and job["error"].startswith("live: the job's Rerun viewer did not start")
        assert job["recording"] is None and job["live_url"] is None  # nothing flew, nothing was recorded
        assert views.in_use == 0  # its slot is free
        assert c.get("/api/devices").json()["vehicle"]["in_use_by"] is None


def test_the_schema_documents_live_and_beyond_loopback_the_job_spells_the_tunnel(tmp_path: Path) -> None:
    with app_client(tmp_path / "data") as c:
        schemas = c.get("/openapi.json").json()["components"]["schemas"]
    assert schemas["TrialRequest"]["properties"]["live"]["default"] is False
    assert "live_url" in schemas["JobOut"]["properties"]
    assert schemas["LiveOut"]["properties"]["host"]["const"] == "127.0.0.1"
    reach = LiveViews(ServiceConfig(data=tmp_path, host="10.0.0.5", token=TOKEN)).reach(9090, 9876)
    assert "ssh -N -L 9090:127.0.0.1:9090 -L 9876:127.0.0.1:9876 10.0.0.5" in reach, reach
    assert "127.0.0.1 only" in reach and "token" in reach
