"""The live WebSocket's limits (issue 26), against the real server over real sockets (``websockets``):
a client's message is bounded (uvicorn is told so: nothing of 16 MiB is buffered), the clients are
capped, and what a client sends is read, so its pings are answered and it is not dropped; and the
stream drops a trial's vehicle section when the trial ends."""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import uvicorn
from fastapi.testclient import TestClient
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from bench.service.api import create_app
from bench.service.config import ServiceConfig
from bench.service.jobs import JobContext
from tests.service.conftest import TOKEN, Service, free_tcp_port

#: the cap docs/service.md states
MAX_CLIENTS = 64


def live_url(service_url: str) -> str:
    return service_url.replace("http", "ws") + "/api/live"


def test_a_message_over_the_bound_closes_the_client_and_the_others_keep_the_stream(service: Service) -> None:
    async def scenario() -> tuple[int | None, int]:
        async with connect(live_url(service.url), max_size=None) as other, connect(live_url(service.url)) as big:
            await big.recv()
            await big.send("x" * (1024 * 1024))  # 1 MiB: uvicorn's default would take 16 MiB and buffer it
            code = None
            with contextlib.suppress(ConnectionClosed):
                async with asyncio.timeout(5):
                    while True:
                        await big.recv()
            code = big.close_code
            got = 0
            async with asyncio.timeout(5):
                while got < 5:
                    json.loads(await other.recv())
                    got += 1
            return code, got

    code, got = asyncio.run(scenario())
    assert code == 1009, code  # message too big
    assert got == 5


def test_the_clients_are_capped(service: Service) -> None:
    async def scenario() -> tuple[list[int], int | None, str]:
        async with contextlib.AsyncExitStack() as stack:
            clients = [await stack.enter_async_context(connect(live_url(service.url))) for _ in range(MAX_CLIENTS)]
            seqs = [json.loads(await c.recv())["seq"] for c in clients]
            extra = await stack.enter_async_context(connect(live_url(service.url)))
            with contextlib.suppress(ConnectionClosed):
                async with asyncio.timeout(5):
                    while True:
                        await extra.recv()
            reason = extra.close_reason or ""
            return seqs, extra.close_code, reason

    seqs, code, reason = asyncio.run(scenario())
    assert len(seqs) == MAX_CLIENTS
    assert code == 1013 and "too many live clients" in reason, (code, reason)


@pytest.fixture
def quick_pings(tmp_path: Path) -> Iterator[str]:
    """The app under uvicorn in this process, with a ping every 0.2 s that must be answered in 0.5 s
    (``bench serve`` pings every 20 s: the same rule, quicker)."""
    app = create_app(ServiceConfig(data=tmp_path, token=TOKEN, backend="replay"))
    port = free_tcp_port()
    server = uvicorn.Server(
        uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning", ws_ping_interval=0.2, ws_ping_timeout=0.5)
    )
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 15
    while not server.started and time.monotonic() < deadline:
        time.sleep(0.05)
    yield f"ws://127.0.0.1:{port}/api/live"
    server.should_exit = True
    thread.join(10)


def test_a_client_that_sends_is_not_dropped(quick_pings: str) -> None:
    async def scenario() -> tuple[int, float]:
        async with connect(quick_pings, ping_interval=None) as ws:
            for k in range(200):  # far more than the server's queue of unread messages (32)
                await ws.send(f"hello {k}")
            started = time.monotonic()
            got = 0
            with contextlib.suppress(ConnectionClosed):
                while time.monotonic() - started < 3.0:  # 15 of the server's ping rounds
                    await ws.recv()
                    got += 1
            return got, time.monotonic() - started

    got, lasted_s = asyncio.run(scenario())
    assert lasted_s >= 3.0, f"dropped after {lasted_s:.1f} s"
    assert got >= 40  # the stream kept coming at 20 Hz


# --- the stream after a trial -------------------------------------------------------------------
def test_the_live_stream_drops_the_vehicle_section_when_the_trial_ends(tmp_path: Path) -> None:
    app = create_app(ServiceConfig(data=tmp_path, token=TOKEN, backend="replay"))

    def flight(ctx: JobContext) -> tuple[str, dict[str, Any]]:  # what a trial's work leaves on the stream
        ctx.hub.update("vehicle", {"job": ctx.job_id, "phase": "hold", "t_s": 1.0, "theta_deg": [math.pi] * 4})
        ctx.report(0.5, "hold")
        time.sleep(0.3)
        return "succeeded", {}

    with TestClient(app, base_url="http://127.0.0.1") as c, c.websocket_connect("ws://127.0.0.1/api/live") as ws:
        job = app.state.jobs.start("hover", "vehicle", {}, flight)
        seen: list[dict[str, Any]] = []
        while len(seen) < 200:
            seen.append(json.loads(ws.receive_text()))
            if any(m.get("vehicle") for m in seen) and not seen[-1]["jobs"]:
                break
        assert any((m.get("vehicle") or {}).get("job") == job["id"] for m in seen)  # shown while it flew
        assert c.get(f"/api/jobs/{job['id']}").json()["status"] == "succeeded"
        after = json.loads(ws.receive_text())
        assert after["jobs"] == {} and "vehicle" not in after, after
