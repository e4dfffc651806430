"""A folder of recordings: each ``.mcap`` with its size, time, metadata, topics and duration.

``bench serve`` lists its data folder's recordings with :func:`list_recordings` and finds one by
name with :func:`recording_in`, which never reaches outside the folder; the list holds exactly
the files :func:`recording_in` finds (a symbolic link leading out, or dangling, is not listed, and a
file deleted while the folder is read is left out, not an error). A recording that cannot be read
(damaged, still being written) is listed all the same, with what its file says of it, and one
without its footer (cut by a crash, or still being written) says ``truncated``.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
from dataclasses import dataclass, field
from pathlib import Path

from bench.errors import BenchError
from bench.telemetry.reader import open_recording


@dataclass(frozen=True)
class ListedRecording:
    """One recording of a folder; the summary's fields are empty when it could not be read."""

    path: Path
    size_bytes: int
    modified_unix_s: float
    #: every metadata record's entries, merged (``trial``, ``vehicle``, ``seed`` …)
    metadata: dict[str, str] = field(default_factory=dict)
    #: topic -> message count
    topics: dict[str, int] = field(default_factory=dict)
    #: first to last message, s; None when the recording could not be read
    duration_s: float | None = None
    #: the file has no footer and summary (a crash cut it, or it is still being written; `bench recover`)
    truncated: bool = False

    @property
    def name(self) -> str:
        return self.path.name

    @property
    def modified_utc(self) -> str:
        """The file's modification time, ISO 8601 in UTC to the second."""
        return _dt.datetime.fromtimestamp(self.modified_unix_s, _dt.UTC).isoformat(timespec="seconds")


def list_recordings(folder: Path) -> list[ListedRecording]:
    """The ``*.mcap`` files of ``folder`` (those :func:`recording_in` finds), newest first, each with its
    summary if it can be read."""
    listed = []
    for path in folder.glob("*.mcap"):
        if recording_in(folder, path.name) is None:  # a link leading out or dangling, a folder
            continue
        try:
            listed.append(describe(path))
        except OSError:  # deleted (or replaced) while the folder was read
            continue
    return sorted(listed, key=lambda r: r.modified_unix_s, reverse=True)


def describe(path: Path) -> ListedRecording:
    """``path``'s size and time and, if it can be read, its metadata, topics and duration
    (``OSError`` when the file is gone)."""
    stat = path.stat()
    with contextlib.suppress(BenchError, OSError):
        rec = open_recording(path)
        summary = rec.summary()
        return ListedRecording(
            path=path,
            size_bytes=stat.st_size,
            modified_unix_s=stat.st_mtime,
            metadata={k: v for group in summary.metadata.values() for k, v in group.items()},
            topics={t: s.count for t, s in summary.topics.items()},
            duration_s=summary.duration_s,
            truncated=rec.truncated,
        )
    return ListedRecording(path=path, size_bytes=stat.st_size, modified_unix_s=stat.st_mtime, truncated=True)


def recording_in(folder: Path, name: str) -> Path | None:
    """The recording file ``name`` directly inside ``folder`` (resolved), or None when there is none.

    A name that spells a path (``../x.mcap``, a symbolic link leading out) finds nothing.
    """
    root = folder.resolve()
    path = (root / name).resolve()
    if path.parent != root or not path.is_file():
        return None
    return path
