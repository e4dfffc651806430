"""The live stream: the bench's current state at :data:`RATE_HZ` to every WebSocket client.

The job threads put what they see into the hub (:meth:`LiveHub.update`, never blocking: a lock
held for a dict assignment). One broadcaster task turns the state into one JSON text per tick and
offers it to each client's queue of :data:`QUEUE_DEPTH`; a client whose queue is full (it has
not taken a second's worth of messages) is dropped with close code 1013 ("try again later").
So a slow or stuck client costs the bench nothing and the others nothing. :func:`follow` is one
WebSocket client's side: its queue's texts out, until it goes, is dropped or the service stops.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from fastapi import WebSocket, WebSocketDisconnect

from bench.service.store import plain

RATE_HZ = 20.0
#: a second of messages: more than that unread and the client is dropped
QUEUE_DEPTH = int(RATE_HZ)


@dataclass(eq=False)
class Client:
    queue: asyncio.Queue[str | None] = field(default_factory=lambda: asyncio.Queue(QUEUE_DEPTH))
    dropped: bool = False


class LiveHub:
    """The latest state by section (``vehicle``, ``stand``, ``jobs`` …) and the clients that follow it."""

    def __init__(self, rate_hz: float = RATE_HZ) -> None:
        self.period_s = 1.0 / rate_hz
        self._lock = threading.Lock()
        self._state: dict[str, Any] = {"jobs": {}}
        self._clients: set[Client] = set()
        self.dropped = 0
        self.seq = 0

    # --- the bench side (any thread) ---------------------------------------------------------
    def update(self, section: str, value: Any) -> None:
        with self._lock:
            self._state[section] = value

    def job(self, device: str, value: dict[str, Any] | None) -> None:
        """The job running on ``device`` (None: none)."""
        with self._lock:
            jobs = dict(self._state["jobs"])
            if value is None:
                jobs.pop(device, None)
            else:
                jobs[device] = value
            self._state["jobs"] = jobs

    def snapshot(self) -> dict[str, Any]:
        with self._lock:
            return dict(self._state)

    # --- the clients' side (the event loop) ---------------------------------------------------
    def subscribe(self) -> Client:
        client = Client()
        self._clients.add(client)
        return client

    def unsubscribe(self, client: Client) -> None:
        self._clients.discard(client)

    @property
    def clients(self) -> int:
        return len(self._clients)

    def tick(self) -> None:
        """Offer the current state to every client; drop those that are a second behind."""
        if not self._clients:
            return
        self.seq += 1
        text = json.dumps(
            plain({"seq": self.seq, "time_unix_s": round(time.time(), 3), **self.snapshot()}), allow_nan=False
        )
        for client in list(self._clients):
            try:
                client.queue.put_nowait(text)
            except asyncio.QueueFull:
                self._drop(client)

    def _drop(self, client: Client) -> None:
        client.dropped = True
        self.dropped += 1
        self._clients.discard(client)
        while not client.queue.empty():  # make room for the sentinel that ends its sender
            client.queue.get_nowait()
        client.queue.put_nowait(None)

    async def run(self) -> None:
        """The broadcaster (one task for the whole service)."""
        while True:
            started = time.monotonic()
            self.tick()
            await asyncio.sleep(max(0.0, self.period_s - (time.monotonic() - started)))

    async def close(self) -> None:
        for client in list(self._clients):
            with contextlib.suppress(asyncio.QueueFull):
                client.queue.put_nowait(None)
        self._clients.clear()


async def follow(hub: LiveHub, ws: WebSocket) -> None:
    """Send the hub's state to the accepted ``ws`` until the client goes, is dropped for being a second
    behind (close code 1013, "too slow: dropped") or the service stops (1013, "service stopping")."""
    client = hub.subscribe()
    try:
        while True:
            text = await client.queue.get()
            if text is None:
                await ws.close(code=1013, reason="too slow: dropped" if client.dropped else "service stopping")
                return
            await ws.send_text(text)
    except (WebSocketDisconnect, RuntimeError):
        pass
    finally:
        hub.unsubscribe(client)
