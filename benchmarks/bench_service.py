"""The service's e-stop: how long ``POST /api/estop`` takes over HTTP, idle, while a hover trial and a
stand sweep run, and under load: the same two jobs while clients hammer every read route (the ``.rrd``
conversions included) and 50 WebSocket clients follow the live stream.

Target (issues 14 and 26): the e-stop's round trip under 100 ms, median and worst, whatever a client
does meanwhile; both running jobs end ``stopped``. The load comes from another process (its own
interpreter and its own share of the cores), so the figures are the service's, not the load's.
"""

from __future__ import annotations

import asyncio
import contextlib
import multiprocessing as mp
import os
import shutil
import statistics
import tempfile
import threading
import time
from collections import Counter
from functools import partial
from pathlib import Path
from typing import Any

import httpx

from benchmarks.report import md_table, write_section
from tests.service.conftest import TOKEN, Service, long_sweep, start_service, stop_service

IDLE_N = 100
FLIGHTS = 3
READS_PER_FLIGHT = 20
#: the load test: rounds (each starts a trial and a sweep), e-stops per round, the load's clients
LOAD_ROUNDS = 3
ESTOPS_PER_ROUND = 5
HTTP_CLIENTS = 12
WS_CLIENTS = 50
#: recordings the load converts to .rrd (copies of the sample hover, each touched again after its conversion)
CONVERTED = 12
#: the load process's niceness (see load_main)
LOAD_NICENESS = 10
REPO = Path(__file__).resolve().parent.parent


def _stand_of(job_id: int, message: dict[str, Any]) -> bool:
    return bool((message.get("stand") or {}).get("job") == job_id)


def _ms(c: httpx.Client, method: str, path: str) -> tuple[float, httpx.Response]:
    t0 = time.perf_counter()
    r = c.request(method, path)
    return 1000 * (time.perf_counter() - t0), r


def _start_jobs(svc: Service, c: httpx.Client) -> tuple[int, int]:
    """A hover trial in its hold and a stand sweep with the motor running; their ids."""
    auth = {"Authorization": f"Bearer {TOKEN}"}
    trial = c.post("/api/trials", json={"kind": "hover", "flight": {"hover_s": 120}}, headers=auth)
    assert trial.status_code == 202, trial.text
    svc.live(lambda m: (m.get("vehicle") or {}).get("phase") == "hold", timeout_s=120)
    cal = c.post("/api/calibrations", json={"spec": long_sweep(80)}, headers=auth)
    assert cal.status_code == 202, cal.text
    svc.live(partial(_stand_of, cal.json()["id"]), timeout_s=60)
    return int(trial.json()["id"]), int(cal.json()["id"])


# --- the load (another process) ---------------------------------------------------------------------
def _read_routes(names: list[str]) -> list[str]:
    first = names[0]
    return [
        "/api/devices",
        "/api/jobs",
        "/api/jobs?limit=1000",
        "/api/jobs/1",
        "/api/specs",
        "/api/recordings",
        f"/api/recordings/{first}",
        "/api/calibrations",
        "/api/jobs/2/plot",
        "/api/params/diff",
        "/openapi.json",
        "/docs",
        "/",
        "/static/page.js",
    ]


def _hammer(url: str, names: list[str], folder: Path, stop: Any, counts: Counter[str], lock: threading.Lock) -> None:
    routes = _read_routes(names)
    k = 0
    with httpx.Client(base_url=url, timeout=60.0) as c:
        while not stop.is_set():
            k += 1
            if k % 3 == 0:  # a conversion: a recording newer than its .rrd, so it is made again
                name = names[k % len(names)]
                path = f"/api/recordings/{name}/rrd"
                with contextlib.suppress(OSError):
                    os.utime(folder / name)
            else:
                path = routes[k % len(routes)]
            try:
                code = str(c.get(path).status_code)
            except httpx.HTTPError as exc:
                code = type(exc).__name__
            with lock:
                counts[f"{'rrd' if path.endswith('/rrd') else 'read'} {code}"] += 1


async def _follow(url: str, stop: Any, got: list[int], closed: list[int]) -> None:
    from websockets.asyncio.client import connect
    from websockets.exceptions import ConnectionClosed

    try:
        async with connect(url.replace("http", "ws") + "/api/live") as ws:
            while not stop.is_set():
                with contextlib.suppress(TimeoutError):
                    async with asyncio.timeout(0.5):
                        await ws.recv()
                        got[0] += 1
    except ConnectionClosed as exc:
        closed.append(exc.rcvd.code if exc.rcvd is not None else -1)


