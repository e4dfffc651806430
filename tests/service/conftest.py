"""The service under test: ``bench serve`` in its own process on the simulated backend, reached over
real HTTP (httpx) and WebSocket (websockets) — as an operator's client would reach it."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import pytest
from websockets.sync.client import connect as ws_connect

TOKEN = "test-token-1234"
START_TIMEOUT_S = 30.0


def free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


@dataclass
class Service:
    url: str
    data: Path
    store: Path
    proc: subprocess.Popen[str]
    log: Path

    @property
    def auth(self) -> dict[str, str]:
        return {"Authorization": f"Bearer {TOKEN}"}

    def client(self) -> httpx.Client:
        return httpx.Client(base_url=self.url, timeout=30.0)

    def wait_job(self, job_id: int, timeout_s: float = 120.0) -> dict[str, Any]:
        """The job once it is final (the history's own word for it)."""
        deadline = time.monotonic() + timeout_s
        with self.client() as c:
            while time.monotonic() < deadline:
                job: dict[str, Any] = c.get(f"/api/jobs/{job_id}").json()
                if job["status"] not in ("queued", "running"):
                    return job
                time.sleep(0.3)
        raise AssertionError(f"job {job_id} still running after {timeout_s} s: {job}")

    def live(self, until: Callable[[dict[str, Any]], bool], timeout_s: float = 90.0) -> list[dict[str, Any]]:
        """Messages of the live stream until ``until(message)`` holds."""
        got: list[dict[str, Any]] = []
        deadline = time.monotonic() + timeout_s
        with ws_connect(self.url.replace("http", "ws") + "/api/live", open_timeout=10) as ws:
            while time.monotonic() < deadline:
                msg = json.loads(ws.recv(timeout=10))
                got.append(msg)
                if until(msg):
                    return got
        raise AssertionError(f"the live stream never showed what was waited for ({len(got)} messages)")


def start_service(data: Path, store: Path, log: Path) -> Service:
    port = free_tcp_port()
    env = {**os.environ, "BENCH_CALIBRATION_DIR": str(store), "PYTHONUNBUFFERED": "1"}
    env.pop("BENCH_TOKEN", None)
    cmd = [sys.executable, "-m", "bench.cli", "serve", "--port", str(port), "--data", str(data), "--token", TOKEN]
    out = open(log, "a")  # noqa: SIM115 (the process writes it until it is stopped)
    proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env, text=True)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"bench serve exited {proc.returncode}: {log.read_text()}")
        try:
            if httpx.get(url + "/api/devices", timeout=1.0).status_code == 200:
                return Service(url, data, store, proc, log)
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    proc.kill()
    raise AssertionError(f"bench serve did not answer within {START_TIMEOUT_S} s: {log.read_text()}")


def stop_service(service: Service, *, kill: bool = False) -> None:
    if service.proc.poll() is None:
        service.proc.send_signal(signal.SIGKILL if kill else signal.SIGTERM)
        try:
            service.proc.wait(40)
        except subprocess.TimeoutExpired:
            service.proc.kill()
            service.proc.wait(5)


@pytest.fixture(scope="module")
def service(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Service]:
    root = tmp_path_factory.mktemp("service")
    (root / "store").mkdir()
    svc = start_service(root / "data", root / "store", root / "serve.log")
    yield svc
    stop_service(svc)


#: a short hover: up, 6 s held, down (about 16 s on the simulated bench)
SHORT_HOVER: dict[str, Any] = {"kind": "hover", "flight": {"hover_s": 6.0, "settle_hold_s": 2.0}}


def long_sweep(steps: int = 40) -> dict[str, Any]:
    """A stand sweep spec (JSON) that keeps the motor running for a while on the 20x simulated stand."""
    return {
        "name": "long",
        "stream": {"rate_hz": 200},
        "steps": {"throttle_us": [1150 + 800 * k // steps for k in range(steps)], "direction": "up"},
        "timing": {"slew_us_per_s": 1000, "settle_s": 0.5, "average_s": 1.0, "max_settle_s": 4.0},
        "tare": {"initial": True, "between_steps": False, "spin_down_s": 0.5},
        "fit": {"min_thrust_n": 1.5},
        "limits": {"current_a_max": 45.0, "watchdog_s": 10.0},
    }
