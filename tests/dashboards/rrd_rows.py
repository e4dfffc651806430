"""Reading a Rerun recording that is still being written, for the live view's tests."""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path

from rerun import chunk as rerun_chunk


def rows_by_entity(rrd: Path, copy_to: Path) -> dict[str, int]:
    """Entity path -> its temporal rows (0 for a static-only entity), read from a copy of ``rrd``
    (the live file is still being written: it has no footer yet, and the reader says so)."""
    shutil.copy(rrd, copy_to)
    out: dict[str, int] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "RRD file has no footer": a file still being written
        for chunk in rerun_chunk.RrdReader(copy_to).stream():
            entity = chunk.entity_path.lstrip("/")
            if entity.startswith("__"):  # the recording's properties
                continue
            out[entity] = out.get(entity, 0) + (0 if chunk.is_static else chunk.num_rows)
    return out
