"""E-stop during a trial with the stand motor running: the vehicle lands, the stand stops, both jobs end
``stopped``. Then a restart of the service finds the history, a job it cut short marked ``interrupted``."""

from __future__ import annotations

import pytest

from bench.telemetry.reader import open_recording
from tests.service.conftest import Service, long_sweep, start_service, stop_service

pytestmark = pytest.mark.slow


def test_estop_lands_the_vehicle_stops_the_stand_and_ends_the_jobs(service: Service) -> None:
    with service.client() as c:
        trial = c.post("/api/trials", json={"kind": "hover", "flight": {"hover_s": 60}}, headers=service.auth)
        assert trial.status_code == 202, trial.text
        trial_id = trial.json()["id"]
        service.live(lambda m: (m.get("vehicle") or {}).get("phase") == "hold")
        cal = c.post("/api/calibrations", json={"spec": long_sweep(60)}, headers=service.auth)
        assert cal.status_code == 202, cal.text
        cal_id = cal.json()["id"]
        service.live(lambda m: (m.get("stand") or {}).get("job") == cal_id and m["stand"]["throttle_us"] > 1150)
        devices = c.get("/api/devices").json()
        assert devices["stand"]["in_use_by"] == cal_id and devices["vehicle"]["in_use_by"] == trial_id
        stop = c.post("/api/estop")  # no token: a stop never waits for one
        assert stop.status_code == 200, stop.text
        body = stop.json()
        assert sorted(body["jobs"]) == sorted([trial_id, cal_id])
        assert "ESTOP sent" in body["stand"] and f"job {trial_id}" in body["vehicle"]
    t = service.wait_job(trial_id, timeout_s=60)
    assert t["status"] == "stopped" and t["error"] == "e-stop", t
    assert t["result"]["aborted"] == "e-stop"
    assert t["result"]["landed"] is True  # the simulator's own word: on the ground
    s = service.wait_job(cal_id, timeout_s=60)
    assert s["status"] == "stopped", s
    # the stand's recording: the motor was running, and the sweep's last commands are the e-stop at minimum
    rec = open_recording(service.data / "recordings" / s["recording"])
    topics = rec.by_topic(["/stand/sample", "/stand/command"])
    assert any(m.throttle_us > 1150 for m in topics["/stand/sample"].messages)
    commands = topics["/stand/command"].messages
    estops = [m for m in commands if "e-stop" in m.reason]
    assert estops and all(m.throttle_us == 1000 for m in commands[commands.index(estops[0]) :])
    assert s["result"]["complete"] is False


def test_a_restart_keeps_the_history_and_marks_the_cut_job(tmp_path) -> None:
    (tmp_path / "store").mkdir()
    svc = start_service(tmp_path / "data", tmp_path / "store", tmp_path / "serve.log")
    try:
        with svc.client() as c:
            done = c.post("/api/calibrations", json={"sweep": "quick"}, headers=svc.auth).json()["id"]
            assert svc.wait_job(done)["status"] == "succeeded"
            cut = c.post("/api/calibrations", json={"spec": long_sweep(60)}, headers=svc.auth).json()["id"]
            svc.live(lambda m: (m.get("stand") or {}).get("job") == cut)
    finally:
        stop_service(svc, kill=True)  # SIGKILL: no shutdown handler runs, as after a power cut
    again = start_service(tmp_path / "data", tmp_path / "store", tmp_path / "serve.log")
    try:
        with again.client() as c:
            jobs = {j["id"]: j for j in c.get("/api/jobs").json()}
        assert jobs[done]["status"] == "succeeded" and jobs[done]["result"]["status"] == "accepted"
        assert jobs[cut]["status"] == "interrupted" and "service stopped" in jobs[cut]["error"]
        assert f"marked interrupted: {cut}" in (tmp_path / "serve.log").read_text()
    finally:
        stop_service(again)
