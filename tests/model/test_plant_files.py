"""Plant vehicle files: the shipped ones load over the paper's; a bad key is one line naming it."""

from __future__ import annotations

from pathlib import Path

import pytest

from bench import shipped
from bench.errors import SpecError, UserError
from bench.sim.build import sim_spec
from bench.vehicles import load_vehicle

PLANTS = sorted(shipped.VEHICLES.glob("plant_*.toml"))


def test_the_stated_mismatches_ship() -> None:
    assert {p.stem for p in PLANTS} >= {
        "plant_arms_heavy",
        "plant_arms_light",
        "plant_gamma_high",
        "plant_gamma_low",
        "plant_payload_low",
        "plant_exponent_1_45",
        "plant_rotor_spread",
    }


@pytest.mark.parametrize("path", PLANTS, ids=[p.stem for p in PLANTS])
def test_each_plant_loads(path: Path) -> None:
    assert load_vehicle(path).name.startswith("plant-")


def test_the_paper_keeps_its_meaning() -> None:
    paper = load_vehicle()
    assert paper.rotor.power_exponent == 1.5
    assert paper.rotor.thrust_scale == (1.0, 1.0, 1.0, 1.0)
    assert paper.payload.cog_z_m == 0.0
    assert paper.total_mass_kg == 2.0


def test_a_plant_is_the_paper_but_for_what_it_gives() -> None:
    heavy, paper = load_vehicle(shipped.VEHICLES / "plant_arms_heavy.toml"), load_vehicle()
    assert heavy.arm.rod_mass_kg == 0.052 and heavy.arm.tip_mass_kg == 0.0975
    assert heavy.total_mass_kg == pytest.approx(1.54 + 4 * (0.052 + 0.0975))  # body_kg + 4 arms
    assert heavy.rotor == paper.rotor and heavy.body == paper.body and heavy.battery == paper.battery
    assert load_vehicle(shipped.VEHICLES / "plant_gamma_high.toml").rotor.gamma_w_per_n1_5 == 9.345
    assert load_vehicle(shipped.VEHICLES / "plant_exponent_1_45.toml").rotor.power_exponent == 1.45
    assert load_vehicle(shipped.VEHICLES / "plant_payload_low.toml").payload.cog_z_m == 0.03
    assert load_vehicle(shipped.VEHICLES / "plant_rotor_spread.toml").rotor.thrust_scale == (1.03, 1.0, 0.97, 1.0)


def _plant(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "plant.toml"
    path.write_text(f'base = "paper.toml"\n{body}\n')
    return path


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ("[rotor]\npower_exponnent = 1.45", "rotor.power_exponnent"),  # a typo: not silently the model's
        ("[payload]\ncog_zz_m = 0.03", "payload.cog_zz_m"),
        ("colour = 'red'", "colour"),
        ("[rotor]\npower_exponent = 3.0", "rotor.power_exponent"),
        ("[rotor]\nthrust_scale = [1.0, 1.0, 1.0]", "rotor.thrust_scale"),
        ("[rotor]\nthrust_scale = [1.0, 1.0, 1.0, 0.2]", "rotor.thrust_scale"),
        ("[payload]\ncog_z_m = 'low'", "payload.cog_z_m"),
        ("[mass]\nbody_kg = -1.0", "mass.body_kg"),
        ("[mass]\ntotal_kg = 2.0\nbody_kg = 1.5", "mass.total_kg"),
        ('base = "nowhere.toml"', "base"),
    ],
)
def test_a_bad_key_is_one_line_naming_it(tmp_path: Path, body: str, field: str) -> None:
    path = _plant(tmp_path, body) if not body.startswith("base") else tmp_path / "plant.toml"
    if body.startswith("base"):
        path.write_text(body + "\n")
    with pytest.raises(SpecError) as err:
        load_vehicle(path)
    assert field in str(err.value) and err.value.field == field
    assert "\n" not in str(err.value)


def test_the_sim_option_names_the_plant_file(tmp_path: Path) -> None:
    assert sim_spec(plant="plant_gamma_high", links=()).plant.rotor.gamma_w_per_n1_5 == 9.345  # type: ignore[union-attr]
    with pytest.raises(UserError) as err:
        sim_spec(plant=_plant(tmp_path, "[rotor]\ngama_w_per_n1_5 = 9.0"), links=(), label=lambda o: f"--{o}")
    assert str(err.value).startswith("--plant: plant.toml: rotor.gama_w_per_n1_5: unknown key")
    with pytest.raises(UserError, match=r"--plant: .*absent\.toml: cannot read"):
        sim_spec(plant=tmp_path / "absent.toml", links=(), label=lambda o: f"--{o}")


def test_sim_connection_strings_take_a_plant() -> None:
    from bench.connect import _sim_spec
    from bench.devices.uri import parse
    from bench.errors import BadConnectionString

    spec = _sim_spec(parse("sim://?plant=plant_payload_low&seed=2"))
    assert spec.plant is not None and spec.plant.payload.cog_z_m == 0.03
    with pytest.raises(BadConnectionString, match=r"plant: .*no_such_plant"):
        _sim_spec(parse("sim://?plant=no_such_plant"))
