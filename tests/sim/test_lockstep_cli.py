"""`bench sim --lockstep`: a batch hover without the wall clock or MAVLink, recorded to MCAP."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from bench.telemetry.reader import open_recording

BENCH = [sys.executable, "-m", "bench.cli", "sim"]


def test_lockstep_hover_with_payload_is_recorded_and_holds(tmp_path: Path) -> None:
    out = tmp_path / "batch.mcap"
    run = subprocess.run(
        [
            *BENCH,
            "--lockstep",
            "30",
            "--payload-mass",
            "1",
            "--payload-at",
            "0",
            "0.15",
            "--seed",
            "3",
            "--record",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr
    rms_cm = float(re.search(r"hold error ([0-9.]+) cm RMS", run.stdout).group(1))
    assert rms_cm < 5.0  # the companion's estimate pushed, the adaptive controller holds the 1 kg offset payload
    rec = open_recording(out)
    counts = {t: s.count for t, s in rec.summary().topics.items()}
    assert counts["/sim/truth_state"] == counts["/vehicle/rotors"] == 3000  # 30 s at 100 Hz
    estimates = [m for _, _, m in rec.messages(["/companion/estimate"]) if m.confident and m.valid]
    assert estimates and abs(estimates[-1].mass_kg - 3.0) < 0.09  # the companion ran: its estimate within 3 %
    assert rec.metadata["spec"]["trial"] == "lockstep_hover" and "spec_toml" in rec.metadata["vehicle"]
    truth = [m for _, _, m in rec.messages(["/sim/truth"])]
    assert abs(truth[-1].mass_kg - 3.0) < 1e-9  # 2 kg vehicle + 1 kg payload


def test_lockstep_refuses_bad_input_in_one_line() -> None:
    for args in (["--lockstep", "-1"], ["--lockstep", "5", "--mavlink", "udpout://127.0.0.1:14999"]):
        run = subprocess.run(BENCH + args, capture_output=True, text=True, timeout=60)
        assert run.returncode == 2 and "Traceback" not in run.stderr
        assert len(run.stderr.strip().splitlines()) == 1, run.stderr
