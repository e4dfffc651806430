"""The live stream: the bench's current state at :data:`RATE_HZ` to every WebSocket client.

The job threads put what they see into the hub (:meth:`LiveHub.update`, never blocking: a lock
held for a dict assignment). One broadcaster task turns the state into one JSON text per tick and
offers it to each client's queue of :data:`QUEUE_DEPTH`; a client whose queue is full (it has
not taken a second's worth of messages) is dropped with close code 1013 ("try again later").
So a slow or stuck client costs the bench nothing and the others nothing. :func:`follow` is one
WebSocket client's side: its queue's texts out, until it goes, is dropped or the service stops.

Limits: at most :data:`MAX_CLIENTS` follow at once (one more is accepted and closed at once with
1013, "too many live clients"); a client's messages are read as they come and dropped (the stream
takes no input), so the protocol's pings and pongs keep flowing and a client that sends is not cut
off; a message longer than :data:`MAX_MESSAGE_BYTES` closes it (1009), and uvicorn is told the same
bound (:data:`UVICORN_WS`), so it never buffers more than that of any client.

A section a job filled (its value names the job: ``{"job": ID, ...}``: ``vehicle``, ``stand``) is
taken out of the state when the job's device is freed (:meth:`LiveHub.job` with None): the stream
shows no vehicle after the trial ended.

History: the hub keeps the flying vehicle's last :data:`HISTORY_S` of ``(t_s, rotor_thrust_n,
theta_deg)``, and a new client's first message is ``{"history": {"vehicle": [[t, [..4], [..4]], ...]}}``:
a page opened mid-flight draws the last 20 s at once instead of starting empty. It goes with the
vehicle section when the trial ends.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import json
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from fastapi import WebSocket, WebSocketDisconnect

from bench.service.store import plain

RATE_HZ = 20.0
#: the vehicle's recent samples a new client gets first (the operator page plots the last 20 s)
HISTORY_S = 20.0
#: a second of messages: more than that unread and the client is dropped
QUEUE_DEPTH = int(RATE_HZ)
#: clients following at once (the operator page is one; the load test of `make bench` runs 50)
MAX_CLIENTS = 64
#: the longest message a client may send (the stream takes none: anything is read and dropped)
MAX_MESSAGE_BYTES = 4096
#: the WebSocket settings ``bench serve`` gives uvicorn: frames bounded as above (its default is
#: 16 MiB, buffered whole), a ping every 20 s answered within 20 s
UVICORN_WS: dict[str, Any] = {
    "ws_max_size": MAX_MESSAGE_BYTES,
    "ws_max_queue": 4,
    "ws_ping_interval": 20.0,
    "ws_ping_timeout": 20.0,
}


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
        #: (t_s, rotor_thrust_n, theta_deg) of the flying vehicle, the last HISTORY_S
        self._history: collections.deque[tuple[float, Any, Any]] = collections.deque()
        self._clients: set[Client] = set()
        self.dropped = 0
        self.seq = 0

    # --- the bench side (any thread) ---------------------------------------------------------
    def update(self, section: str, value: Any) -> None:
        with self._lock:
            self._state[section] = value
            if section == "vehicle" and isinstance(value, dict) and isinstance(value.get("t_s"), int | float):
                self._remember(float(value["t_s"]), value.get("rotor_thrust_n"), value.get("theta_deg"))

    def _remember(self, t_s: float, thrust: Any, theta: Any) -> None:
        h = self._history
        if h and t_s < h[-1][0]:  # another flight's clock
            h.clear()
        if h and t_s == h[-1][0]:
            return
        h.append((t_s, thrust, theta))
        while h and h[0][0] < t_s - HISTORY_S:
            h.popleft()

    def history(self) -> list[tuple[float, Any, Any]]:
        with self._lock:
            return list(self._history)

    def job(self, device: str, value: dict[str, Any] | None) -> None:
        """The job running on ``device`` (None: none; the sections that job filled go with it)."""
        with self._lock:
            jobs = dict(self._state["jobs"])
            if value is None:
                ended = jobs.pop(device, None)
                if ended is not None:
                    for section, data in list(self._state.items()):
                        if section != "jobs" and isinstance(data, dict) and data.get("job") == ended.get("id"):
                            del self._state[section]
                            if section == "vehicle":
                                self._history.clear()
            else:
                jobs[device] = value
            self._state["jobs"] = jobs

    def snapshot(self) -> dict[str, Any]:
        with self._lock:
            return dict(self._state)

    # --- the clients' side (the event loop) ---------------------------------------------------
    def subscribe(self) -> Client | None:
        """A new client's queue, or None when :data:`MAX_CLIENTS` already follow."""
        if len(self._clients) >= MAX_CLIENTS:
            return None
        client = Client()
        history = self.history()
        if history:  # the first message: what the plots would have drawn had the client been there
            text = json.dumps(plain({"history": {"vehicle": history}}), allow_nan=False)
            client.queue.put_nowait(text)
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
    behind (close code 1013, "too slow: dropped"), sends too long a message (1009) or the service stops
    (1013, "service stopping"); what the client sends meanwhile is read and dropped."""
    client = hub.subscribe()
    if client is None:
        await ws.close(code=1013, reason=f"too many live clients ({MAX_CLIENTS}): try again later")
        return
    sender = asyncio.ensure_future(_send(client, ws))
    reader = asyncio.ensure_future(_read(ws))
    try:
        await asyncio.wait((sender, reader), return_when=asyncio.FIRST_COMPLETED)
    finally:
        hub.unsubscribe(client)
        for task in (sender, reader):
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError, WebSocketDisconnect, RuntimeError):
                await task


async def _send(client: Client, ws: WebSocket) -> None:
    with contextlib.suppress(WebSocketDisconnect, RuntimeError):
        while True:
            text = await client.queue.get()
            if text is None:
                await ws.close(code=1013, reason="too slow: dropped" if client.dropped else "service stopping")
                return
            await ws.send_text(text)


async def _read(ws: WebSocket) -> None:
    """Take the client's messages as they come (so its pings and pongs are never stuck behind them)."""
    with contextlib.suppress(WebSocketDisconnect, RuntimeError):
        while True:
            message = await ws.receive()
            if message["type"] == "websocket.disconnect":
                return
            size = len(message.get("bytes") or b"") + len((message.get("text") or "").encode("utf-8", "replace"))
            if size > MAX_MESSAGE_BYTES:
                await ws.close(
                    code=1009, reason=f"message too big: the stream takes none over {MAX_MESSAGE_BYTES} bytes"
                )
                return
