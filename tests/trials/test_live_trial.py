"""`bench trial hover --live web --live-save LIVE.rrd`: a real-time flight through MAVSDK, streamed.

The console command in a subprocess, as a user runs it: the web viewer's page is served on
loopback (and nothing of it on another interface), and the .rrd the live stream writes as it goes
is read with Rerun's own reader twice while the vehicle flies: the second look holds more of it.
Once landed, the live stream holds the entities of `bench replay` of the MCAP, and no server of the
view is left listening.
"""

from __future__ import annotations

import subprocess
import sys
import time
import urllib.request
from pathlib import Path

from bench.dashboards import layout as L
from bench.dashboards.convert import build_replay, save_rrd
from tests.dashboards.rrd_rows import rows_by_entity


def listening_addresses(port: int) -> set[str]:
    """The local addresses a TCP socket listens on at ``port`` (from /proc/net/tcp and tcp6)."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table) as f:
            for row in f.read().splitlines()[1:]:
                local, state = row.split()[1], row.split()[3]
                address, hex_port = local.rsplit(":", 1)
                if state == "0A" and int(hex_port, 16) == port:  # LISTEN
                    found.add(address)
    return found


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_a_live_trial_is_served_on_loopback_and_grows_while_it_flies(tmp_path: Path) -> None:
    record, live_rrd, port = tmp_path / "hover.mcap", tmp_path / "live.rrd", free_port()
    cmd = [sys.executable, "-m", "bench.cli", "trial", "hover", "--duration", "2", "--seed", "2", "-o", str(record)]
    cmd += ["--live", "web", "--live-port", str(port), "--live-save", str(live_rrd)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stderr is not None
        first = proc.stderr.readline()
        assert first.startswith(f"live view at http://127.0.0.1:{port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A"), first
        with urllib.request.urlopen(first.split(" at ", 1)[1].split()[0], timeout=10) as page:
            assert page.status == 200 and b"<html" in page.read(4096).lower()
        grpc_port = int(first.split("%3A")[-1].split("%2F")[0])
        for listening in (port, grpc_port):
            assert listening_addresses(listening) == {"0100007F"}, listening  # 127.0.0.1 only
        looks: list[int] = []
        seen_at = 0.0
        deadline = time.monotonic() + 60
        while proc.poll() is None and len(looks) < 2 and time.monotonic() < deadline:
            time.sleep(0.5)
            if live_rrd.exists() and live_rrd.stat().st_size:
                rows = rows_by_entity(live_rrd, tmp_path / "look.rrd").get(L.VEHICLE, 0)
                if rows and (not looks or time.monotonic() > seen_at + 2.0):
                    looks.append(rows)
                    seen_at = time.monotonic()
        assert proc.poll() is None, "the flight ended before the second look"
        stderr = first + proc.communicate(timeout=120)[1]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    print(f"{L.VEHICLE} rows at the two looks: {looks}")
    assert proc.returncode == 0, stderr
    assert listening_addresses(port) == listening_addresses(grpc_port) == set()  # its servers ended with it
    assert len(looks) == 2 and 0 < looks[0] < looks[1], looks  # growing while it flies
    summary = [line for line in stderr.splitlines() if line.startswith("live view: ")]
    assert len(summary) == 1 and "dropped" not in summary[0] and "stopped" not in summary[0], stderr
    live = rows_by_entity(live_rrd, tmp_path / "final.rrd")
    replay = rows_by_entity(save_rrd(build_replay([record]), tmp_path / "replay.rrd"), tmp_path / "r.rrd")
    assert set(live) == set(replay)
    assert live[L.VEHICLE] == replay[L.VEHICLE] > looks[1]
