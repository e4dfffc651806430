"""The quality gates a calibration must pass before it may become current (issue 16, item 1).

The expectations come from outside the code under test: the sample logs were made by the
simulated stand with gamma = 8.9 W/N^1.5 and an idle draw of 3 W (stand_csv/make_fixtures.py),
and momentum theory's ideal gamma of the paper's 7-inch prop is 1/sqrt(2 rho pi r^2).
"""

from __future__ import annotations

import dataclasses
import math
import shutil
import tomllib
import warnings
from pathlib import Path

import pytest
from typer.testing import CliRunner

from bench.commands import stand_cmds
from bench.errors import CalibrationError
from bench.trials.calibration import store
from bench.trials.calibration.calibrate import calibrate_csv
from bench.trials.calibration.csv_import import import_stand_csv
from bench.trials.calibration.fit import fit_power_law
from bench.trials.calibration.quality import QualityGates, find_outliers, judge, plausible_gamma_range

HERE = Path(__file__).parent / "stand_csv"
REPO_STORE = Path(__file__).resolve().parents[2] / "calibrations" / "rotor"
TRUE_GAMMA = 8.9  # what make_fixtures.py simulated
GATES = QualityGates.for_vehicle()


@pytest.fixture(autouse=True)
def folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A copy of the repository's store (the paper's record current)."""
    shutil.copytree(REPO_STORE, tmp_path / "store")
    monkeypatch.setenv(store.CALIBRATION_DIR_ENV, str(tmp_path / "store"))
    return tmp_path / "store"


def steps_with(row: int, column: int, cell: str, tmp_path: Path) -> Path:
    """The RCbenchmark step log with one cell replaced (row 1 is the first data row)."""
    lines = (HERE / "rcb_steps_gf.csv").read_text(encoding="utf-8").splitlines()
    cells = lines[row].split(",")
    cells[column] = cell
    lines[row] = ",".join(cells)
    path = tmp_path / f"typo_{row}_{column}.csv"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


THRUST, POWER = 5, 9  # columns of rcb_steps_gf.csv


def test_the_plausible_range_is_the_ideal_rotor_to_ten_times_it() -> None:
    ideal = 1.0 / math.sqrt(2.0 * 1.225 * math.pi * 0.0889**2)  # the paper's 7-inch prop at sea level
    assert plausible_gamma_range() == pytest.approx((ideal, 10.0 * ideal))
    assert 4.0 < ideal < 4.1 and ideal < TRUE_GAMMA < 10 * ideal


@pytest.mark.parametrize("name", sorted(p.name for p in HERE.glob("*.csv")))
def test_the_sample_logs_pass_every_gate(name: str, tmp_path: Path) -> None:
    outcome = calibrate_csv(HERE / name, tmp_path)
    assert outcome.rejected_because == [] and outcome.outliers == []
    assert outcome.fit is not None and outcome.fit.gamma_w_per_n1_5 == pytest.approx(TRUE_GAMMA, rel=0.01)
    assert outcome.record is not None and outcome.record.accepted


def test_a_mistyped_thrust_cell_is_rejected_kept_and_never_current(folder: Path, tmp_path: Path) -> None:
    before = (folder / "current.toml").read_bytes()
    outcome = calibrate_csv(steps_with(5, THRUST, "5e5", tmp_path), tmp_path / "out", activate=True)
    reasons = "; ".join(outcome.rejected_because)
    assert outcome.rejected and "R^2" in reasons and "gamma" in reasons and "outside the plausible" in reasons
    assert [o.plateau.throttle_us for o in outcome.outliers] == [1600.0]  # the row with the typo, named
    assert "plateau 4 (1600 us" in reasons and "--drop-outliers" in reasons
    assert (folder / "current.toml").read_bytes() == before  # the paper's gamma stays in use
    assert outcome.record_path is not None
    doc = tomllib.loads(outcome.record_path.read_text())
    assert doc["status"] == "rejected" and doc["rejected_because"] == outcome.rejected_because
    with pytest.raises(CalibrationError, match="rejected"):
        store.set_current(outcome.record_path.name)
    assert store.active_gamma() == 8.9


def test_drop_outliers_leaves_the_typo_out_and_the_fit_passes(folder: Path, tmp_path: Path) -> None:
    outcome = calibrate_csv(steps_with(5, THRUST, "5e5", tmp_path), tmp_path / "out", drop_outliers=True, activate=True)
    assert not outcome.rejected and outcome.outliers_dropped
    assert outcome.fit is not None and outcome.fit.n_points == 7  # 9 rows: one below 1.5 N, one dropped
    assert outcome.fit.gamma_w_per_n1_5 == pytest.approx(TRUE_GAMMA, rel=0.01)
    assert outcome.record is not None and outcome.record.outliers and outcome.record.outliers_dropped
    assert store.active_gamma() == pytest.approx(outcome.fit.gamma_w_per_n1_5)


def test_a_cell_of_1e308_is_rejected_without_a_warning(tmp_path: Path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow warning, no LAPACK complaint
        outcome = calibrate_csv(steps_with(5, THRUST, "1e308", tmp_path), tmp_path / "out")
    assert outcome.rejected and [o.plateau.throttle_us for o in outcome.outliers] == [1600.0]


def test_two_bad_points_are_both_found(tmp_path: Path) -> None:
    """A power typo (x10) and a thrust typo (x3): the second does not hide behind the first."""
    plateaus = [p for p in import_stand_csv(HERE / "rcb_steps_gf.csv").plateaus if p.thrust_n_mean >= 1.5]
    plateaus[3] = dataclasses.replace(plateaus[3], electrical_power_w_mean=plateaus[3].electrical_power_w_mean * 10)
    plateaus[5] = dataclasses.replace(plateaus[5], thrust_n_mean=plateaus[5].thrust_n_mean * 3)
    found = {o.plateau.throttle_us for o in find_outliers(plateaus, GATES)}
    assert found == {plateaus[3].throttle_us, plateaus[5].throttle_us}


def test_a_power_20_percent_off_is_an_outlier_and_the_idle_draw_is_not(tmp_path: Path) -> None:
    plateaus = [p for p in import_stand_csv(HERE / "rcb_steps_gf.csv").plateaus if p.thrust_n_mean >= 1.5]
    assert find_outliers(plateaus, GATES) == []  # its 3 W idle draw bends the low end: the offset fit absorbs it
    off = list(plateaus)
    off[2] = dataclasses.replace(off[2], electrical_power_w_mean=off[2].electrical_power_w_mean * 1.2)
    assert [o.plateau.throttle_us for o in find_outliers(off, GATES)] == [off[2].throttle_us]


def test_too_few_plateaus_an_implausible_gamma_and_a_poor_fit_each_fail() -> None:
    f = [2.0, 4.0, 6.0, 8.0]
    fit = fit_power_law(f, [TRUE_GAMMA * x**1.5 for x in f])
    assert judge(fit, GATES, []) == ["only 4 plateaus in the fit (at least 5)"]
    f = [2.0, 4.0, 6.0, 8.0, 10.0, 12.0]
    low = fit_power_law(f, [2.0 * x**1.5 for x in f])  # better than an ideal rotor: impossible
    assert len(judge(low, GATES, [])) == 1 and "outside the plausible" in judge(low, GATES, [])[0]
    scattered = fit_power_law(f, [TRUE_GAMMA * x**1.5 * (1.3 if i % 2 else 0.7) for i, x in enumerate(f)])
    reasons = judge(scattered, GATES, [])
    assert any(r.startswith("R^2") for r in reasons) and any(r.startswith("RMS residual") for r in reasons)


def test_the_cli_says_why_exits_2_and_lists_the_record_as_rejected(folder: Path, tmp_path: Path) -> None:
    app = stand_cmds.typer.Typer()
    stand_cmds.register(app)
    runner = CliRunner()
    typo = steps_with(5, THRUST, "5e5", tmp_path)
    result = runner.invoke(app, ["calibrate", "--from-csv", str(typo), "-o", str(tmp_path / "o"), "--json"])
    assert result.exit_code == 1 and isinstance(result.exception, CalibrationError)  # bench.cli.main: status 2
    assert "fit rejected, not made current" in str(result.exception)
    listing = runner.invoke(app, ["stand", "calibrations"], env={"COLUMNS": "200"})
    assert listing.exit_code == 0 and "rejected" in listing.output and "accepted" in listing.output


def test_a_hand_edited_record_with_an_implausible_gamma_cannot_be_current(folder: Path) -> None:
    record = (folder / "paper-eq23.toml").read_text().replace("gamma_w_per_n1_5 = 8.9", "gamma_w_per_n1_5 = 0.0003")
    (folder / "edited.toml").write_text(record)
    with pytest.raises(CalibrationError, match="gamma_w_per_n1_5"):
        store.set_current("edited")
