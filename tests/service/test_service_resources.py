"""The service's other resources over HTTP: firmware parameters (on the simulated vehicle), cancelling
a trial, a recording's .rrd (read back by Rerun's own reader), deleting, the calibration store; and
the rules beyond loopback (every route and the live stream need the token)."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient
from rerun import chunk as rerun_chunk
from starlette.websockets import WebSocketDisconnect

from bench.devices.vehicle.params_file import read_params
from bench.service.api import create_app
from bench.service.config import ServiceConfig
from bench.sim.mavlink.param_table import FIRMWARE_PARAMS
from tests.service.conftest import TOKEN, Service
from tests.service.test_edges_browser import ws_token_protocol

pytestmark = pytest.mark.slow


def test_parameters_diff_push_pull_on_the_simulated_vehicle(service: Service) -> None:
    firmware = read_params(FIRMWARE_PARAMS)  # the file the simulated autopilot ships with
    with service.client() as c:
        diff = c.get("/api/params/diff").json()
        assert diff["differences"] == [] and diff["same"] == len(firmware)
        assert c.post("/api/params/push").status_code == 401
        pushed = c.post("/api/params/push", headers=service.auth).json()
        assert pushed == {"confirmed": len(firmware), "failed": {}}
        assert (service.data / "sim-vehicle.params").is_file()  # the simulated vehicle's memory
        pulled = c.post("/api/params/pull", headers=service.auth).json()
    assert pulled["count"] == len(firmware)
    names = [e.name for e in read_params(service.data / "params" / pulled["file"])]
    assert names == [e.name for e in firmware]


def test_cancel_lands_a_trial_and_its_recording_converts_to_rerun(service: Service) -> None:
    with service.client() as c:
        job = c.post("/api/trials", json={"kind": "hover", "flight": {"hover_s": 60}}, headers=service.auth).json()
        service.live(lambda m: (m.get("vehicle") or {}).get("phase") == "hold")
        assert c.post(f"/api/jobs/{job['id']}/cancel").status_code == 401
        assert c.post(f"/api/jobs/{job['id']}/cancel", headers=service.auth).status_code == 200
        done = service.wait_job(job["id"])
        assert done["status"] == "cancelled" and done["result"]["landed"] is True
        assert c.post(f"/api/jobs/{job['id']}/cancel", headers=service.auth).status_code == 409  # not running
        name = done["recording"]
        # a conversion runs in a niced worker process (bench/service/limits.py): on two loaded cores it
        # gets what the tests beside it leave, so it is given longer than the client's 30 s
        rrd = c.get(f"/api/recordings/{name}/rrd", timeout=180.0)
        assert rrd.status_code == 200
    path = service.data / "recordings" / name.replace(".mcap", ".rrd")
    assert path.read_bytes() == rrd.content
    entities = {chunk.entity_path for chunk in rerun_chunk.RrdReader(path).stream()}
    assert {"/plots/rotor_thrust_n", "/plots/arm_theta_deg/measured", "/world/vehicle/arms"} <= entities
    with service.client() as c:
        assert c.delete(f"/api/recordings/{name}").status_code == 401
        assert (service.data / "recordings" / name).is_file()
        assert c.delete(f"/api/recordings/{name}", headers=service.auth).status_code == 204
        assert not (service.data / "recordings" / name).exists() and not path.exists()
        assert c.get(f"/api/recordings/{name}").status_code == 404
        assert c.get("/api/jobs/999999").status_code == 404


def test_the_calibration_store_lists_and_makes_current(service: Service) -> None:
    with service.client() as c:
        job = c.post("/api/calibrations", json={"sweep": "quick"}, headers=service.auth).json()
        done = service.wait_job(job["id"])
        assert done["status"] == "succeeded"
        name = done["result"]["record"].removesuffix(".toml")
        records = {r["name"]: r for r in c.get("/api/calibrations").json()}
        assert records[name]["status"] == "accepted" and not records[name]["current"]
        assert c.post(f"/api/calibrations/{name}/current").status_code == 401
        made = c.post(f"/api/calibrations/{name}/current", headers=service.auth)
        assert made.status_code == 200 and made.json()["current"] is True
        assert (service.store / "current.toml").read_text().count(name) == 1
        assert c.post("/api/calibrations/nosuch/current", headers=service.auth).status_code == 404


def test_beyond_loopback_every_route_and_the_stream_need_the_token(tmp_path) -> None:
    app = create_app(ServiceConfig(data=tmp_path, host="0.0.0.0", token=TOKEN))
    with TestClient(app, base_url="http://192.168.1.20") as c:
        assert c.get("/api/devices").status_code == 401
        assert c.get("/api/jobs").status_code == 401
        assert c.get("/api/devices", headers={"Authorization": f"Bearer {TOKEN}"}).status_code == 200
        assert c.post("/api/estop").status_code == 200  # stopping never needs it
        live = "ws://192.168.1.20/api/live"
        with pytest.raises(WebSocketDisconnect) as closed, c.websocket_connect(live) as ws:
            ws.receive_text()
        assert closed.value.code == 1008
        with c.websocket_connect(live, subprotocols=["bench.live.v1", ws_token_protocol(TOKEN)]) as ws:
            assert '"seq"' in ws.receive_text() and ws.accepted_subprotocol == "bench.live.v1"


def test_a_hover_grid_as_a_job(service: Service) -> None:
    grid = {
        "name": "two",
        "payload": {"distances_m": [0.15], "directions": ["+y"]},
        "runs": {"variants": ["fixed", "morphing"], "solvers": ["exact"], "gains": ["bench"], "seeds": [3]},
        "flight": {"hover_s": 14.0, "hold_s": 6.0},
        "grasp": {"enabled": False},
    }
    with service.client() as c:
        bad = c.post("/api/sweeps", json={"spec": {**grid, "runs": {"seeds": [-1]}}}, headers=service.auth)
        assert bad.status_code == 422 and bad.json()["field"].startswith("runs.seeds")
        job = c.post("/api/sweeps", json={"spec": grid, "workers": 2}, headers=service.auth)
        assert job.status_code == 202, job.text
    done = service.wait_job(job.json()["id"], timeout_s=180)
    assert done["status"] == "succeeded", done
    assert (done["result"]["total"], done["result"]["flown"], done["result"]["crashed"]) == (2, 2, 0)
    rows = (service.data / "jobs" / str(done["id"]) / "results.csv").read_text().splitlines()
    assert len(rows) == 1 + 2  # a header and the two runs


def test_a_probe_opens_the_idle_devices_through_their_drivers(service: Service) -> None:
    with service.client() as c:
        probe = c.get("/api/devices", params={"probe": "true"}).json()["probe"]
    assert probe["stand"]["ok"] is True and probe["stand"]["id"].endswith("SIM-1")  # the stand said who it is
    servos = probe["arms"]["servos"]
    assert [s["arm"] for s in servos] == [1, 2, 3, 4] and all(s["responding"] for s in servos)
    assert probe["arms"]["ok"] is True


def test_cancelling_a_hover_grid_keeps_the_runs_it_flew(service: Service) -> None:
    grid = {
        "name": "six",
        "payload": {"distances_m": [0.05, 0.10, 0.15], "directions": ["+y"]},
        "runs": {"variants": ["fixed", "morphing"], "solvers": ["exact"], "gains": ["bench"], "seeds": [3]},
        "flight": {"hover_s": 14.0, "hold_s": 6.0},
        "grasp": {"enabled": False},
    }
    with service.client() as c:
        job = c.post("/api/sweeps", json={"spec": grid, "workers": 1}, headers=service.auth).json()
        service.live(lambda m: "[1/6]" in ((m["jobs"].get("simulator") or {}).get("message") or ""), timeout_s=120)
        assert c.post(f"/api/jobs/{job['id']}/cancel", headers=service.auth).status_code == 200
    done = service.wait_job(job["id"], timeout_s=120)
    assert done["status"] == "cancelled", done
    runs = list((service.data / "jobs" / str(job["id"]) / "runs").glob("*.json"))
    assert 1 <= len(runs) < 6  # what was flown is kept (a rerun skips it); the rest was not flown


def test_a_grasp_trial_through_the_service_follows_the_grab_and_the_drop(service: Service) -> None:
    body = {"base": "grasp_drop", "kind": "grasp", "grasp": {"settle_s": 8.0, "carry_s": 12.0, "after_s": 6.0}}
    with service.client() as c:
        job = c.post("/api/trials", json=body, headers=service.auth)
        assert job.status_code == 202, job.text
    done = service.wait_job(job.json()["id"], timeout_s=120)
    assert done["status"] == "succeeded", done
    grab, drop = done["result"]["events"]
    # the vehicle is 2.0 kg and the object in the spec 0.5 kg: the estimate follows both events
    assert (grab["event"], drop["event"]) == ("grab", "drop")
    assert grab["mass_after_kg"] == pytest.approx(2.5, rel=0.05)
    assert drop["mass_after_kg"] == pytest.approx(2.0, rel=0.05)