async def _followers(url: str, stop: Any) -> tuple[int, list[int]]:
    got: list[int] = [0]
    closed: list[int] = []
    await asyncio.gather(*(_follow(url, stop, got, closed) for _ in range(WS_CLIENTS)))
    return got[0], closed


def load_main(url: str, names: list[str], folder: str, stop: Any, ready: Any, out: Any) -> None:
    """The load: :data:`HTTP_CLIENTS` threads on every read route and the conversions, and
    :data:`WS_CLIENTS` followers of the live stream, until ``stop``; what each got into ``out``."""
    # the clients of a real service are other machines: here they share its two cores, so they yield
    # the CPU to it when both want it, as another machine's would not take it at all
    with contextlib.suppress(OSError):
        os.nice(LOAD_NICENESS)
    counts: Counter[str] = Counter()
    lock = threading.Lock()
    threads = [
        threading.Thread(target=_hammer, args=(url, names, Path(folder), stop, counts, lock), daemon=True)
        for _ in range(HTTP_CLIENTS)
    ]
    for t in threads:
        t.start()
    ready.set()
    messages, closed = asyncio.run(_followers(url, stop))
    for t in threads:
        t.join(60)
    out.put({"counts": dict(counts), "ws_messages": messages, "ws_closed": closed})


# --- the measurements --------------------------------------------------------------------------------
def main(write: bool = True) -> dict[str, list[float]]:
    got: dict[str, list[float]] = {"estop idle": [], "devices idle": [], "estop busy": [], "devices busy": []}
    loaded: dict[str, list[float]] = {"estop, jobs running": [], "estop, again": [], "devices": []}
    server_ms: list[float] = []
    ends: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        (root / "store").mkdir()
        recordings = root / "data" / "recordings"
        recordings.mkdir(parents=True)
        names = [f"load-{k:02d}.mcap" for k in range(CONVERTED)]
        for name in names:
            shutil.copy(REPO / "recordings" / "hover.mcap", recordings / name)
        svc = start_service(root / "data", root / "store", root / "serve.log")
        try:
            with svc.client() as c:
                for _ in range(IDLE_N):
                    got["devices idle"].append(_ms(c, "GET", "/api/devices")[0])
                    got["estop idle"].append(_ms(c, "POST", "/api/estop")[0])
                for k in range(FLIGHTS):
                    print(f"flight {k + 1}/{FLIGHTS}: hover and a stand sweep, then the e-stop ...", flush=True)
                    trial, cal = _start_jobs(svc, c)
                    for _ in range(READS_PER_FLIGHT):
                        got["devices busy"].append(_ms(c, "GET", "/api/devices")[0])
                    ms, r = _ms(c, "POST", "/api/estop")
                    got["estop busy"].append(ms)
                    server_ms.append(r.json()["elapsed_ms"])
                    assert sorted(r.json()["jobs"]) == sorted([trial, cal]), r.text
                    for job in (trial, cal):
                        svc.wait_job(job)
                load = _load_rounds(svc, c, names, recordings, loaded, server_ms, ends)
        finally:
            stop_service(svc)
    _report(got, loaded, server_ms, ends, load, write)
    return {**got, **loaded}


def _load_rounds(
    svc: Service,
    c: httpx.Client,
    names: list[str],
    folder: Path,
    loaded: dict[str, list[float]],
    server_ms: list[float],
    ends: list[str],
) -> dict[str, Any]:
    ctx = mp.get_context("spawn")
    stop, ready, out = ctx.Event(), ctx.Event(), ctx.Queue()
    proc = ctx.Process(target=load_main, args=(svc.url, names, str(folder), stop, ready, out), daemon=True)
    try:
        for k in range(LOAD_ROUNDS):
            print(f"load round {k + 1}/{LOAD_ROUNDS}: hover and a stand sweep ...", flush=True)
            trial, cal = _start_jobs(svc, c)
            if k == 0:
                proc.start()
                assert ready.wait(60)
            time.sleep(3.0)  # the load in full swing: conversions running, 50 followers connected
            for _ in range(5):
                loaded["devices"].append(_ms(c, "GET", "/api/devices")[0])
            for n in range(ESTOPS_PER_ROUND):
                ms, r = _ms(c, "POST", "/api/estop")
                assert r.status_code == 200, r.text
                loaded["estop, jobs running" if n == 0 else "estop, again"].append(ms)
                server_ms.append(r.json()["elapsed_ms"])
                if n == 0:
                    assert sorted(r.json()["jobs"]) == sorted([trial, cal]), r.text
                time.sleep(0.2)
                loaded["devices"].append(_ms(c, "GET", "/api/devices")[0])
            for job in (trial, cal):
                ends.append(svc.wait_job(job, timeout_s=120)["status"])
        stop.set()
        result: dict[str, Any] = out.get(timeout=120)
    finally:
        stop.set()
        if proc.pid is not None:
            proc.join(60)
            if proc.is_alive():
                proc.kill()
    return result


