"""The live telemetry stream: ``WS /api/live`` (:mod:`bench.service.live` has the hub behind it)."""

from __future__ import annotations

from fastapi import APIRouter, WebSocket

from bench.service.auth import LiveReader, live_subprotocol
from bench.service.live import LiveHub, follow

router = APIRouter()


@router.websocket("/api/live", dependencies=[LiveReader])
async def live(ws: WebSocket) -> None:
    """The bench's state at ~20 Hz as JSON: jobs and their progress, the vehicle (rotor thrusts, arm
    angles, position, estimate), the stand. A client a second behind is dropped (close code 1013)."""
    hub: LiveHub = ws.app.state.hub
    await ws.accept(subprotocol=live_subprotocol(ws))
    await follow(hub, ws)
