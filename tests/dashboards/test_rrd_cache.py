"""The .rrd kept beside a recording: made on first asking, kept while it is newer than the recording,
remade when the recording changes, never left half-written; deleted with the recording."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from rerun import chunk as rerun_chunk

from bench.dashboards.rrd_cache import delete_recording, ensure_rrd, has_rrd, rrd_path
from bench.errors import RecordingError

REPO = Path(__file__).resolve().parents[2]


def test_the_rrd_is_made_once_and_remade_when_the_recording_is_newer(tmp_path: Path) -> None:
    mcap = tmp_path / "sweep.mcap"
    shutil.copy(REPO / "recordings" / "stand_sweep.mcap", mcap)
    os.utime(mcap, (1_700_000_000, 1_700_000_000))
    assert not has_rrd(mcap)
    rrd = ensure_rrd(mcap)
    assert rrd == rrd_path(mcap) == tmp_path / "sweep.rrd" and has_rrd(mcap)
    assert any(rerun_chunk.RrdReader(rrd).stream())  # Rerun's own reader takes it
    made = rrd.stat()
    assert ensure_rrd(mcap).stat().st_ino == made.st_ino  # newer than the recording: kept
    os.utime(mcap, (made.st_mtime + 10, made.st_mtime + 10))
    assert ensure_rrd(mcap).stat().st_ino != made.st_ino  # the recording changed: remade, renamed over
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sweep.mcap", "sweep.rrd"]  # no temporary left


def test_a_recording_that_cannot_be_converted_leaves_no_rrd(tmp_path: Path) -> None:
    mcap = tmp_path / "broken.mcap"
    mcap.write_bytes(b"not an mcap at all")
    with pytest.raises(RecordingError):
        ensure_rrd(mcap)
    assert [p.name for p in tmp_path.iterdir()] == ["broken.mcap"]


def test_deleting_a_recording_takes_its_rrd(tmp_path: Path) -> None:
    converted, plain = tmp_path / "a.mcap", tmp_path / "b.mcap"
    for p in (converted, rrd_path(converted), plain, tmp_path / "c.mcap"):
        p.write_bytes(b"x")
    delete_recording(converted)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.mcap", "c.mcap"]
    delete_recording(plain)  # one never converted
    assert [p.name for p in tmp_path.iterdir()] == ["c.mcap"]
    with pytest.raises(FileNotFoundError):
        delete_recording(converted)