def _row(name: str, v: list[float]) -> list[object]:
    return [name, len(v), f"{statistics.median(v):.2f}", f"{max(v):.2f}"]


def _report(
    got: dict[str, list[float]],
    loaded: dict[str, list[float]],
    server_ms: list[float],
    ends: list[str],
    load: dict[str, Any],
    write: bool,
) -> None:
    table = md_table(["request", "n", "median ms", "max ms"], [_row(n, v) for n, v in got.items()])
    estops = loaded["estop, jobs running"] + loaded["estop, again"]
    load_table = md_table(
        ["request (under load)", "n", "median ms", "max ms"],
        [_row(n, v) for n, v in loaded.items()] + [_row("estop, all", estops)],
    )
    counts: dict[str, int] = load["counts"]
    answered = ", ".join(f"{n} {k}" for k, n in sorted(counts.items()))
    stopped = sum(1 for e in ends if e == "stopped")
    worst, median = max(estops), statistics.median(estops)
    met = worst < 100 and median < 100 and stopped == len(ends)
    verdict = (
        f"Target met: under load the e-stop took {median:.1f} ms median, {worst:.1f} ms at worst (limit 100 ms), "
        f"and all {len(ends)} jobs ended `stopped`."
        if met
        else f"Target NOT met: under load the e-stop took {median:.1f} ms median, {worst:.1f} ms at worst "
        f"(limit 100 ms); jobs ended {', '.join(ends)}."
    )
    print(table)
    print(load_table)
    print(verdict)
    print(f"load answered: {answered}; live: {load['ws_messages']} messages, closed {load['ws_closed']}")
    print(f"the e-stop's own work (elapsed_ms): at most {max(server_ms):.2f} ms")
    load_avg = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    body = f"""`bench serve` on the simulated backend in its own process, reached over loopback HTTP (httpx).
Idle: {IDLE_N} e-stops and {IDLE_N} reads of `GET /api/devices`, alternating. Busy: {FLIGHTS} times a
hover trial in its hold and a stand sweep with the motor running, {READS_PER_FLIGHT} reads and then
the e-stop (which ends both jobs; the next round starts them again). Round trips, client side:

{table}

**Under load** (`make bench`, issue 26): {LOAD_ROUNDS} rounds of the same two jobs (a hover trial in its
hold, a stand sweep with the motor running) while another process (at niceness {LOAD_NICENESS}: a real
service's clients are other machines, which take none of its CPU) keeps {HTTP_CLIENTS} HTTP clients on
every read route, one request in three a `.rrd` conversion of one of {CONVERTED} recordings (each
touched again so it is made anew), and {WS_CLIENTS} WebSocket clients follow the live stream. In each
round {ESTOPS_PER_ROUND} e-stops, 0.2 s apart: the first with both jobs running (the vehicle lands,
the stand stops), the second terminates the flight (the motors stop), the rest find nothing left to
stop; a read of the device status after each:

{load_table}

{verdict} The service's own share (`elapsed_ms`, the e-stop's work without HTTP) was at most
{max(server_ms):.2f} ms. The load was answered: {answered} (503: a conversion told to come back,
the bound of `bench/service/limits.py`); the live followers got {load["ws_messages"]} messages and
{len(load["ws_closed"])} of them were closed. The e-stop runs on the event loop and never asks the
shared thread pool for a thread, so no read a client can send queues in front of it; what is left is
the interpreter lock it shares with the simulated hardware's threads, and the machine's two cores
(the load average at the end of this run, 1/5/15 min: {load_avg}; anything else running on the
machine adds to the worst case)."""
    if write:
        write_section("service", "Service e-stop latency", body)


if __name__ == "__main__":
    main()
