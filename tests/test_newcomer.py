"""A newcomer's first hour (issue 27), walked from a fresh project folder through the real console
script: `bench trial hover`, `bench calibrate --connect sim://` as the README spells it, and
`bench trial hover` stopped with Ctrl-C. Each one says what it does, finishes within its time, and
prints the bench's own lines only: no library log line (MAVSDK's `[12:00:00|Debug] ...`), no
colour codes into a pipe; the abort is said before any figure."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

#: a library's log line: MAVSDK's "[07:48:44|Debug] MAVLink: info: Armed (system_impl.cpp:390)",
#: uvicorn's "INFO:     ...", pymavlink's tracebacks
LIBRARY_LINE = re.compile(r"\[\d\d:\d\d:\d\d\|(Debug|Info |Warn |Error)\]|^INFO: |Traceback", re.M)


def _bench(project: Path) -> tuple[list[str], dict[str, str]]:
    env = {**os.environ, "BENCH_LOG": str(project / "bench.log")}
    return [sys.executable, "-m", "bench.cli", "--project", str(project)], env


def _quiet(text: str) -> None:
    assert not LIBRARY_LINE.search(text), text
    assert "\x1b[" not in text, repr(text[:400])


@pytest.mark.timeout(400)
def test_a_newcomer_s_first_three_commands(tmp_path: Path) -> None:
    bench, env = _bench(tmp_path)

    # 1. the plain hover: its first line says what it flies; the default flight, 20 s of hold
    t0 = time.monotonic()
    run = subprocess.run([*bench, "trial", "hover"], capture_output=True, text=True, timeout=120, env=env)
    assert run.returncode == 0, run.stderr
    assert run.stderr.splitlines()[0].startswith("hover trial: morphing, no payload, 20 s hold"), run.stderr
    assert "trials/hover_offset.toml" in run.stderr.splitlines()[0]
    _quiet(run.stderr + run.stdout)
    assert "hover trial, morphing, seed 1" in run.stdout and "ABORTED" not in run.stdout
    assert list(tmp_path.glob("trial-hover-*.mcap")), "the recording goes to the project folder"
    hover_s = time.monotonic() - t0
    assert (tmp_path / "bench.log").read_text().count("mavsdk INFO") >= 1  # the library's log kept, aside

    # 2. the calibration as the README spells it: the simulated stand runs fast by default, with a
    #    progress line per plateau into a pipe (not a bar that only shows at the end)
    t0 = time.monotonic()
    run = subprocess.run(
        [*bench, "calibrate", "--connect", "sim://", "-o", str(tmp_path / "cal")],
        capture_output=True,
        text=True,
        timeout=60,  # the "under a minute"; at 10x it takes about 35 s on two cores
        env=env,
    )
    assert run.returncode == 0, run.stderr
    assert run.stderr.splitlines()[0].startswith("simulated stand at 10x real time")
    steps = [line for line in run.stderr.splitlines() if re.search(r"step \d+/35", line)]
    assert len(steps) == 35, run.stderr
    assert "quality        passed" in run.stdout
    _quiet(run.stderr + run.stdout)
    calibrate_s = time.monotonic() - t0

    # 3. a hover stopped with Ctrl-C in its hold: the abort first, the figures labelled, exit 3
    proc = subprocess.Popen(
        [*bench, "trial", "hover", "--duration", "60"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    assert proc.stderr is not None
    seen = []
    deadline = time.monotonic() + 90
    for line in proc.stderr:
        seen.append(line)
        if re.match(r"\s*[\d.]+ s  hold ", line) or time.monotonic() > deadline:  # the progress line's phase
            break
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    err = "".join(seen) + err
    assert proc.returncode == 3, err
    after = err[err.index("aborting: Ctrl-C") :].splitlines()
    assert "ABORTED, landing" in "\n".join(after), err
    told = next(i for i, line in enumerate(after) if line.startswith("trial aborted: Ctrl-C"))
    assert "before the abort" in after[told]
    title = " ".join(out.split("┏")[0].split())
    assert title.startswith("ABORTED (Ctrl-C): hover trial") and title.endswith("the flight before the abort"), out
    _quiet(err + out)
    print(f"\nhover {hover_s:.0f} s, calibrate {calibrate_s:.0f} s wall")
