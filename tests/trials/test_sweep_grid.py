"""The sweep's grid spec: the shipped file is the paper's grid; every bad key is one line that names it."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from bench.errors import SpecError
from bench.trials.sweep.grid import CENTRE, HoverGrid, RunKey, load_grid, parse_grid, spec_digest

SHIPPED = Path(__file__).resolve().parents[2] / "sweeps" / "paper_hover_grid.toml"


def test_the_shipped_spec_is_the_papers_grid_and_the_default() -> None:
    grid = load_grid(SHIPPED)
    assert grid == HoverGrid()
    # the paper: 1 kg at 0, 5, 10, 15, 20 cm in +x, +y and diagonal; the centre is one position
    positions = {k.payload_at_m for k in grid.runs()}
    assert len(positions) == 1 + 4 * 3
    # the paper's three vehicles; the two that morph fly both solvers; every one both gain sets
    assert grid.variants == ("fixed", "morphing-conventional", "morphing")
    assert len(grid.runs()) == 13 * 3 * (1 + 2 + 2) * 3 == 585
    assert len({k.run_id for k in grid.runs()}) == 585
    fixed = [k for k in grid.runs() if k.variant == "fixed"]
    assert {k.solver for k in fixed} == {"exact"} and {k.gains for k in fixed} == {"bench", "bench-i50", "px4"}
    assert grid.hover.payload_mass_kg == 1.0 and grid.hold_s == 15.0
    # every run flies the hover trial's spec: its variant, position and seed set, the rest shared
    spec = grid.spec_for(RunKey("morphing", "+y", 0.15, 2, "paper", "px4"))
    assert (spec.kind, spec.vehicle, spec.seed, spec.payload_at_m) == ("hover", "morphing", 2, (0.0, 0.15))
    assert (spec.solver, spec.gains) == ("paper", "px4")
    assert (spec.payload_mass_kg, spec.hover_s, spec.settle_hold_s) == (1.0, 35.0, 20.0)
    assert grid.grasp.kind == "grasp" and (grid.grasp.pickup_mass_kg, grid.grasp.pickup_at_m) == (0.5, (0.0, 0.2))
    diagonal = [k for k in grid.runs() if k.direction == "diagonal" and k.distance_m == 0.20]
    x, y = diagonal[0].payload_at_m
    assert x == pytest.approx(y) and math.hypot(x, y) == pytest.approx(0.20)
    assert [k.payload_at_m for k in grid.runs() if k.direction == CENTRE] == [(0.0, 0.0)] * 45


def test_run_ids_name_the_variant_position_and_seed() -> None:
    assert RunKey("morphing", "+y", 0.15, 2).run_id == "morphing__x+0000_y+0150__seed2"
    assert RunKey("fixed", "diagonal", 0.20, 0).run_id == "fixed__x+0141_y+0141__seed0"
    assert RunKey("fixed", "-x", 0.05, 0).run_id == "fixed__x-0050_y+0000__seed0"
    assert RunKey("morphing", "+y", 0.15, 2, "paper").run_id == "morphing__x+0000_y+0150__seed2__paper"
    assert RunKey("fixed", "+y", 0.15, 2, "exact", "px4").run_id == "fixed__x+0000_y+0150__seed2__px4"


def test_the_settings_hash_follows_what_changes_a_run() -> None:
    base = HoverGrid()
    other_seeds = parse_grid({"runs": {"seeds": [7]}})
    longer = parse_grid({"flight": {"hover_s": 41.0}})
    heavier = parse_grid({"payload": {"mass_kg": 1.2}})
    digest = spec_digest(base.hover)
    assert spec_digest(other_seeds.hover) == digest  # more seeds: the old runs still count
    assert spec_digest(base.spec_for(RunKey("fixed", "+x", 0.1, 2))) == digest  # a run's own key is not hashed
    assert spec_digest(base.spec_for(RunKey("morphing", "+x", 0.1, 2, "paper", "px4"))) == digest
    assert spec_digest(longer.hover) != digest
    assert spec_digest(heavier.hover) != digest


@pytest.mark.parametrize(
    ("doc", "field"),
    [
        ({"payloads": {}}, "payloads"),
        ({"payload": {"mass": 1.0}}, "payload.mass"),
        ({"payload": {"mass_kg": 0.0}}, "payload.mass_kg"),
        ({"payload": {"mass_kg": "1"}}, "payload.mass_kg"),
        ({"payload": {"distances_m": [0.0, -0.05]}}, "payload.distances_m[1]"),
        ({"payload": {"distances_m": [0.0, 0.0]}}, "payload.distances_m"),
        ({"payload": {"distances_m": []}}, "payload.distances_m"),
        ({"payload": {"directions": ["+z"]}}, "payload.directions[0]"),
        ({"runs": {"variants": ["morphing", "hexacopter"]}}, "runs.variants[1]"),
        ({"runs": {"seeds": [0, -1]}}, "runs.seeds[1]"),
        ({"runs": {"seeds": [1, 1]}}, "runs.seeds"),
        ({"payload": {"mass_kg": 3.5}}, "payload.mass_kg"),  # bench.bounds.FLIGHT_PAYLOAD: 3 kg
        ({"payload": {"distances_m": [0.0, 0.5]}}, "payload.distances_m"),
        ({"flight": {"hover_s": 0}}, "flight.hover_s"),
        ({"flight": {"hover_s": 20.0, "hold_s": 21.0}}, "flight.hold_s"),
        ({"flight": {"duration_s": 40.0}}, "flight.duration_s"),
        ({"flight": {"speed": 2}}, "flight.speed"),
        ({"grasp": {"carry_s": 0.5}}, "grasp.carry_s"),
        ({"grasp": {"mass_kg": 4.0}}, "grasp.mass_kg"),
        ({"grasp": {"at_m": [0.0]}}, "grasp.at_m"),
        ({"grasp": {"enabled": "yes"}}, "grasp.enabled"),
        ({"name": ""}, "name"),
        ({"name": "../elsewhere"}, "name"),
    ],
)
def test_bad_keys_are_named(doc: dict, field: str) -> None:
    with pytest.raises(SpecError) as err:
        parse_grid(doc)
    assert err.value.field == field
    assert str(err.value).startswith(field.split("[")[0])
    assert "\n" not in str(err.value)


def test_the_command_refuses_a_bad_spec_in_one_line(tmp_path: Path) -> None:
    spec = tmp_path / "grid.toml"
    spec.write_text("[flight]\nhold_s = 50.0\n")
    out = subprocess.run(
        [sys.executable, "-m", "bench.cli", "sweep", str(spec), "-o", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == ["error: grid.toml: flight.hold_s: must be at most flight.hover_s (35 s)"]
    assert not (tmp_path / "out").exists()


def test_a_missing_spec_file_and_bad_workers_are_one_line_errors(tmp_path: Path) -> None:
    for args, needle in (
        ([str(tmp_path / "nope.toml")], "nope.toml: cannot read sweep spec"),
        ([str(SHIPPED), "--workers", "0"], "--workers must be at least 1"),
        ([str(SHIPPED), "--ray", "10.0.0.1:6379", "--workers", "2"], "--workers applies to local processes"),
    ):
        out = subprocess.run(
            [sys.executable, "-m", "bench.cli", "sweep", *args, "-o", str(tmp_path / "out")],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert out.returncode == 2, out.stderr
        lines = out.stderr.strip().splitlines()
        assert len(lines) == 1 and needle in lines[0], lines
