"""The calibration store: records round-trip through TOML; current.toml picks the gamma the model uses."""

from __future__ import annotations

import math
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from bench.errors import CalibrationError
from bench.model.rotor import power_w
from bench.trials.calibration import store
from bench.trials.calibration.store import CalibrationRecord

RECORD = CalibrationRecord(
    name="20260101T000000Z-SIM-1",
    gamma_w_per_n1_5=9.31,
    gamma_ci95=(9.2, 9.4),
    gamma_se=0.05,
    r2=0.9999,
    n_points=8,
    created_utc="2026-01-01T00:00:00Z",
    source="sweep",
    source_path="sim://?seed=1",
    stand_id="BenchSim/TS-20N#SIM-1",
    recording="out/x.mcap",
    notes='a "quoted" note\nover two lines',
    fit={
        "gamma": 9.31,
        "exponent_fit": {"a": 9.5, "b": 1.49},
        "offset_fit": {"c": 2.9, "gamma": 9.29},
        "b_ci95": [1.48, 1.50],
    },
    points={"thrust_n": [2.0, 5.0, 20.0], "power_w": [28.0, 106.0, 835.0]},
    spec={"name": "quick", "limits": {"current_a_max": 45.0}, "ramp": None, "retare_between_steps": True},
)


@pytest.fixture(autouse=True)
def folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv(store.CALIBRATION_DIR_ENV, str(tmp_path / "cal"))
    return tmp_path / "cal"


def test_records_round_trip_and_never_overwrite(folder: Path) -> None:
    path = store.save_record(RECORD)
    assert path == folder / f"{RECORD.name}.toml"
    assert store.load_record(path) == replace(RECORD, spec={k: v for k, v in RECORD.spec.items() if v is not None})
    second = store.save_record(RECORD)
    assert second.name == f"{RECORD.name}-2.toml" and store.load_record(second).name == second.stem
    assert {p.name for p, _ in store.list_records()} == {path.name, second.name}
    assert store.active_gamma() is None  # saved, not made current


def test_the_active_calibration_reaches_the_model(folder: Path) -> None:
    assert store.load_vehicle_calibrated().rotor.gamma_w_per_n1_5 == 8.9  # no current.toml: the paper's value
    store.save_record(RECORD, activate=True)
    assert store.active_gamma() == 9.31
    spec = store.load_vehicle_calibrated()
    assert spec.rotor.gamma_w_per_n1_5 == 9.31
    f = np.array([5.0])
    assert power_w(f, spec.rotor.gamma_w_per_n1_5)[0] == pytest.approx(9.31 * 5.0**1.5)  # eq (3) with it
    other = store.save_record(replace(RECORD, name="other", gamma_w_per_n1_5=8.5))
    store.set_current(other.stem)
    assert store.active_gamma() == 8.5


def test_repository_store_defaults_to_the_paper(monkeypatch: pytest.MonkeyPatch) -> None:
    checkout = Path(__file__).resolve().parents[2]
    monkeypatch.delenv(store.CALIBRATION_DIR_ENV)
    monkeypatch.delenv("BENCH_PROJECT", raising=False)
    monkeypatch.chdir(checkout)  # the checkout is a project folder: its store is the committed one
    assert store.calibration_dir() == checkout / "calibrations" / "rotor"
    current = store.current_record()
    assert current is not None and current[0].name == "paper-eq23.toml"
    assert store.active_gamma() == 8.9


def test_bad_records_and_pointers_are_calibration_errors(folder: Path) -> None:
    folder.mkdir(parents=True)
    bad = folder / "bad.toml"
    bad.write_text("gamma_w_per_n1_5 = -3\n")
    with pytest.raises(CalibrationError, match="gamma_w_per_n1_5") as err:
        store.load_record(bad)
    assert err.value.field == "gamma_w_per_n1_5"
    with pytest.raises(CalibrationError):
        store.set_current("missing")
    (folder / "current.toml").write_text('record = "gone.toml"\n')
    with pytest.raises(CalibrationError, match=r"gone\.toml"):
        store.active_gamma()
    (folder / "current.toml").write_text("record = 3\n")
    with pytest.raises(CalibrationError, match="record"):
        store.active_gamma()


def test_dump_toml_writes_what_tomllib_reads() -> None:
    doc = {
        "a": 1,
        "b": math.nan,
        "c": [1.5, -math.inf],
        "s": 'x\\y "z" é',
        "t": True,
        "none": None,
        "nested": {"deep": {"v": 2}, "w": "x"},
        "empty": {},
        "key with space": 1,
    }
    back = tomllib.loads(store.dump_toml(doc, "header\nline 2"))
    assert back["a"] == 1 and math.isnan(back["b"]) and back["c"][1] == -math.inf and back["s"] == doc["s"]
    assert back["nested"] == {"deep": {"v": 2}, "w": "x"} and "none" not in back and back["key with space"] == 1


def test_the_store_lists_newest_first_and_marks_the_current_record(folder: Path) -> None:
    assert store.store_entries() == []
    older = store.save_record(RECORD)
    newer = store.save_record(replace(RECORD, name="20260202T000000Z-SIM-1", created_utc="2026-02-02T00:00:00Z"))
    rejected = store.save_record(
        replace(RECORD, name="20260303T000000Z-SIM-1", created_utc="2026-03-03T00:00:00Z", status="rejected")
    )
    entries = store.store_entries()
    assert [e.name for e in entries] == [rejected.stem, newer.stem, older.stem]
    assert not any(e.current for e in entries)
    made = store.make_current(older.stem)
    assert made is not None and made.current and made.name == older.stem and made.record.gamma_w_per_n1_5 == 9.31
    assert [e.current for e in store.store_entries()] == [False, False, True]
    assert store.make_current(f"{newer.stem}.toml") is not None  # the file name works too
    assert [e.name for e in store.store_entries() if e.current] == [newer.stem]
    with pytest.raises(CalibrationError, match="rejected"):
        store.make_current(rejected.stem)
    assert [e.name for e in store.store_entries() if e.current] == [newer.stem]  # unchanged


def test_a_record_the_store_lacks_is_none_not_an_error(folder: Path) -> None:
    store.save_record(RECORD)
    assert store.find_record("nosuch") is None and store.make_current("nosuch") is None
    assert store.find_record("../cal/" + RECORD.name) == folder / f"{RECORD.name}.toml"  # only the name counts
    assert store.find_record(RECORD.name) == folder / f"{RECORD.name}.toml"
    assert not (folder / store.CURRENT).exists()
