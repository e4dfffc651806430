"""`bench calibrate` and `bench stand ...`: JSON output, exit statuses, one-line errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from bench.commands import stand_cmds
from bench.errors import BadConnectionString, CalibrationError, SpecError, UserError

REPO = Path(__file__).resolve().parents[2]
QUICK = str(REPO / "sweeps" / "quick.toml")
CSV = str(Path(__file__).parent / "stand_csv" / "tyto_continuous_n.csv")
app = typer.Typer()
stand_cmds.register(app)
runner = CliRunner()


@pytest.fixture(autouse=True)
def store(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("BENCH_CALIBRATION_DIR", str(tmp_path / "store"))
    return tmp_path / "store"


def test_calibrate_on_the_sim_then_replay_prints_the_same_json(tmp_path: Path, store: Path) -> None:
    live = runner.invoke(
        app,
        [
            "calibrate",
            "-c",
            "sim://?seed=31&gamma=9.0&time_scale=20",
            "--spec",
            QUICK,
            "-o",
            str(tmp_path / "live"),
            "--json",
        ],
    )
    assert live.exit_code == 0, live.output
    got = json.loads(live.output)
    assert got["gamma"] == pytest.approx(9.0, rel=0.02) and got["n_points"] == 8
    assert len(got["gamma_ci95"]) == 2 and got["gamma_ci95"][0] < got["gamma"] < got["gamma_ci95"][1]
    assert set(got["exponent_fit"]) >= {"a", "b"} and set(got["offset_fit"]) >= {"c", "gamma"}
    assert 0.999 < got["r2"] <= 1.0 and got["complete"] is True
    assert not (store / "current.toml").exists()  # a sim run is not made current by default
    replay = runner.invoke(
        app,
        [
            "calibrate",
            "--backend",
            "replay",
            "--recording",
            got["recording"],
            "--spec",
            QUICK,
            "-o",
            str(tmp_path / "replay"),
            "--json",
        ],
    )
    assert replay.exit_code == 0, replay.output
    again = json.loads(replay.output)
    assert again["gamma"] == pytest.approx(got["gamma"], abs=1e-9) and "divergences" not in again


def test_calibrate_from_csv_activates_its_record(tmp_path: Path, store: Path) -> None:
    result = runner.invoke(app, ["calibrate", "--from-csv", CSV, "-o", str(tmp_path), "--json"])
    assert result.exit_code == 0, result.output
    got = json.loads(result.output)
    assert got["gamma"] == pytest.approx(8.9, rel=0.02)
    assert (store / "current.toml").read_text().count(Path(got["record"]).name) == 1
    listing = runner.invoke(app, ["stand", "calibrations"], env={"COLUMNS": "200"})
    assert listing.exit_code == 0 and "*" in listing.output and "csv" in listing.output


def test_human_output_and_stand_helpers(tmp_path: Path) -> None:
    result = runner.invoke(app, ["calibrate", "--from-csv", CSV, "-o", str(tmp_path)], env={"COLUMNS": "150"})
    assert result.exit_code == 0 and "gamma (eq 3)" in result.output and "free exponent" in result.output
    ident = runner.invoke(app, ["stand", "identify", "-c", "sim://?seed=32"])
    assert ident.exit_code == 0 and "BenchSim/TS-20N#SIM-32" in ident.output
    tare = runner.invoke(app, ["stand", "tare", "-c", "sim://?seed=33"])
    assert tare.exit_code == 0 and "thrust offset 0.3" in tare.output
    mon = runner.invoke(app, ["stand", "monitor", "-c", "sim://?seed=34&time_scale=5", "--seconds", "1"])
    assert mon.exit_code == 0 and "drops 0" in mon.output and "Hz" in mon.output


@pytest.mark.parametrize(
    "args, error, needle",
    [
        (["calibrate", "--spec", "/nonexistent.toml"], SpecError, "cannot read"),
        (["calibrate", "--from-csv", "/nonexistent.csv"], CalibrationError, "cannot read"),
        (["calibrate", "--from-csv", CSV, "-c", "sim://"], UserError, "takes no --connect"),
        (["calibrate", "--backend", "replay"], UserError, "needs --recording"),
        (["calibrate", "-c", "sim://?warp=9", "--spec", QUICK], BadConnectionString, "unknown option"),
        (["calibrate", "--min-thrust", "-1"], UserError, "--min-thrust"),
        (["stand", "use", "nothing-like-it"], CalibrationError, "no calibration store at"),  # no store yet
        (["stand", "estop", "-c", "sim://"], BadConnectionString, "sim:// is not accepted here"),
    ],
)
def test_user_errors(args: list[str], error: type[Exception], needle: str) -> None:
    result = runner.invoke(app, args)
    assert isinstance(result.exception, error), result.output
    assert needle in str(result.exception)


def run_cli(*args: str, env_dir: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "BENCH_CALIBRATION_DIR": str(env_dir)}
    return subprocess.run(
        [sys.executable, "-m", "bench.cli", *args],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        cwd=env_dir.parent,
    )


def test_the_real_cli_exit_statuses(tmp_path: Path) -> None:
    bad = run_cli("calibrate", "--spec", str(tmp_path / "nope.toml"), env_dir=tmp_path / "store")
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1, bad.stderr
    assert bad.stderr.startswith("error: ") and "cannot read sweep spec" in bad.stderr
    trip = run_cli(
        "calibrate",
        "-c",
        "sim://?seed=35&time_scale=10&fault=overcurrent&fault_at_throttle_us=1650&fault_magnitude=37",
        "--spec",
        QUICK,
        "-o",
        str(tmp_path / "trip"),
        env_dir=tmp_path / "store",
    )
    assert trip.returncode == 3, trip.stderr
    last = trip.stderr.strip().splitlines()[-1]
    assert "safety trip (current_a_max)" in last and "kept 5 plateaus" in last and "Traceback" not in trip.stderr


def test_a_replay_takes_the_recorded_spec_and_refuses_a_different_one(tmp_path: Path) -> None:
    recording = str(REPO / "recordings" / "stand_sweep.mcap")  # recorded with sweeps/quick.toml
    refused = runner.invoke(
        app, ["calibrate", "--recording", recording, "--spec", str(REPO / "sweeps" / "default.toml")]
    )
    assert isinstance(refused.exception, SpecError), refused.output
    assert "differs from the sweep spec recorded" in str(refused.exception) and "'quick'" in str(refused.exception)
    replayed = runner.invoke(app, ["calibrate", "--recording", recording, "-o", str(tmp_path), "--json"])
    assert replayed.exit_code == 0, replayed.output
    doc = json.loads(replayed.output)
    assert "divergences" not in doc and doc["status"] == "accepted"
    assert tomllib.loads(Path(doc["record"]).read_text())["spec"]["name"] == "quick"


def test_tare_refuses_a_recording_and_its_help_does_not_offer_one() -> None:
    result = runner.invoke(app, ["stand", "tare", "-c", f"replay://{REPO}/recordings/stand_sweep.mcap"])
    assert isinstance(result.exception, BadConnectionString) and "replay:// is not accepted" in str(result.exception)
    assert "replay://" not in runner.invoke(app, ["stand", "tare", "--help"], env={"COLUMNS": "200"}).output
    assert "replay://" in runner.invoke(app, ["stand", "identify", "--help"], env={"COLUMNS": "200"}).output


def test_estop_says_whether_the_stand_confirmed() -> None:
    from bench.sim.stand.server import start_sim_stand

    with start_sim_stand(seed=36) as sim:
        done = runner.invoke(app, ["stand", "estop", "-c", sim.port_path])
        assert done.exit_code == 0 and "confirmed by the stand" in done.output
        assert sim.fw.estop  # it did latch
    master, slave = os.openpty()  # a port nobody answers on
    try:
        silent = runner.invoke(app, ["stand", "estop", "-c", os.ttyname(slave)])
    finally:
        os.close(master)
        os.close(slave)
    assert isinstance(silent.exception, UserError) and "not confirmed" in str(silent.exception)
