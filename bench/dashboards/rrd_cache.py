"""The ``.rrd`` kept beside a recording: ``run.mcap`` -> ``run.rrd``, with the bench's dashboard.

:func:`ensure_rrd` makes it on first asking (``bench replay --save``'s conversion) and again when
the recording is newer than it; it is written to a temporary file in the same folder and renamed
over the old one, so a reader never gets half a file and two requests at once never mix theirs.
:func:`delete_recording` removes a recording and its ``.rrd`` together. Only a regular file is an
``.rrd``: a symbolic link in its place (which could lead anywhere) is never served, and the next
conversion replaces the link itself.
"""

from __future__ import annotations

import tempfile
from pathlib import Path


def rrd_path(recording: Path) -> Path:
    """Where the ``.rrd`` of ``recording`` is kept: beside it, same name."""
    return recording.with_suffix(".rrd")


def has_rrd(recording: Path) -> bool:
    """Whether an ``.rrd`` of ``recording`` was made (it may be older than the recording); a link is not one."""
    rrd = rrd_path(recording)
    return not rrd.is_symlink() and rrd.is_file()


def ensure_rrd(recording: Path) -> Path:
    """The ``.rrd`` of ``recording``, converted now if it is missing or older than the recording."""
    from bench.dashboards.convert import build_replay, save_rrd  # Rerun loads only when a conversion is due

    rrd = rrd_path(recording)
    if has_rrd(recording) and rrd.stat().st_mtime >= recording.stat().st_mtime:
        return rrd
    with tempfile.NamedTemporaryFile(dir=rrd.parent, prefix=f".{rrd.stem}-", suffix=".rrd", delete=False) as tmp:
        part = Path(tmp.name)
    try:
        save_rrd(build_replay([recording]), part)
        part.replace(rrd)
    finally:
        part.unlink(missing_ok=True)
    return rrd


def delete_recording(recording: Path) -> None:
    """Delete ``recording`` and its ``.rrd`` (if one was made)."""
    recording.unlink()
    rrd_path(recording).unlink(missing_ok=True)
