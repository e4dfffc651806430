"""The e-stop's own path (issue 26): no load a client can start delays it, and it reaches every device
the service is configured with, whether a job holds it or not.

* 80 ``.rrd`` conversions at once against ``bench serve`` in its own process: the e-stop and the
  device status still answer at once; the conversions beyond the bound are a 503 with Retry-After;
* the simulated autopilot answers MAV_CMD_DO_FLIGHTTERMINATION as PX4's Commander does;
* on the hw backend with no trial, a vehicle flown by another client is told to land, and asked
  twice its motors are stopped (the simulator's own state says so); the arms are held.
"""

from __future__ import annotations

import concurrent.futures
import shutil
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from fastapi.testclient import TestClient

from bench.devices.uri import free_udp_port
from bench.devices.vehicle.mavlink_dialect import mavlink as M
from bench.service.api import create_app
from bench.service.config import ServiceConfig
from bench.sim.build import build_sim, sim_spec
from bench.sim.vehicle.commander import SUB_LAND
from tests.service.conftest import TOKEN, Service, start_service, stop_service
from tests.sim.mavlink.test_server import Harness, texts

REPO = Path(__file__).resolve().parents[2]
CONVERSIONS = 80


# --- no load delays it -------------------------------------------------------------------------
@pytest.fixture
def many_recordings(tmp_path: Path) -> Iterator[Service]:
    """``bench serve`` with :data:`CONVERSIONS` recordings no ``.rrd`` was made of yet."""
    (tmp_path / "store").mkdir()
    recordings = tmp_path / "data" / "recordings"
    recordings.mkdir(parents=True)
    for k in range(CONVERSIONS):
        shutil.copy(REPO / "recordings" / "hover.mcap", recordings / f"flight-{k:02d}.mcap")
    svc = start_service(tmp_path / "data", tmp_path / "store", tmp_path / "serve.log")
    yield svc
    stop_service(svc)


def test_the_estop_and_the_status_answer_at_once_while_80_conversions_are_asked(many_recordings: Service) -> None:
    svc = many_recordings
    limits = httpx.Limits(max_connections=CONVERSIONS + 10)
    with (
        httpx.Client(base_url=svc.url, timeout=120.0, limits=limits) as c,
        concurrent.futures.ThreadPoolExecutor(CONVERSIONS) as pool,
    ):
        asked = [pool.submit(c.get, f"/api/recordings/flight-{k:02d}.mcap/rrd") for k in range(CONVERSIONS)]
        time.sleep(1.0)  # every request is in the service by now
        t0 = time.perf_counter()
        stop = c.post("/api/estop")
        estop_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        status = c.get("/api/devices")
        status_s = time.perf_counter() - t0
        answers = [f.result() for f in asked]
    assert stop.status_code == 200 and stop.json()["jobs"] == [], stop.text
    assert status.status_code == 200
    # idle the e-stop takes a few ms; behind the 80 conversions it took 9 s and more before the fix.
    # The bound only tells the two apart on a loaded CI machine (the load test of `make bench`
    # measures the latency itself: docs/performance.md)
    assert estop_s < 2.0, f"the e-stop took {estop_s:.2f} s behind the conversions"
    assert status_s < 2.0, f"the device status took {status_s:.2f} s behind the conversions"
    codes = sorted({r.status_code for r in answers})
    assert codes == [200, 503], codes  # some made, the rest told to come back
    busy = next(r for r in answers if r.status_code == 503)
    assert busy.headers["retry-after"] == "5" and busy.json()["detail"].startswith("busy: ")
    made = [r for r in answers if r.status_code == 200]
    assert all(r.content[:4] == b"RRF2" for r in made)  # a whole Rerun file each


# --- MAV_CMD_DO_FLIGHTTERMINATION in the simulator ---------------------------------------------------
def test_the_simulated_autopilot_terminates_a_flight_as_px4_does() -> None:
    h = Harness()
    try:
        ack, _ = h.command(M.MAV_CMD_DO_FLIGHTTERMINATION, 1)
        assert ack.result == M.MAV_RESULT_DENIED  # disarmed: PX4 denies it
        h.vehicle.place((0.0, 0.0, -3.0))
        assert h.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196)[0].result == M.MAV_RESULT_ACCEPTED
        h.pump(200)
        assert h.vehicle.state.armed and not h.vehicle.state.landed
        ack, _ = h.command(M.MAV_CMD_DO_FLIGHTTERMINATION, 0)
        assert ack.result == M.MAV_RESULT_DENIED  # param1 0 does not undo anything: PX4 denies it
        ack, got = h.command(M.MAV_CMD_DO_FLIGHTTERMINATION, 1)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        assert any("Flight termination" in t for t in texts(got + h.pump(20)))
        state = h.vehicle.state
        assert not state.armed and not state.landed  # motors stopped in the air: it falls
        assert all(cmd == 0.0 for cmd in state.rotor_cmd_n)  # nothing commanded to the motors
        assert h.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196)[0].result == M.MAV_RESULT_DENIED  # latched
        _, got = h.command(M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)
        (version,) = [m for m in got if m.get_type() == "AUTOPILOT_VERSION"]
        assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION
    finally:
        h.close()


# --- an idle vehicle and arms on the hw backend ---------------------------------------------------------
def wait_for(what: str, check: Any, timeout_s: float = 15.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if check():
            return
        time.sleep(0.05)
    raise AssertionError(f"never: {what}")


def test_on_hw_the_estop_lands_a_vehicle_no_trial_flies_and_asked_twice_stops_its_motors(tmp_path: Path) -> None:
    port = free_udp_port()
    sim = build_sim(sim_spec(links=(f"udpout://127.0.0.1:{port}",), noise=False, seed=2))
    assert sim.sitl is not None
    config = ServiceConfig(
        data=tmp_path, token=TOKEN, backend="hw", vehicle_url=f"udpin://127.0.0.1:{port}", arms_url="sim://"
    )
    with sim.sitl, TestClient(create_app(config), base_url="http://127.0.0.1") as c:
        vehicle = sim.vehicle
        vehicle.place((0.0, 0.0, -3.0))
        assert vehicle.arm(force=True)[0].value == 0  # flown by another client: holding at 3 m
        first = c.post("/api/estop").json()
        assert "LAND being sent" in first["vehicle"] and "holding" in first["arms"], first
        wait_for("the vehicle in AUTO.LAND", lambda: vehicle.commander.sub_mode == SUB_LAND)
        assert vehicle.state.armed and not vehicle.state.landed  # coming down, under power
        second = c.post("/api/estop").json()
        assert "flight termination" in second["vehicle"], second
        wait_for("the motors stopped in the air", lambda: not vehicle.state.armed)
        assert not vehicle.state.landed and vehicle.commander.terminated
        wait_for(
            "the e-stop's outcome in the device status",
            lambda: "flight termination sent" in (c.get("/api/devices").json()["vehicle"].get("estop") or ""),
        )
        status = c.get("/api/devices").json()
        assert status["vehicle"]["estop"].endswith(": accepted"), status["vehicle"]
        assert status["arms"]["estop"].startswith("held at "), status["arms"]  # the servos answered the hold
