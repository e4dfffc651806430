"""`bench companion --record C.mcap --live-save C.rrd`: what the companion records, streamed as it
goes by the replay's converter (the simulated autopilot on the ground, the companion a process of
its own on the servo twin)."""

from __future__ import annotations

import time
import warnings
from pathlib import Path

import pytest

from bench.dashboards import layout as L
from bench.dashboards.convert import build_replay, save_rrd
from tests.companion.conftest import companion_process, sim_bench

rerun_chunk = pytest.importorskip("rerun.chunk")


def rows_by_entity(rrd: Path) -> dict[str, int]:
    out: dict[str, int] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for chunk in rerun_chunk.RrdReader(rrd).stream():
            entity = chunk.entity_path.lstrip("/")
            if not entity.startswith("__"):
                out[entity] = out.get(entity, 0) + (0 if chunk.is_static else chunk.num_rows)
    return out


def test_the_companion_streams_what_it_records(tmp_path: Path) -> None:
    record, live_rrd = tmp_path / "companion.mcap", tmp_path / "companion.rrd"
    with sim_bench(tmp_path) as bench, companion_process(bench, record, extra=("--live-save", str(live_rrd))) as proc:
        time.sleep(3.0)
    assert proc.returncode == 0
    live = rows_by_entity(live_rrd)
    replay = rows_by_entity(save_rrd(build_replay([record]), tmp_path / "replay.rrd"))
    assert live[L.ARM_THETA_MEASURED] == replay[L.ARM_THETA_MEASURED] > 0
    assert set(live) == set(replay)
