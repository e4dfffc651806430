"""The service end to end over HTTP, on the simulated backend: a calibration and a hover trial run to
completion side by side (two devices), followed on the live stream; 401 without the token, 409 for a
second job on a busy device; a recording downloaded and read by ``bench info``."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
from typing import Any

import pytest
from websockets.sync.client import connect as ws_connect

from tests.service.conftest import SHORT_HOVER, TOKEN, Service

#: the simulated stand's gamma (bench.sim.stand.constants: 8.9 W/N^1.5): what the fit must find
SIM_GAMMA = 8.9

pytestmark = pytest.mark.slow


def test_moving_anything_needs_the_token(service: Service) -> None:
    with service.client() as c:
        for method, path, body in (
            ("POST", "/api/trials", SHORT_HOVER),
            ("POST", "/api/calibrations", {"sweep": "quick"}),
            ("POST", "/api/sweeps", {}),
            ("POST", "/api/params/push", None),
            ("DELETE", "/api/recordings/x.mcap", None),
        ):
            for headers in ({}, {"Authorization": "Bearer wrong-token-000"}, {"Authorization": TOKEN}):
                r = c.request(method, path, json=body, headers=headers)
                assert r.status_code == 401, (method, path, headers, r.text)
                assert r.json()["field"] == "authorization"
        assert c.get("/api/jobs").json() == []  # nothing was started
        assert c.get("/api/devices").status_code == 200  # reading is open on loopback


def test_bad_bodies_are_422_naming_the_field(service: Service) -> None:
    cases = [
        ({"kind": "hover", "payload": {"mass_kg": 9.0}}, "payload.mass_kg"),
        ({"kind": "hover", "flight": {"hovr_s": 3}}, "flight.hovr_s"),
        ({"kind": "hover", "flight": {"takeoff_alt_m": 9}, "limits": {"max_altitude_m": 5}}, "flight.takeoff_alt_m"),
        ({"kind": "swim"}, "kind"),
        ({"base": "../../etc/passwd"}, "base"),
        ({"base": "nosuch"}, "base"),
        ({"kind": "hover", "payload": {"at_m": [0.0, 0.5]}}, "payload.at_m.1"),
    ]
    with service.client() as c:
        for body, field in cases:
            r = c.post("/api/trials", json=body, headers=service.auth)
            assert r.status_code == 422, (body, r.text)
            assert r.json()["field"] == field, r.json()
        # NaN is not JSON, but Python clients send it: refused too
        r = c.post(
            "/api/trials",
            content='{"kind": "hover", "payload": {"mass_kg": NaN}}',
            headers={**service.auth, "Content-Type": "application/json"},
        )
        assert r.status_code == 422 and r.json()["field"] == "payload.mass_kg"
        r = c.post("/api/calibrations", json={"sweep": "quick", "spec": {}}, headers=service.auth)
        assert r.status_code == 422 and r.json()["field"] == "spec"
        assert c.get("/api/recordings/..%2F..%2Fjobs.sqlite").status_code in (404, 422)
        assert c.get("/api/recordings/jobs.sqlite").status_code == 422  # not a recording's name
        assert c.get("/api/jobs").json() == []


def test_a_calibration_and_a_hover_to_completion_followed_live(service: Service, tmp_path) -> None:
    with service.client() as c:
        trial = c.post("/api/trials", json=SHORT_HOVER, headers=service.auth)
        assert trial.status_code == 202, trial.text
        trial_id = trial.json()["id"]
        # the vehicle is single: a second trial is refused, naming the one that flies
        second = c.post("/api/trials", json=SHORT_HOVER, headers=service.auth)
        assert second.status_code == 409 and f"job {trial_id}" in second.json()["detail"]
        cal = c.post("/api/calibrations", json={"sweep": "quick"}, headers=service.auth)
        assert cal.status_code == 202, cal.text  # the stand is another device
        cal_id = cal.json()["id"]
        again = c.post("/api/calibrations", json={"sweep": "quick"}, headers=service.auth)
        assert again.status_code == 409 and f"job {cal_id}" in again.json()["detail"]

    # two clients follow the stream at once; the first until the trial has ended
    second_client: list[dict[str, Any]] = []

    def follow() -> None:
        with ws_connect(service.url.replace("http", "ws") + "/api/live") as ws:
            for _ in range(40):
                second_client.append(json.loads(ws.recv(timeout=10)))

    other = threading.Thread(target=follow)
    other.start()
    flew: list[bool] = []

    def both_ended(m: dict[str, Any]) -> bool:  # after the trial was seen flying
        flew.append(bool(m.get("vehicle")))
        return any(flew) and "vehicle" not in m["jobs"] and "stand" not in m["jobs"]

    seen = service.live(both_ended)
    assert "vehicle" not in seen[-1] and "stand" not in seen[-1]  # the ended jobs' sections went with them
    other.join(30)
    assert len(second_client) == 40
    vehicle = [m["vehicle"] for m in seen if m.get("vehicle") and m["vehicle"]["job"] == trial_id]
    assert len(vehicle) > 20
    assert all(len(v["rotor_thrust_n"]) == 4 and len(v["theta_deg"]) == 4 for v in vehicle)
    assert all(v["faulted_arms"] == [] for v in vehicle)  # every servo of the twin answered
    assert {v["phase"] for v in vehicle} >= {"hold"}
    hovering = [v for v in vehicle if v["phase"] == "hold"]
    # hovering, the four thrusts carry the vehicle: their sum is m g (2.0 kg, no payload) within 10 %
    assert sum(hovering[-1]["rotor_thrust_n"]) == pytest.approx(2.0 * 9.80665, rel=0.10)
    progress = [m["jobs"]["vehicle"]["progress"] for m in seen if "vehicle" in m["jobs"]]
    assert progress == sorted(progress) and progress[-1] > progress[0]
    assert any(m.get("stand") and m["stand"]["job"] == cal_id and m["stand"]["throttle_us"] > 1100 for m in seen)
    seqs = [m["seq"] for m in seen]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    # a bounded rate: never more than 20 Hz (plus slack for the first tick)
    span_s = seen[-1]["time_unix_s"] - seen[0]["time_unix_s"]
    assert len(seen) <= 20 * span_s * 1.1 + 2

    t = service.wait_job(trial_id)
    assert t["status"] == "succeeded", t
    summary = t["result"]
    assert summary["aborted"] is None and summary["landed"] is True
    assert summary["position_error_rms_m"]["z"] < 0.2
    cal_job = service.wait_job(cal_id)
    assert cal_job["status"] == "succeeded", cal_job
    fit = cal_job["result"]
    lo, hi = fit["gamma_ci95"]
    assert lo - 0.1 <= SIM_GAMMA <= hi + 0.1 and fit["status"] == "accepted"

    with service.client() as c:
        names = {r["name"]: r for r in c.get("/api/recordings").json()}
        assert t["recording"] in names and cal_job["recording"] in names
        assert names[t["recording"]]["job_id"] == trial_id
        assert names[t["recording"]]["metadata"]["trial"] == "hover"
        got = c.get(f"/api/recordings/{t['recording']}")
        assert got.status_code == 200
        plot = c.get(f"/api/jobs/{cal_id}/plot")
        assert plot.status_code == 200 and plot.content[:8] == b"\x89PNG\r\n\x1a\n"
        history = c.get("/api/jobs").json()
        assert [j["id"] for j in history][:2] == sorted([trial_id, cal_id], reverse=True)
    downloaded = tmp_path / "downloaded.mcap"
    downloaded.write_bytes(got.content)
    info = subprocess.run(
        [sys.executable, "-m", "bench.cli", "info", str(downloaded), "--json"], capture_output=True, text=True
    )
    assert info.returncode == 0, info.stderr
    topics = json.loads(info.stdout)["topics"]
    assert "/vehicle/rotors" in topics or any(name.startswith("/vehicle") for name in topics)
