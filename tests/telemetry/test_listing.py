"""A folder of recordings listed newest first with their summaries; a damaged file listed anyway;
a name that spells a path, or a link leading out of the folder, finds nothing."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from bench.telemetry.listing import list_recordings, recording_in
from bench.telemetry.reader import open_recording

REPO = Path(__file__).resolve().parents[2]


def test_recordings_are_listed_newest_first_with_their_summaries(tmp_path: Path) -> None:
    shutil.copy(REPO / "recordings" / "hover.mcap", tmp_path / "old.mcap")
    shutil.copy(REPO / "recordings" / "stand_sweep.mcap", tmp_path / "new.mcap")
    (tmp_path / "broken.mcap").write_bytes(b"not an mcap at all")
    (tmp_path / "notes.txt").write_text("not a recording")
    for name, mtime_s in (("old.mcap", 1_700_000_000), ("broken.mcap", 1_700_000_100), ("new.mcap", 1_700_000_200)):
        os.utime(tmp_path / name, (mtime_s, mtime_s))
    listed = list_recordings(tmp_path)
    assert [r.name for r in listed] == ["new.mcap", "broken.mcap", "old.mcap"]
    new, broken, old = listed
    summary = open_recording(tmp_path / "old.mcap").summary()
    assert old.topics == {t: s.count for t, s in summary.topics.items()} and sum(old.topics.values()) > 0
    assert old.duration_s == summary.duration_s > 1.0
    assert old.metadata and all(isinstance(v, str) for v in old.metadata.values())
    assert old.size_bytes == (tmp_path / "old.mcap").stat().st_size
    assert old.modified_utc == "2023-11-14T22:13:20+00:00"
    assert new.topics and new.topics.keys() != old.topics.keys()
    assert (broken.topics, broken.metadata, broken.duration_s) == ({}, {}, None)  # listed, not read
    assert broken.size_bytes == len(b"not an mcap at all")


def test_an_empty_or_missing_folder_lists_nothing(tmp_path: Path) -> None:
    assert list_recordings(tmp_path) == []
    assert list_recordings(tmp_path / "nowhere") == []


def test_a_name_finds_only_a_file_inside_the_folder(tmp_path: Path) -> None:
    folder = tmp_path / "recordings"
    folder.mkdir()
    (folder / "run.mcap").write_bytes(b"x")
    (tmp_path / "secret.mcap").write_bytes(b"y")
    (folder / "sub.mcap").mkdir()
    (folder / "out.mcap").symlink_to(tmp_path / "secret.mcap")
    assert recording_in(folder, "run.mcap") == (folder / "run.mcap").resolve()
    assert recording_in(folder, "../secret.mcap") is None
    assert recording_in(folder, str(tmp_path / "secret.mcap")) is None  # an absolute path
    assert recording_in(folder, "out.mcap") is None  # a link that leads out
    assert recording_in(folder, "sub.mcap") is None  # a folder
    assert recording_in(folder, "missing.mcap") is None
