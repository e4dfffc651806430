"""bench sweep on a tiny grid: the runs, the table, the figures, a rerun that flies nothing, Ray = local.

The grid: 1 kg at the centre and at 15 cm on +y, the fixed X and the morphing vehicle, one seed,
20 s flights held over the last 6 s. Expectations come from the statics of the X configuration
written out here (not from the code under test) and from the formula t_morph / t_X = 1 + 3/4
(r_c / R)^2 of docs/results.md.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from bench.errors import UserError
from bench.trials.sweep.grid import parse_grid
from bench.trials.sweep.runner import run_sweep
from bench.trials.sweep.table import COLUMNS, read_csv
from bench.vehicles import load_vehicle

SPEC = load_vehicle()
TINY = {
    "name": "tiny",
    "payload": {"distances_m": [0.0, 0.15], "directions": ["+y"]},
    "runs": {"variants": ["fixed", "morphing"], "solvers": ["exact"], "gains": ["bench"], "seeds": [3]},
    "flight": {"hover_s": 14.0, "hold_s": 6.0},
    "grasp": {"enabled": False},
}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[str]]:
    out = tmp_path_factory.mktemp("sweep")
    lines: list[str] = []
    report = run_sweep(parse_grid(TINY), out, workers=2, progress=lines.append)
    assert (report.total, report.flown, report.reused, report.crashed) == (4, 4, 0, 0)
    return out, lines


def _rows(out: Path) -> dict[tuple[str, float], dict]:
    return {(r["variant"], r["distance_m"]): r for r in read_csv(out / "results.csv")}


def test_every_run_has_a_record_a_row_and_the_figures(tiny: tuple[Path, list[str]]) -> None:
    out, lines = tiny
    records = sorted(p.name for p in (out / "runs").glob("*.json"))
    assert records == [
        "fixed__x+0000_y+0000__seed3.json",
        "fixed__x+0000_y+0150__seed3.json",
        "morphing__x+0000_y+0000__seed3.json",
        "morphing__x+0000_y+0150__seed3.json",
    ]
    rows = read_csv(out / "results.csv")
    assert len(rows) == 4 and list(rows[0]) == list(COLUMNS)
    # the hover trial: the take-off, 14 s at the hover point, the landing
    assert all(r["outcome"] == "ok" and 14.0 + 2.0 < r["sim_time_s"] < 14.0 + 20.0 for r in rows)
    # 6 s of hold at the monitor's 20 Hz
    records = [json.loads(p.read_text()) for p in (out / "runs").glob("*.json")]
    assert all(r["hold"]["samples"] == 120 for r in records)
    # each record has its take-off and morph; the morph (the morphing vehicle's, ~11 s) ends before this hold
    for r in records:
        assert r["phases"]["takeoff"]["tilt_max_deg"] > 0 and r["crash_phase"] is None
        assert (r["phases"]["morph"] is None) == (r["key"]["variant"] == "fixed")
        assert r["phases"]["hold"]["after_morph"] is False
    assert sorted(p.name for p in (out / "figures").glob("*.png")) == [
        "flight_time.png",
        "position_error.png",
        "thrust_per_rotor.png",
    ]
    assert all((out / "figures" / n).stat().st_size > 10_000 for n in ("flight_time.png", "thrust_per_rotor.png"))
    # progress on stderr: n/N and an ETA per run
    assert lines[0].startswith("sweep tiny: 4 runs, 0 already done, 4 to fly")
    assert [line.split("]")[0] for line in lines[1:]] == [f"[{n}/4" for n in range(1, 5)]
    assert all("ETA" in line for line in lines[1:])


def test_the_fixed_x_carries_the_offset_payload_on_the_thrusts_statics_give(tiny: tuple[Path, list[str]]) -> None:
    """Moments about the body x axis at X: 2 f_+ a - 2 f_- a = W r_c, f_+ + f_- = W / 2 (a = the rotors' |y|)."""
    row = _rows(tiny[0])[("fixed", 0.15)]
    a = SPEC.body.width_m / 2 + SPEC.arm.length_m * math.sin(math.radians(45))
    m = SPEC.total_mass_kg + 1.0
    weight = m * SPEC.gravity_m_s2
    r_c = 1.0 * 0.15 / m  # arms at X: the bare vehicle's CoG is at the centre
    f_plus = weight / 4 * (1 + r_c / a)  # rotors 1 and 2, on +y (FRD: y to the right)
    f_minus = weight / 4 * (1 - r_c / a)
    assert [row[f"thrust_{i}_n"] for i in range(1, 5)] == pytest.approx([f_plus, f_plus, f_minus, f_minus], rel=0.02)
    assert row["theta_1_deg"] == pytest.approx(45.0)


def test_the_morphing_vehicle_equalises_the_thrusts_and_flies_longer_by_the_formula(
    tiny: tuple[Path, list[str]],
) -> None:
    rows = _rows(tiny[0])
    morph, fixed = rows[("morphing", 0.15)], rows[("fixed", 0.15)]
    assert morph["thrust_spread"] < 1.05 < 1.9 < fixed["thrust_spread"]
    assert morph["arm_moves"] >= 1 and abs(morph["theta_1_deg"] - 45.0) > 20.0
    assert abs(morph["mass_error_rel"]) < 0.01 and morph["cog_error_m"] < 0.003
    # t_morph / t_X = 1 + 3/4 (r_c / R)^2 on the rotor power; the avionics' 12 W dilute it a little
    half = SPEC.body.width_m / 2 + SPEC.arm.length_m * math.cos(math.radians(45))  # rotor 1 at (half, half)
    radius = math.hypot(half, half)
    r_c = 0.15 / 3.0
    power_ratio = 1 + 0.75 * (r_c / radius) ** 2
    p_morph = morph["mean_power_w"]
    expected = (p_morph * power_ratio + SPEC.battery.avionics_power_w) / (p_morph + SPEC.battery.avionics_power_w)
    assert morph["flight_time_min"] / fixed["flight_time_min"] == pytest.approx(expected, abs=0.004)
    # at the centre there is nothing to gain
    centre = rows[("morphing", 0.0)]["flight_time_min"] / rows[("fixed", 0.0)]["flight_time_min"]
    assert centre == pytest.approx(1.0, abs=0.003)


def test_a_rerun_of_the_same_spec_flies_nothing(tiny: tuple[Path, list[str]]) -> None:
    out, _ = tiny
    before = {p.name: p.read_bytes() for p in (out / "runs").glob("*.json")}
    csv_before = (out / "results.csv").read_bytes()
    lines: list[str] = []
    report = run_sweep(parse_grid(TINY), out, workers=2, progress=lines.append, figures=False)
    assert (report.flown, report.reused) == (0, 4)
    assert lines == ["sweep tiny: 4 runs, 4 already done, 0 to fly on 2 worker(s)"]
    assert {p.name: p.read_bytes() for p in (out / "runs").glob("*.json")} == before
    assert (out / "results.csv").read_bytes() == csv_before


def test_a_changed_flight_flies_again_and_a_new_seed_only_its_runs(tiny: tuple[Path, list[str]], tmp_path) -> None:
    out, _ = tiny
    # a copy of the finished sweep, so the module's fixture stays as it was
    work = tmp_path / "copy"
    (work / "runs").mkdir(parents=True)
    for p in (out / "runs").glob("*.json"):
        (work / "runs" / p.name).write_bytes(p.read_bytes())
    runs = {"variants": ["fixed"], "gains": ["bench"], "seeds": [3, 4]}
    more = {**TINY, "runs": runs, "payload": {"distances_m": [0.0]}}
    report = run_sweep(parse_grid(more), work, workers=1, progress=lambda _line: None, figures=False)
    assert (report.total, report.flown, report.reused) == (2, 1, 1)
    shorter = {**more, "flight": {"hover_s": 12.0, "hold_s": 4.0}}
    report = run_sweep(parse_grid(shorter), work, workers=1, progress=lambda _line: None, figures=False)
    assert (report.total, report.flown, report.reused) == (2, 2, 0)


def test_ray_runs_the_same_flights_and_gives_the_same_numbers(tiny: tuple[Path, list[str]], tmp_path) -> None:
    pytest.importorskip("ray", reason="Ray is the optional cluster extra (pip install .[cluster])")
    out, _ = tiny
    report = run_sweep(
        parse_grid(TINY), tmp_path, ray_address="local", workers=2, progress=lambda _line: None, figures=False
    )
    assert (report.flown, report.reused) == (4, 0)
    for p in (out / "runs").glob("*.json"):
        local, on_ray = json.loads(p.read_text()), json.loads((tmp_path / "runs" / p.name).read_text())
        for r in (local, on_ray):
            del r["wall_time_s"]
        assert on_ray == local


def test_the_command_runs_a_spec_file(tiny: tuple[Path, list[str]], tmp_path: Path) -> None:
    """`bench sweep SPEC -o DIR` on the finished runs: nothing to fly, the table and a summary line."""
    out, _ = tiny
    spec = tmp_path / "tiny.toml"
    spec.write_text(
        'name = "tiny"\n[payload]\ndistances_m = [0.0, 0.15]\ndirections = ["+y"]\n'
        '[runs]\nvariants = ["fixed", "morphing"]\nsolvers = ["exact"]\ngains = ["bench"]\nseeds = [3]\n'
        "[flight]\nhover_s = 14.0\nhold_s = 6.0\n"
        "[grasp]\nenabled = false\n"
    )
    done = subprocess.run(
        [sys.executable, "-m", "bench.cli", "sweep", str(spec), "-o", str(out), "--workers", "1"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert f"{out}: 4 runs (0 flown now, 4 reused, 0 crashed)" in done.stdout
    assert "4 already done, 0 to fly" in done.stderr


def test_without_the_extras_ray_is_one_line_and_the_figures_are_left_out(
    tiny: tuple[Path, list[str]], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out, _ = tiny
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError, as without the extra
    with pytest.raises(UserError, match=r"install the cluster extra: pip install \.\[cluster\]$") as err:
        run_sweep(parse_grid(TINY), tmp_path, ray_address="local", progress=lambda _line: None)
    assert err.value.field == "ray"
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    monkeypatch.delitem(sys.modules, "bench.trials.sweep.figures", raising=False)
    work = tmp_path / "copy"
    (work / "runs").mkdir(parents=True)
    for p in (out / "runs").glob("*.json"):
        (work / "runs" / p.name).write_bytes(p.read_bytes())
    report = run_sweep(parse_grid(TINY), work, workers=1, progress=lambda _line: None)
    assert report.figures == [] and not (work / "figures").exists()
    assert report.figures_skipped == "no figures: install the plots extra: pip install .[plots]"
    assert (work / "results.csv").exists()


def test_a_crash_is_an_outcome_with_no_hold(tmp_path: Path) -> None:
    """1 kg at 30 cm on +x is beyond the fixed X's rear rotors' reach: it tips over at take-off."""
    grid = parse_grid(
        {
            "payload": {"distances_m": [0.30], "directions": ["+x"]},
            "runs": {"variants": ["fixed"], "gains": ["bench"], "seeds": [0]},
            "flight": {"hover_s": 10.0, "hold_s": 4.0},
            "grasp": {"enabled": False},
        }
    )
    report = run_sweep(grid, tmp_path, workers=1, progress=lambda _line: None)
    assert (report.total, report.flown, report.crashed) == (1, 1, 1)
    [row] = read_csv(tmp_path / "results.csv")
    assert row["outcome"] == "crashed" and "tilt" in row["crashed"] and row["crashed_at_s"] < 2.0
    assert row["flight_time_min"] is None and row["pos_err_rms_3d_m"] is None
    assert (tmp_path / "figures" / "flight_time.png").exists()
