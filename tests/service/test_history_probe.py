"""A device probe (``GET /api/devices?probe=true``) holds each device it opens, as every other route
that touches a device does (issue 26: the check and the reservation one step)."""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator
from pathlib import Path

from fastapi.testclient import TestClient

from bench.service.api import create_app
from bench.service.config import ServiceConfig
from bench.service.jobs import Busy

TOKEN = "probe-test-token-0123456789"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def _client(tmp_path: Path) -> TestClient:
    return TestClient(create_app(ServiceConfig(data=tmp_path / "data", token=TOKEN)), base_url="http://127.0.0.1")


def test_a_probe_leaves_a_device_a_request_holds_alone(tmp_path: Path) -> None:
    with _client(tmp_path) as c:
        jobs = c.app.state.jobs  # type: ignore[attr-defined]
        with jobs.reserve("stand", "a parameter push"):
            probe = c.get("/api/devices?probe=true", headers=AUTH).json()["probe"]
        assert probe["stand"]["ok"] is None and "a parameter push" in probe["stand"]["skipped"], probe
        probe = c.get("/api/devices?probe=true", headers=AUTH).json()["probe"]
        assert probe["stand"]["ok"] is True  # free again: opened and asked


def test_while_a_probe_has_the_stand_open_no_calibration_starts_on_it(tmp_path: Path) -> None:
    with _client(tmp_path) as c:
        jobs = c.app.state.jobs  # type: ignore[attr-defined]
        devices = c.app.state.devices  # type: ignore[attr-defined]
        opened, answered = threading.Event(), threading.Event()
        seen: list[int] = []
        real_reserve = jobs.reserve

        @contextlib.contextmanager
        def reserve(device: str, holder: str) -> Iterator[None]:
            with real_reserve(device, holder):
                if device == "stand":  # the probe holds the stand: a calibration asked now
                    opened.set()
                    answered.wait(30)
                yield

        def calibrate() -> None:
            opened.wait(30)
            try:
                seen.append(c.post("/api/calibrations", json={"sweep": "quick"}, headers=AUTH).status_code)
            finally:
                answered.set()

        asker = threading.Thread(target=calibrate)
        asker.start()
        out = devices.probe(jobs.running(), reserve)
        asker.join(30)
        assert seen == [409] and out["stand"]["ok"] is True
        try:
            jobs.check_free("stand")  # and the probe let go of it
        except Busy as exc:  # pragma: no cover - the failure's message
            raise AssertionError(f"the probe kept the stand: {exc}") from None
