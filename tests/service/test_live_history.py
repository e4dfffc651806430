"""The live stream's history (bench/service/live.py): a client that joins mid-flight gets the
vehicle's last 20 s first, and nothing of a flight that has ended."""

from __future__ import annotations

import asyncio
import json

from bench.service.live import HISTORY_S, LiveHub


def _fly(hub: LiveHub, job: int, seconds: float, rate_hz: float = 20.0) -> None:
    hub.job("vehicle", {"id": job})
    for i in range(int(seconds * rate_hz) + 1):
        t = i / rate_hz
        hub.update("vehicle", {"job": job, "t_s": t, "rotor_thrust_n": [5.0 + t] * 4, "theta_deg": [t] * 4})


def _first(hub: LiveHub) -> dict:
    async def first() -> dict:
        client = hub.subscribe()
        assert client is not None
        return json.loads(await asyncio.wait_for(client.queue.get(), 1.0))

    return asyncio.run(first())


def test_a_client_joining_mid_flight_gets_the_last_20_s_first() -> None:
    hub = LiveHub()
    _fly(hub, 7, 30.0)
    history = _first(hub)["history"]["vehicle"]
    times = [t for t, _thrust, _theta in history]
    assert times[-1] == 30.0 and times[0] >= 30.0 - HISTORY_S and times[0] <= 30.0 - HISTORY_S + 0.05
    assert len(times) == 401 and times == sorted(times)  # 20 s at 20 Hz, both ends
    _t, thrust, theta = history[-1]
    assert thrust == [35.0] * 4 and theta == [30.0] * 4


def test_nothing_of_an_ended_flight_is_sent_and_a_new_flight_starts_afresh() -> None:
    hub = LiveHub()
    _fly(hub, 7, 10.0)
    hub.job("vehicle", None)  # the trial ended: its section and its history go
    assert hub.history() == [] and "vehicle" not in hub.snapshot()
    _fly(hub, 8, 2.0)  # a new flight's clock starts again at 0
    times = [t for t, _a, _b in _first(hub)["history"]["vehicle"]]
    assert times[0] == 0.0 and times[-1] == 2.0
