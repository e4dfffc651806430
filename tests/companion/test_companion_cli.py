"""``bench companion`` refuses bad input with one line and exit status 2, before touching anything."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.ports import quiet_port


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "bench.cli", "companion", *args], capture_output=True, text=True, timeout=60
    )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--mode", "wrong"], "--mode must be one of adaptive, morph, estimate-only, fixed"),
        (["--mode", "fixed", "--arms", "serial:///tmp/x"], "--mode fixed has no arm servos"),
        (["--mode", "adaptive"], "--mode adaptive needs the arm servos"),
        (["--arms", "serial:///nonexistent/dir/dxl"], "cannot open /nonexistent/dir/dxl"),
        (["--vehicle", "udpin:127.0.0.1:14541", "--mode", "fixed"], "udpin:"),
        (["--duration", "nan", "--mode", "fixed"], "--duration must be a positive number"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(args, message):
    run = _run(*args)
    assert run.returncode == 2, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in run.stderr


def test_no_flight_controller_is_one_line_and_exit_2():
    port = quiet_port()
    run = _run("--vehicle", f"udpin://127.0.0.1:{port}", "--mode", "fixed", "--timeout", "1")
    assert run.returncode == 2
    assert run.stderr.strip().splitlines() == [f"error: no autopilot heartbeat on udpin://127.0.0.1:{port} within 1 s"]
