"""The service's e-stop: how long ``POST /api/estop`` takes over HTTP, idle and while a hover trial and
a stand sweep run, against a read-only route (``GET /api/devices``) in the same runs as the baseline.

Target (issue 14): the e-stop answers within 100 ms, even while jobs hold the devices.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from functools import partial
from pathlib import Path
from typing import Any

import httpx

from benchmarks.report import md_table, write_section
from tests.service.conftest import TOKEN, long_sweep, start_service, stop_service

IDLE_N = 100
FLIGHTS = 3
READS_PER_FLIGHT = 20


def _stand_of(job_id: int, message: dict[str, Any]) -> bool:
    return bool((message.get("stand") or {}).get("job") == job_id)


def _ms(c: httpx.Client, method: str, path: str) -> tuple[float, httpx.Response]:
    t0 = time.perf_counter()
    r = c.request(method, path)
    return 1000 * (time.perf_counter() - t0), r


def main(write: bool = True) -> dict[str, list[float]]:
    got: dict[str, list[float]] = {"estop idle": [], "devices idle": [], "estop busy": [], "devices busy": []}
    server_ms: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        (root / "store").mkdir()
        svc = start_service(root / "data", root / "store", root / "serve.log")
        auth = {"Authorization": f"Bearer {TOKEN}"}
        try:
            with svc.client() as c:
                for _ in range(IDLE_N):
                    got["devices idle"].append(_ms(c, "GET", "/api/devices")[0])
                    got["estop idle"].append(_ms(c, "POST", "/api/estop")[0])
                for k in range(FLIGHTS):
                    print(f"flight {k + 1}/{FLIGHTS}: hover and a stand sweep, then the e-stop ...", flush=True)
                    trial = c.post("/api/trials", json={"kind": "hover", "flight": {"hover_s": 60}}, headers=auth)
                    svc.live(lambda m: (m.get("vehicle") or {}).get("phase") == "hold")
                    cal = c.post("/api/calibrations", json={"spec": long_sweep(60)}, headers=auth).json()["id"]
                    svc.live(partial(_stand_of, cal))
                    for _ in range(READS_PER_FLIGHT):
                        got["devices busy"].append(_ms(c, "GET", "/api/devices")[0])
                    ms, r = _ms(c, "POST", "/api/estop")
                    got["estop busy"].append(ms)
                    server_ms.append(r.json()["elapsed_ms"])
                    assert sorted(r.json()["jobs"]) == sorted([trial.json()["id"], cal]), r.text
                    for job in (trial.json()["id"], cal):
                        svc.wait_job(job)
        finally:
            stop_service(svc)
    rows = [[name, len(v), f"{statistics.median(v):.2f}", f"{max(v):.2f}"] for name, v in got.items()]
    table = md_table(["request", "n", "median ms", "max ms"], rows)
    worst = max(got["estop busy"])
    ratio = statistics.median(got["estop busy"]) / statistics.median(got["devices busy"])
    verdict = (
        f"Target met: the slowest e-stop with jobs running took {worst:.1f} ms (limit 100 ms)."
        if worst < 100
        else f"Target NOT met: an e-stop with jobs running took {worst:.1f} ms (limit 100 ms)."
    )
    print(table)
    print(verdict)
    body = f"""`bench serve` on the simulated backend in its own process, reached over loopback HTTP (httpx).
Idle: {IDLE_N} e-stops and {IDLE_N} reads of `GET /api/devices`, alternating. Busy: {FLIGHTS} times a
hover trial in its hold and a stand sweep with the motor running, {READS_PER_FLIGHT} reads and then
the e-stop (which ends both jobs; the next round starts them again). Round trips, client side:

{table}

{verdict} With jobs running an e-stop costs {ratio:.2f}x a read of the device status; the service's
own share of it (`elapsed_ms`, the e-stop's work without HTTP) was at most {max(server_ms):.2f} ms.
The e-stop only schedules its actions (the stand's two lines are written at once; the landing runs on
the trial's own loop), so its time is the HTTP round trip."""
    if write:
        write_section("service", "Service e-stop latency", body)
    return got


if __name__ == "__main__":
    main()
