"""The live hub's fairness (a client that stops reading is dropped; the others keep everything) and the
job history's schema version."""

from __future__ import annotations

import asyncio
import sqlite3

import pytest

from bench.errors import UserError
from bench.service.live import QUEUE_DEPTH, LiveHub
from bench.service.store import SCHEMA_VERSION, JobStore


def test_a_client_that_stops_reading_is_dropped_and_the_others_get_every_message() -> None:
    async def scenario() -> tuple[list[int], bool, int, int]:
        hub = LiveHub(rate_hz=200.0)
        reader, stuck = hub.subscribe(), hub.subscribe()
        got: list[int] = []

        async def read() -> None:
            import json

            while (text := await reader.queue.get()) is not None:
                got.append(json.loads(text)["seq"])

        task = asyncio.create_task(read())
        for k in range(3 * QUEUE_DEPTH):
            hub.update("vehicle", {"k": k})
            hub.tick()
            await asyncio.sleep(0)  # the reader takes each message as it comes; `stuck` takes none
        await hub.close()
        await task
        return got, stuck.dropped, hub.clients, hub.dropped

    got, dropped, clients, n_dropped = asyncio.run(scenario())
    assert got == list(range(1, 3 * QUEUE_DEPTH + 1))  # nothing lost, in order
    assert dropped and n_dropped == 1 and clients == 0


def test_the_history_refuses_a_newer_schema_and_upgrades_none(tmp_path) -> None:
    store = JobStore(tmp_path / "jobs.sqlite")
    job = store.create("hover", "vehicle", {"kind": "hover"})
    store.update(job["id"], status="running")
    store.close()
    with sqlite3.connect(tmp_path / "jobs.sqlite") as db:
        assert db.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
        db.execute(f"PRAGMA user_version = {SCHEMA_VERSION + 1}")
    with pytest.raises(UserError, match="newer than this bench"):
        JobStore(tmp_path / "jobs.sqlite")
    with sqlite3.connect(tmp_path / "jobs.sqlite") as db:
        db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
    again = JobStore(tmp_path / "jobs.sqlite")
    assert again.interrupted_at_start == [job["id"]]
    assert again.get(job["id"])["status"] == "interrupted"
