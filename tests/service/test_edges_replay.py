"""``bench replay --web`` on loopback by default (issue 26): the viewer page and the data's server listen
on 127.0.0.1 only, as the README says ("serves the web viewer on localhost"), read from the kernel's own
table of listening sockets; ``--web-host`` opens them on purpose."""

from __future__ import annotations

import signal
import subprocess
import sys
import urllib.parse
import urllib.request
from pathlib import Path

from tests.service.conftest import free_tcp_port

REPO = Path(__file__).resolve().parents[2]
TCP_LISTEN = "0A"


def listening_addresses(port: int) -> set[str]:
    """The local addresses the kernel has a listening TCP socket on ``port`` for (IPv4 and IPv6)."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            address, port_hex = fields[1].split(":")
            if fields[3] == TCP_LISTEN and int(port_hex, 16) == port:
                found.add(address)
    return found


def serve(*options: str) -> tuple[subprocess.Popen[str], int, int]:
    port = free_tcp_port()
    cmd = [sys.executable, "-m", "bench.cli", "replay", str(REPO / "recordings" / "hover.mcap"), "--web"]
    cmd += ["--web-port", str(port), *options]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    line = proc.stdout.readline()
    assert line.startswith("serving flight dashboard"), (line, proc.poll())
    url = line.split(" at ", 1)[1].split()[0]
    data = urllib.parse.unquote(urllib.parse.urlsplit(url).query.removeprefix("url="))
    return proc, port, int(urllib.parse.urlsplit(data.removeprefix("rerun+")).port or 0)


def stop(proc: subprocess.Popen[str]) -> str:
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 0 and "Traceback" not in err, err
    return err


def test_the_web_viewer_listens_on_loopback_only() -> None:
    proc, web, grpc = serve()
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=10) as page:
            assert page.status == 200 and b"<html" in page.read().lower()
        assert listening_addresses(web) == {"0100007F"}, listening_addresses(web)  # 127.0.0.1, nothing else
        assert listening_addresses(grpc) == {"0100007F"}, listening_addresses(grpc)
    finally:
        assert "stopped" in stop(proc)
    assert listening_addresses(web) == set()  # the viewer's server went with the command


def test_web_host_opens_it_to_the_network_when_asked() -> None:
    proc, web, _grpc = serve("--web-host", "0.0.0.0")
    try:
        assert listening_addresses(web) == {"00000000"}
    finally:
        stop(proc)
