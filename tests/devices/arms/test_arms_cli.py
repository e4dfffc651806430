"""`bench arms ...` on a simulated bus; user errors are one line and exit status 2."""

from __future__ import annotations

import subprocess
import sys

import typer
from typer.testing import CliRunner

from bench.commands import arms_cmds
from bench.errors import UserError

app = typer.Typer()
arms_cmds.register(app)
runner = CliRunner()


def test_scan_and_status_on_the_simulated_bus() -> None:
    result = runner.invoke(app, ["arms", "scan", "--connect", "sim://?baud=1000000"])
    assert result.exit_code == 0, result.output
    assert result.output.count("XM430-W350") == 4
    result = runner.invoke(app, ["arms", "status"], env={"BENCH_ARMS": "sim://?baud=1000000", "COLUMNS": "100"})
    assert result.exit_code == 0, result.output
    assert "45.0" in result.output


def test_move_reports_the_clamp() -> None:
    result = runner.invoke(
        app,
        ["arms", "move", "10", "20", "120", "45", "--torque-on", "-c", "sim://?baud=1000000"],
        env={"COLUMNS": "100"},
    )
    assert result.exit_code == 0, result.output
    assert "arm 3: 120.00 deg is outside the travel, clamped to 90.00 deg" in result.output
    assert "arm 1:" not in result.output


def test_user_error_through_the_real_cli_is_one_line_with_status_2() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "bench.cli", "arms", "move", "1", "2", "3", "nan"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2, done.stderr
    assert "not finite" in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr


def test_device_problems_are_user_errors() -> None:
    for args, needle in (
        (["status", "-c", "serial:///dev/does-not-exist"], "cannot open"),
        (["reboot", "9"], "no servo 9"),
        (["move", "1", "2"], "need four angles"),
    ):
        result = runner.invoke(app, ["arms", *args])
        assert isinstance(result.exception, UserError), result.output
        assert needle in str(result.exception)


def test_commands_that_drive_the_arms_refuse_a_recording_and_do_not_offer_it() -> None:
    for args in (["move", "10", "20", "30", "40"], ["torque", "on"], ["reboot", "1"], ["scan"]):
        result = runner.invoke(app, ["arms", *args, "-c", "replay://recordings/hover.mcap"])
        assert isinstance(result.exception, UserError) and "replay:// is not accepted" in str(result.exception)
        shown = runner.invoke(app, ["arms", args[0], "--help"], env={"COLUMNS": "200"})
        assert "replay://" not in shown.output and "sim://" in shown.output
    assert "replay://" in runner.invoke(app, ["arms", "status", "--help"], env={"COLUMNS": "200"}).output


def test_scan_checks_the_sim_options_as_status_does() -> None:
    for command in ("scan", "status"):
        result = runner.invoke(app, ["arms", command, "-c", "sim://?bogus=1"])
        assert isinstance(result.exception, UserError) and "unknown option bogus" in str(result.exception)
