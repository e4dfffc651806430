"""``bench sim`` in a process of its own, for the tests that fly it through MAVSDK."""

from __future__ import annotations

import contextlib
import signal
import subprocess
import sys
from collections.abc import Iterator

from bench.devices.uri import free_udp_port


@contextlib.contextmanager
def sim_process(*flags: str) -> Iterator[int]:
    """``bench sim --mavlink udpout://127.0.0.1:PORT FLAGS...``; yields PORT once it is ready, and
    checks at the end that SIGTERM stopped it cleanly (exit 0, no traceback)."""
    port = free_udp_port()
    cmd = [sys.executable, "-m", "bench.cli", "sim", "--mavlink", f"udpout://127.0.0.1:{port}", *flags]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline() if proc.stdout is not None else ""
    assert line.startswith("sim ready:"), proc.stderr.read() if proc.poll() is not None and proc.stderr else line
    try:
        yield port
    finally:
        proc.send_signal(signal.SIGTERM)
        _out, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    assert "Traceback" not in err
