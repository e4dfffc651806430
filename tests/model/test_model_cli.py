"""`bench morphology` and `bench paper-grid`: output, JSON keys, and one-line errors with exit status 2."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from bench.cli import app

ROOT = Path(__file__).resolve().parents[2]
FIGURE_KEYS = {"theta_deg", "thrust_n", "efficiency", "efficiency_rel", "controllability", "power_w", "flight_time_min"}
runner = CliRunner()


def _json(args: list[str]) -> dict:
    result = runner.invoke(app, ["morphology", *args, "--json"])
    assert result.exit_code == 0, result.output
    return json.loads(result.output)


def test_json_has_exactly_the_documented_keys():
    doc = _json(["--payload-mass", "1.0", "--payload-at", "0.15", "0.0"])
    assert set(doc) == FIGURE_KEYS | {"solve_time_s", "method", "equal_thrust_reachable", "x_config"}
    assert set(doc["x_config"]) == FIGURE_KEYS | {"feasible", "infeasible"}
    assert doc["x_config"]["feasible"] is True and doc["x_config"]["infeasible"] is None
    assert doc["method"] == "exact" and doc["equal_thrust_reachable"] is True
    assert doc["x_config"]["theta_deg"] == [45.0] * 4
    assert doc["efficiency_rel"] == pytest.approx(1.0)
    assert max(doc["thrust_n"]) - min(doc["thrust_n"]) < 1e-6
    # eta in N/W (eq 7): the thrust per watt of hover power
    assert doc["efficiency"] == pytest.approx(sum(doc["thrust_n"]) / doc["power_w"], rel=1e-9)
    assert doc["power_w"] < doc["x_config"]["power_w"]
    assert doc["flight_time_min"] > doc["x_config"]["flight_time_min"]


def test_negative_payload_position_and_paper_method():
    doc = _json(["--payload-mass", "0.5", "--payload-at", "-0.1", "0.05", "--method", "paper"])
    assert doc["method"] == "paper"
    assert all(0.0 <= t <= 90.0 for t in doc["theta_deg"])


def test_given_theta_is_evaluated_not_solved():
    doc = _json(["--payload-mass", "1", "--payload-at", "0.1", "0", "--theta-deg", "20", "30", "60", "70"])
    assert doc["method"] == "given"
    assert doc["theta_deg"] == [20.0, 30.0, 60.0, 70.0]
    assert doc["efficiency_rel"] < 1.0


def test_theta_deg_is_the_papers_eq_1():
    """The issue's morphology, given in the paper's angles, is feasible and 0.18 m from its neighbour."""
    doc = _json(["--payload-mass", "1", "--payload-at", "0.1", "0.1", "--theta-deg", "63.657", "0", "68.832", "90"])
    assert doc["power_w"] == pytest.approx(710.780, abs=1e-3)
    assert doc["controllability"] == pytest.approx(17.12, abs=0.01)


def test_no_spacing_can_only_help():
    with_sp = _json(["--payload-mass", "1", "--payload-at", "0.15", "0"])
    without = _json(["--payload-mass", "1", "--payload-at", "0.15", "0", "--no-spacing"])
    assert without["controllability"] >= with_sp["controllability"] * (1 - 1e-9)


def test_table_output_names_the_figures():
    result = runner.invoke(app, ["morphology", "--payload-mass", "1", "--payload-at", "0.05", "0.05"])
    assert result.exit_code == 0, result.output
    for word in (
        "theta (deg)",
        "thrust (N)",
        "efficiency eta (N/W)",
        "controllability",
        "hover power",
        "flight time",
        "solve time",
        "X configuration",
        "mirror twin",
    ):
        assert word in result.output


def test_demo_covers_the_paper_grid():
    result = runner.invoke(app, ["paper-grid", "--payload-mass", "0.8"])
    assert result.exit_code == 0, result.output
    rows = [ln for ln in result.output.splitlines() if ln.strip().startswith(("+x", "+y", "diag"))]
    assert len(rows) == 15
    saved = [float(r.split()[6]) for r in rows]
    assert all(s >= -1e-9 for s in saved) and max(saved) > 1.0
    assert not any(math.isnan(s) for s in saved)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--payload-mass", "-1", "--payload-at", "0.1", "0"], "--payload-mass: must be >= 0 kg"),
        (["--payload-mass", "nan"], "--payload-mass: must be a finite number"),
        (["--payload-mass", "3.5"], "--payload-mass: must be <= 3 kg"),  # bench.bounds.FLIGHT_PAYLOAD
        (["--payload-mass", "1", "--payload-at", "0.8", "0"], "--payload-at[0]: must be <= 0.3 m"),
        (["--payload-mass", "1", "--theta-deg", "45", "45", "45", "95"], "outside the travel"),
        (["--payload-mass", "3", "--payload-at", "0.3", "0"], "every morphology"),
    ],
)
def test_bad_input_is_one_line_and_exit_status_2(args, needle):
    proc = subprocess.run(
        [sys.executable, "-m", "bench.cli", "morphology", *args], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0], proc.stderr
