"""The data folder's files as the service lists and serves them: symbolic links never lead out (a
``.mcap`` link outward is not listed, an ``.rrd`` link beside a recording is not served), a dangling
link or a file deleted while the folder is read is no 500, a recording without its footer says
``truncated``; and whole-or-nothing writes from many threads at once all succeed."""

from __future__ import annotations

import shutil
import threading
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from bench.files import write_text_atomic
from bench.service.api import create_app
from bench.service.config import ServiceConfig
from bench.telemetry.listing import list_recordings
from tests.service.conftest import TOKEN

REPO = Path(__file__).resolve().parents[2]
SWEEP = REPO / "recordings" / "stand_sweep.mcap"


@pytest.fixture
def layout(tmp_path: Path) -> tuple[Path, Path]:
    """A data folder whose recordings hold a good one, a cut one, links in every bad way; and a folder outside."""
    outside = tmp_path / "outside"
    outside.mkdir()
    shutil.copy(REPO / "recordings" / "hover.mcap", outside / "secret.mcap")
    (outside / "secret.rrd").write_bytes(b"the bytes of a file outside the data folder")
    recordings = tmp_path / "data" / "recordings"
    recordings.mkdir(parents=True)
    shutil.copy(SWEEP, recordings / "sweep.mcap")
    hover = (REPO / "recordings" / "hover.mcap").read_bytes()
    (recordings / "cut.mcap").write_bytes(hover[: len(hover) * 3 // 4])  # as a kill -9 leaves one
    (recordings / "outward.mcap").symlink_to(outside / "secret.mcap")
    (recordings / "dangling.mcap").symlink_to(tmp_path / "gone.mcap")
    (recordings / "sweep.rrd").symlink_to(outside / "secret.rrd")
    return tmp_path / "data", outside


def test_the_listing_shows_only_the_folder_s_own_files_and_no_link_leads_out(layout: tuple[Path, Path]) -> None:
    data, outside = layout
    app = create_app(ServiceConfig(data=data, token=TOKEN, backend="replay", replay_recording=SWEEP))
    with TestClient(app, raise_server_exceptions=False, base_url="http://127.0.0.1") as c:
        listed = c.get("/api/recordings")
        assert listed.status_code == 200, listed.text
        by_name = {r["name"]: r for r in listed.json()}
        assert set(by_name) == {"sweep.mcap", "cut.mcap"}  # no link outward, no dangling link
        assert by_name["cut.mcap"]["truncated"] is True and by_name["sweep.mcap"]["truncated"] is False
        assert by_name["sweep.mcap"]["rrd"] is False  # a link is not its .rrd
        assert c.get("/api/recordings/outward.mcap").status_code == 404
        rrd = c.get("/api/recordings/sweep.mcap/rrd")
        assert rrd.status_code == 200
        assert rrd.content != (outside / "secret.rrd").read_bytes()
        assert rrd.content[:4] == b"RRF2"  # Rerun's own file, converted here
        assert (outside / "secret.rrd").read_bytes() == b"the bytes of a file outside the data folder"
        assert not (data / "recordings" / "sweep.rrd").is_symlink()  # the link itself was replaced


def test_a_file_deleted_while_the_folder_is_listed_is_left_out(tmp_path: Path) -> None:
    folder = tmp_path / "recordings"
    folder.mkdir()
    for k in range(40):
        shutil.copy(SWEEP, folder / f"r{k}.mcap")
    stop = threading.Event()

    def delete_and_restore() -> None:  # a DELETE racing the listing, again and again
        while not stop.is_set():
            for k in range(40):
                (folder / f"r{k}.mcap").unlink(missing_ok=True)
                shutil.copy(SWEEP, folder / f"r{k}.mcap")

    churn = threading.Thread(target=delete_and_restore, daemon=True)
    churn.start()
    try:
        for _ in range(30):
            names = [r.name for r in list_recordings(folder)]  # never raises for a file gone meanwhile
            assert len(names) == len(set(names)) <= 40
    finally:
        stop.set()
        churn.join(10)


def test_fifty_threads_writing_one_file_at_once_all_succeed_and_it_is_whole(tmp_path: Path) -> None:
    target = tmp_path / "vehicle.params"
    texts = [f"writer {k}\n" * 2000 for k in range(50)]
    errors: list[BaseException] = []
    start = threading.Barrier(50)

    def write(text: str) -> None:
        start.wait()
        try:
            write_text_atomic(target, text, what="parameter file")
        except BaseException as exc:  # the failure the test is about: collected, not lost in a thread
            errors.append(exc)

    threads = [threading.Thread(target=write, args=(t,)) for t in texts]
    for t in threads:
        t.start()
    for t in threads:
        t.join(30)
    assert errors == []
    assert target.read_text() in texts  # one writer's text, whole
    assert list(tmp_path.glob("*.tmp")) == []
