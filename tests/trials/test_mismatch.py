"""The mismatch sweep: the hover flown on plants unlike the model, and what the mismatch costs."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from bench.errors import UserError
from bench.trials.sweep.mismatch import mismatch_sweep, mismatch_table

BENCH = [sys.executable, "-m", "bench.cli"]


def test_a_short_sweep_on_two_plants() -> None:
    rows = mismatch_sweep(["paper", "plant_arms_heavy"], [(0.0, 0.15)])
    assert [(r.plant_file, r.outcome) for r in rows] == [("paper.toml", "ok"), ("plant_arms_heavy.toml", "ok")]
    paper, heavy = rows
    for r in rows:
        assert r.hold_power_w is not None and r.power_lost_pct is not None
        assert r.optimum_power_w > 0 and math.isfinite(r.hold_power_w)
        assert r.power_lost_pct == pytest.approx(100 * (r.hold_power_w - r.optimum_power_w) / r.optimum_power_w)
    # the companion's model is 2.0 kg of the paper's split; the plant's truth differs, and so does its estimate
    assert heavy.mass_error_pct is not None and heavy.cog_error_mm is not None
    assert heavy.mass_error_pct != 0.0 and heavy.cog_error_mm > 0.0
    # the thrusts weigh the plant's 0.138 kg of extra arm mass; the model puts it on the payload (the
    # same seed's estimator bias is in both runs and cancels)
    assert heavy.payload_mass_error_pct is not None and paper.payload_mass_error_pct is not None
    assert heavy.payload_mass_error_pct - paper.payload_mass_error_pct == pytest.approx(13.8, abs=1.0)
    assert abs(paper.payload_mass_error_pct) < 1.0
    # 0.138 kg more to carry: the plant's true optimum costs more than the paper's
    assert heavy.optimum_power_w > paper.optimum_power_w
    table = mismatch_table(rows)
    assert table.count("\n") == 3 and "plant_arms_heavy.toml" in table


def test_a_bad_plant_is_refused_before_anything_flies(tmp_path: Path) -> None:
    with pytest.raises(UserError, match="no_such_plant"):
        mismatch_sweep(["paper", "no_such_plant"])


def test_the_command_refuses_a_bad_plant_in_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('base = "paper.toml"\n[rotor]\npower_exponent = 9\n')
    run = subprocess.run([*BENCH, "mismatch", "--plants", str(bad)], capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
    assert run.stderr.count("\n") == 1 and "rotor.power_exponent" in run.stderr, run.stderr


def test_the_command_writes_json_and_markdown(tmp_path: Path) -> None:
    out = tmp_path / "out"
    run = subprocess.run(
        [*BENCH, "mismatch", "--plants", "plant_gamma_high", "--json", "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr
    rows = json.loads(run.stdout)
    assert [r["plant_file"] for r in rows] == ["plant_gamma_high.toml"] * 2
    assert json.loads((out / "mismatch.json").read_text()) == rows
    assert "| plant_gamma_high.toml | (0, 0.15) |" in (out / "mismatch.md").read_text()
