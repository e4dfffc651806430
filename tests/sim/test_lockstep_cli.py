"""`bench sim --lockstep`: the hover trial without the wall clock or MAVLink, recorded to MCAP."""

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
    simulated_s = float(re.search(r"lockstep: ([0-9.]+) s simulated", run.stdout).group(1))
    rms_cm = float(re.search(r"hold error ([0-9.]+) cm RMS", run.stdout).group(1))
    assert rms_cm < 5.0  # the companion's estimate pushed, the adaptive controller holds the 1 kg offset payload
    rec = open_recording(out)
    counts = {t: s.count for t, s in rec.summary().topics.items()}
    # the whole trial at 100 Hz: the take-off, 30 s at the hover point, the landing
    assert counts["/sim/truth_state"] == counts["/vehicle/rotors"]
    assert abs(counts["/vehicle/rotors"] - 100 * simulated_s) <= 6  # the figure is printed to 0.1 s
    assert simulated_s > 30.0 + 2.0  # 2 m up and down at well under 2 m/s
    commands = [m.name for _, _, m in rec.messages(["/vehicle/command"])]
    assert commands == ["arm", "takeoff", "offboard_start", "offboard_stop", "land"]  # the trial script's
    estimates = [m for _, _, m in rec.messages(["/companion/estimate"]) if m.confident and m.valid]
    assert estimates and abs(estimates[-1].mass_kg - 3.0) < 0.09  # the companion ran: its estimate within 3 %
    spec = rec.metadata["spec"]
    assert (spec["trial"], spec["runner"], spec["hover_s"]) == ("hover", "lockstep", "30.0")
    assert "spec_toml" in rec.metadata["vehicle"]
    truth = [m for _, _, m in rec.messages(["/sim/truth"])]
    assert abs(truth[-1].mass_kg - 3.0) < 1e-9  # 2 kg vehicle + 1 kg payload
    modes = [m.name for _, _, m in rec.messages(["/vehicle/mode"])]
    assert "OFFBOARD" in modes and modes[-1] == "AUTO.LAND" and not rec_armed_at_end(rec)


def rec_armed_at_end(rec) -> bool:
    return [m.armed for _, _, m in rec.messages(["/vehicle/state"])][-1]


def test_lockstep_refuses_bad_input_in_one_line() -> None:
    for args in (
        ["--lockstep", "-1"],
        ["--lockstep", "5", "--mavlink", "udpout://127.0.0.1:14999"],
        ["--lockstep", "5", "--payload-mass", "3.5"],
    ):
        run = subprocess.run(BENCH + args, capture_output=True, text=True, timeout=60)
        assert run.returncode == 2 and "Traceback" not in run.stderr
        assert len(run.stderr.strip().splitlines()) == 1, run.stderr
