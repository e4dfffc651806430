"""What a request can leave in the history, tried on the real app (FastAPI's TestClient, the replay
backend: its stand is a recording, it has no vehicle, so nothing flies): a string SQLite and JSON
cannot hold is refused before a job exists and an old row holding one is still shown; loose types
are refused; ids never repeat after a history reset and no recording is overwritten; a damaged
calibration record hides no good one; no answer quotes where the data folder is."""

from __future__ import annotations

import json
import shutil
import sqlite3
import time
import tomllib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from bench.service.api import create_app
from bench.service.config import ServiceConfig
from tests.service.conftest import TOKEN

REPO = Path(__file__).resolve().parents[2]
AUTH = {"Authorization": f"Bearer {TOKEN}"}
QUICK = tomllib.loads((REPO / "sweeps" / "quick.toml").read_text())


@pytest.fixture
def folders(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[Path, Path]:
    """A data folder and a calibration store of its own (a copy of the repository's)."""
    store = tmp_path / "store"
    shutil.copytree(REPO / "calibrations" / "rotor", store)
    monkeypatch.setenv("BENCH_CALIBRATION_DIR", str(store))
    return tmp_path / "data", store


def app_on(data: Path) -> Any:
    sweep = REPO / "recordings" / "stand_sweep.mcap"
    return create_app(ServiceConfig(data=data, token=TOKEN, backend="replay", replay_recording=sweep))


@pytest.fixture
def client(folders: tuple[Path, Path]) -> Iterator[TestClient]:
    with TestClient(app_on(folders[0]), raise_server_exceptions=False, base_url="http://127.0.0.1") as c:
        yield c


def wait_final(c: TestClient, job_id: int, timeout_s: float = 60.0) -> dict[str, Any]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        job: dict[str, Any] = c.get(f"/api/jobs/{job_id}").json()
        if job["status"] not in ("queued", "running"):
            return job
        time.sleep(0.1)
    raise AssertionError(f"job {job_id} did not end: {job}")


def post_json(c: TestClient, url: str, text: str) -> Any:
    """``text`` as the body, as sent: a JSON ``\\ud800`` escape stays what it is."""
    return c.post(url, content=text.encode("ascii"), headers={**AUTH, "Content-Type": "application/json"})


@pytest.mark.parametrize(
    ("escape", "what"),
    [("\\ud800", "lone surrogate"), ("\\udfff", "lone surrogate"), ("\\u0000", "control"), ("\\u001b", "control")],
)
def test_a_string_the_history_cannot_hold_is_refused_before_a_job_exists(
    client: TestClient, escape: str, what: str
) -> None:
    body = json.dumps({"spec": {**QUICK, "name": "@@"}}).replace("@@", f"quick{escape}")
    answer = post_json(client, "/api/calibrations", body)
    assert answer.status_code == 422, answer.text
    assert answer.json()["field"] == "spec.name" and what in answer.json()["detail"]
    listed = client.get("/api/jobs")
    assert listed.status_code == 200 and listed.json() == []  # no job was made
    key = json.dumps({"spec": {**QUICK, "@@": 1}}).replace("@@", f"k{escape}")  # in a key too
    assert post_json(client, "/api/calibrations", key).status_code == 422


def test_an_old_row_holding_a_lone_surrogate_is_shown_escaped_not_a_500(folders: tuple[Path, Path]) -> None:
    data, _store = folders
    with TestClient(app_on(data), base_url="http://127.0.0.1") as c:  # a history made by this service ...
        assert c.get("/api/jobs").json() == []
    with sqlite3.connect(data / "jobs.sqlite") as db:  # ... and a row an older one let in
        db.execute(
            "INSERT INTO jobs (id, kind, device, status, created_utc, request_json, progress, message, result_json)"
            " VALUES (7, 'calibration', 'stand', 'failed', '2026-12-01T00:00:00.000Z', ?, 0.0, ?, ?)",
            ('{"spec": {"name": "\\ud800"}}', "sweep \ud800".encode("utf-8", "surrogatepass"), "not json"),
        )
    for _restart in range(2):
        with TestClient(app_on(data), raise_server_exceptions=False, base_url="http://127.0.0.1") as c:
            listed = c.get("/api/jobs")
            assert listed.status_code == 200, listed.text
            (job,) = listed.json()
            assert job["request"] == {"spec": {"name": "\\ud800"}}  # escaped, visible
            assert job["result"] == {"damaged": "this column of the history is not JSON"}
            assert c.get("/api/jobs/7").status_code == 200


@pytest.mark.parametrize(
    ("url", "body", "field"),
    [
        ("/api/trials", {"kind": "hover", "seed": True}, "seed"),
        ("/api/trials", {"kind": "hover", "payload": {"mass_kg": True}}, "payload.mass_kg"),
        ("/api/trials", {"kind": "hover", "seed": 1.0}, "seed"),
        ("/api/trials", {"kind": "hover", "seed": "1"}, "seed"),
        ("/api/calibrations", {"sweep": "quick", "drop_outliers": 1}, "drop_outliers"),
        ("/api/calibrations", {"sweep": "quick", "activate": "false"}, "activate"),
    ],
)
def test_loose_types_are_refused_naming_the_field(client: TestClient, url: str, body: dict, field: str) -> None:
    answer = client.post(url, json=body, headers=AUTH)
    assert answer.status_code == 422, answer.text
    assert answer.json()["field"] == field
    assert client.get("/api/jobs").json() == []


def test_ids_never_repeat_after_a_history_reset_and_no_recording_is_overwritten(folders: tuple[Path, Path]) -> None:
    data, _store = folders
    with TestClient(app_on(data), base_url="http://127.0.0.1") as c:
        first = wait_final(c, c.post("/api/calibrations", json={"sweep": "quick"}, headers=AUTH).json()["id"])
    assert first["status"] == "succeeded", first
    old = data / "recordings" / first["recording"]
    kept = old.read_bytes()
    for side in ("", "-wal", "-shm"):  # the history reset: its files gone, the recordings kept
        (data / f"jobs.sqlite{side}").unlink(missing_ok=True)
    with TestClient(app_on(data), base_url="http://127.0.0.1") as c:
        second = wait_final(c, c.post("/api/calibrations", json={"sweep": "quick"}, headers=AUTH).json()["id"])
    assert second["status"] == "succeeded", second
    assert second["id"] > first["id"]
    assert second["recording"] != first["recording"]
    assert old.read_bytes() == kept  # the old job's recording is as it was


def test_a_calibration_record_names_its_recording_where_it_is(client: TestClient, folders: tuple[Path, Path]) -> None:
    data, store = folders
    done = wait_final(client, client.post("/api/calibrations", json={"sweep": "quick"}, headers=AUTH).json()["id"])
    assert done["status"] == "succeeded", done
    record = tomllib.loads((store / done["result"]["record"]).read_text())
    assert Path(record["recording"]).is_file()
    assert Path(record["recording"]).resolve() == (data / "recordings" / done["recording"]).resolve()


def test_a_damaged_calibration_record_is_flagged_and_the_good_ones_listed(
    client: TestClient, folders: tuple[Path, Path]
) -> None:
    _data, store = folders
    good = {p.stem for p in store.glob("*.toml") if p.name != "current.toml"}
    (store / "zz-damaged.toml").write_bytes(b"name = \xff\n")
    listed = client.get("/api/calibrations")
    assert listed.status_code == 200, listed.text
    by_name = {r["name"]: r for r in listed.json()}
    assert good <= set(by_name) and by_name["zz-damaged"]["status"] == "damaged"
    assert "not UTF-8" in by_name["zz-damaged"]["damaged"]
    assert str(store) not in listed.text and str(store.parent) not in listed.text
    refused = client.post("/api/calibrations/zz-damaged/current", headers=AUTH)
    assert refused.status_code == 422 and str(store.parent) not in refused.text, refused.text


def test_no_error_quotes_the_data_folder(folders: tuple[Path, Path]) -> None:
    data, _store = folders
    data.mkdir(parents=True)
    (data / "params").write_text("a file where the service wants a folder\n")
    app = create_app(ServiceConfig(data=data, token=TOKEN, backend="sim"))
    with TestClient(app, raise_server_exceptions=False, base_url="http://127.0.0.1") as c:
        answer = c.post("/api/params/pull", headers=AUTH)  # the pulled file cannot be written into DATA/params
    assert 400 <= answer.status_code < 500, answer.text
    assert str(data.parent) not in answer.text and answer.json()["detail"].startswith("DATA/params:"), answer.text
