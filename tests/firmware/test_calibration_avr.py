"""A calibration sweep on the emulated board through the unchanged driver, and the CLI's spelling.

The sweep is the short shipped one (sweeps/quick.toml); the default sweep's figure is measured
once by hand (README, Stand firmware). The emulated board's time runs at ``time_scale`` times
the wall clock when the machine keeps up, slower when not: every decision of the sweep is on
the stand's clock, so the result does not depend on it.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from bench.connect import SimSerialStand, open_stand
from bench.sim.stand.avr import FIRMWARE_ENV, AvrStand, FirmwareBuild
from bench.trials.calibration.calibrate import calibrate_stand
from bench.trials.calibration.spec import load_sweep_spec

REPO = Path(__file__).resolve().parents[2]
QUICK = load_sweep_spec(REPO / "sweeps" / "quick.toml")
TRUE_GAMMA = 9.3  # not the paper's 8.9: the recovered value must come from the physics


def test_a_sweep_on_the_firmware_recovers_gamma(
    built_firmware: FirmwareBuild, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("BENCH_CALIBRATION_DIR", str(tmp_path / "store"))
    connection = f"sim://?firmware=avr&seed=2&gamma={TRUE_GAMMA}&time_scale=4"
    with open_stand(
        connection, limits=QUICK.limits, slew_us_per_s=QUICK.slew_us_per_s, watchdog_s=QUICK.watchdog_s
    ) as stand:
        assert isinstance(stand, SimSerialStand) and isinstance(stand.sim, AvrStand)
        assert stand.info.model == "TS-20N-M2560"  # the firmware answers, not the twin
        outcome = calibrate_stand(stand, QUICK, tmp_path / "out", source_path=connection)
    assert outcome.sweep is not None and outcome.sweep.complete and not outcome.rejected
    assert outcome.fit is not None
    gamma = outcome.fit.gamma_w_per_n1_5
    print(f"gamma {gamma:.4f} vs {TRUE_GAMMA} ({gamma / TRUE_GAMMA - 1:+.2%})")
    assert outcome.fit.gamma_w_per_n1_5 == pytest.approx(TRUE_GAMMA, rel=0.02)
    assert len(outcome.plateaus) == 9 and all(p.steady for p in outcome.plateaus)
    assert outcome.sweep.link_stats["drops"] == 0 and outcome.sweep.link_stats["corrupt"] == 0


def bench(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "bench.cli", *args], capture_output=True, text=True, timeout=60, env=env
    )


@pytest.mark.parametrize(
    "args",
    [
        ("calibrate", "--connect", "sim://?firmware=avr", "-o", "OUT"),
        ("stand", "sim", "--firmware"),
    ],
)
def test_no_build_is_one_line_saying_make_firmware_and_status_2(tmp_path: Path, args: tuple[str, ...]) -> None:
    env = {**os.environ, FIRMWARE_ENV: str(tmp_path / "nothing"), "BENCH_CALIBRATION_DIR": str(tmp_path)}
    done = bench(*(a.replace("OUT", str(tmp_path / "out")) for a in args), env=env)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "run `make firmware`" in lines[0], done.stderr


def test_an_unknown_firmware_is_refused() -> None:
    done = bench("stand", "identify", "--connect", "sim://?firmware=z80")
    assert done.returncode == 2 and "firmware=z80" in done.stderr and len(done.stderr.strip().splitlines()) == 1


def test_bench_stand_sim_firmware_serves_the_board(built_firmware: FirmwareBuild) -> None:
    import serial

    from bench.devices.stand import protocol as p

    proc = subprocess.Popen(
        [sys.executable, "-m", "bench.cli", "stand", "sim", "--firmware"], stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout is not None
        port = proc.stdout.readline().strip()
        with serial.Serial(port, p.BAUD, timeout=2.0) as ser:
            ser.write(p.encode_command("ID"))
            reply = p.parse_line(ser.readline().rstrip(b"\n"))
        assert isinstance(reply, p.Reply) and reply.fields[1] == "TS-20N-M2560"
    finally:
        proc.terminate()
        proc.wait(timeout=10)
