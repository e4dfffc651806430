"""RCbenchmark / Tyto CSV logs: every shipped style imports and fits; broken ones are clear errors.

The fixtures in stand_csv/ come from the simulated stand (gamma = 8.9, idle 3 W):
``python tests/trials/stand_csv/make_fixtures.py`` remakes them.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from bench.errors import CalibrationError
from bench.trials.calibration.calibrate import calibrate_csv
from bench.trials.calibration.csv_import import import_stand_csv

DATA = Path(__file__).parent / "stand_csv"


@pytest.fixture(autouse=True)
def store(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("BENCH_CALIBRATION_DIR", str(tmp_path / "store"))
    return tmp_path / "store"


@pytest.mark.parametrize(
    "name, kind, unit, computed, flipped",
    [
        ("rcb_steps_gf.csv", "per-step", "gf", False, False),
        ("rcb_steps_kgf.csv", "per-step", "kgf", True, False),
        ("tyto_continuous_n.csv", "continuous", "n", False, False),
        ("continuous_bom_us_gf.csv", "continuous", "gf", True, True),
    ],
)
def test_each_style_imports_and_fits(
    tmp_path: Path, store: Path, name: str, kind: str, unit: str, computed: bool, flipped: bool
) -> None:
    imported = import_stand_csv(DATA / name)
    assert (imported.kind, imported.thrust_unit, imported.power_computed, imported.thrust_flipped) == (
        kind,
        unit,
        computed,
        flipped,
    )
    assert len(imported.plateaus) == 9  # nine ESC levels, 1150..2000 us
    assert [round(p.throttle_us) for p in imported.plateaus][1:] == [1300 + 100 * k for k in range(8)]
    assert imported.plateaus[-1].thrust_n_mean == pytest.approx(20.0, rel=0.03)  # units converted to N
    outcome = calibrate_csv(DATA / name, tmp_path / "out", min_thrust_n=1.5)
    assert outcome.fit is not None
    assert outcome.fit.gamma_w_per_n1_5 == pytest.approx(8.9, rel=0.02)
    assert outcome.fit.n_points == 8  # 1150 us (~0.9 N) is below min_thrust_n
    assert outcome.fit.offset.c_w == pytest.approx(3.0, abs=1.5)  # the simulated idle draw
    assert outcome.record_path is not None and outcome.record_path.parent == store
    assert outcome.plot_path is not None and outcome.plot_path.read_bytes()[:4] == b"\x89PNG"


def test_continuous_plateaus_drop_the_settling_time() -> None:
    imported = import_stand_csv(DATA / "tyto_continuous_n.csv", settle_s=1.0)
    p = imported.plateaus[3]
    assert p.t_end_s - p.t_start_s == pytest.approx(1.0 - 0.01, abs=0.02)  # 2 s per level minus 1 s settle
    assert p.n_samples == pytest.approx(100, abs=2) and p.steady and p.thrust_n_std < 0.1


def test_broken_logs_are_calibration_errors(tmp_path: Path) -> None:
    cases = {
        "no_thrust.csv": ("Time (s),ESC signal (µs),Voltage (V),Current (A)\n1,1500,24,5\n", "no thrust column"),
        "no_power.csv": ("Time (s),Thrust (N),Voltage (V)\n1,5,24\n", "Electrical Power"),
        "empty.csv": ("Time (s),Thrust (N),Electrical Power (W)\n", "no data rows"),
        "text.csv": ("Thrust (N),Electrical Power (W)\nabc,def\n", "no row holds numbers"),
        "ramp.csv": (
            "Time (s),ESC signal (µs),Thrust (N),Electrical Power (W)\n"
            + "".join(f"{i * 0.01:.2f},{1100 + i},{i * 0.01:.3f},{i * 0.1:.2f}\n" for i in range(900)),
            "without any steady throttle level",
        ),
    }
    for name, (text, match) in cases.items():
        path = tmp_path / name
        path.write_text(text)
        with pytest.raises(CalibrationError, match=match):
            import_stand_csv(path)
    binary = tmp_path / "bin.csv"
    binary.write_bytes(b"\xff\xfe\x00\x81" * 10)
    with pytest.raises(CalibrationError, match="not a text CSV"):
        import_stand_csv(binary)
    with pytest.raises(CalibrationError, match="cannot read"):
        import_stand_csv(tmp_path / "missing.csv")


def test_per_step_rows_without_an_esc_column_still_fit(tmp_path: Path) -> None:
    path = tmp_path / "points.csv"
    rows = "".join(f"{f:.3f},{8.9 * f**1.5:.4f}\n" for f in (2.0, 4.0, 8.0, 12.0, 16.0))
    path.write_text("Thrust (N),Electrical Power (W),Notes\n" + rows)
    outcome = calibrate_csv(path, tmp_path / "out")
    assert outcome.fit is not None and outcome.fit.gamma_w_per_n1_5 == pytest.approx(8.9, rel=1e-4)
