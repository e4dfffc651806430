"""The airframe file firmware_params/morphing_quad.params against the sim and the model."""

from __future__ import annotations

import math

import pytest

from bench.devices.vehicle import param_codec
from bench.devices.vehicle.params_file import diff_params, read_params, write_params
from bench.errors import ParamError
from bench.model.geometry import X_CONFIG_RAD, rotor_positions_body_m
from bench.model.mass import mass_properties
from bench.sim.mavlink.airframe_file import generated_entries, served_only_params
from bench.sim.mavlink.param_table import FIRMWARE_PARAMS, ParamTable
from bench.sim.vehicle.param_defs import DEFAULT_PARAMS, INT_PARAMS
from bench.vehicles import load_vehicle

ENTRIES = {e.name: e for e in read_params(FIRMWARE_PARAMS)}


def test_every_sim_parameter_is_in_the_file_and_the_rest_is_the_documented_served_only_set():
    assert set(DEFAULT_PARAMS) <= set(ENTRIES)
    assert set(ENTRIES) - set(DEFAULT_PARAMS) == set(served_only_params())
    assert set(served_only_params()) == {"CA_AIRFRAME", "CA_ROTOR_COUNT"} | {f"CA_ROTOR{n}_PZ" for n in range(4)}


def test_file_values_and_types_are_the_sims_defaults():
    for name, default in DEFAULT_PARAMS.items():
        entry = ENTRIES[name]
        assert entry.type == (param_codec.INT32 if name in INT_PARAMS else param_codec.REAL32), name
        assert param_codec.same_value(entry.value, default, entry.type), (name, entry.value, default)


def test_file_is_what_the_generator_writes(tmp_path):
    assert diff_params(generated_entries(), list(ENTRIES.values())) == []
    assert [e.name for e in ENTRIES.values()] == sorted(ENTRIES)  # PX4 order: alphabetical


def test_rotor_geometry_is_the_x_configuration_relative_to_the_cog():
    spec = load_vehicle()
    cog = mass_properties(spec, X_CONFIG_RAD).cog_body_m
    rotors = rotor_positions_body_m(X_CONFIG_RAD, spec.body.width_m, spec.arm.length_m) - cog  # eq (1)
    arm_xy = spec.body.width_m / 2 + spec.arm.length_m * math.cos(math.pi / 4)  # d/2 + l cos 45
    signs = [(1, 1), (-1, 1), (-1, -1), (1, -1)]  # paper rotors 1..4 = CA_ROTOR0..3
    for n, (sx, sy) in enumerate(signs):
        assert ENTRIES[f"CA_ROTOR{n}_PX"].value == pytest.approx(sx * arm_xy, abs=1e-6)
        assert ENTRIES[f"CA_ROTOR{n}_PY"].value == pytest.approx(sy * arm_xy, abs=1e-6)
        assert ENTRIES[f"CA_ROTOR{n}_PX"].value == pytest.approx(rotors[n, 0], abs=1e-6)
        assert ENTRIES[f"CA_ROTOR{n}_PZ"].value == pytest.approx(rotors[n, 2], abs=1e-6)
        assert ENTRIES[f"CA_ROTOR{n}_CT"].value == pytest.approx(20.0)
    km = [ENTRIES[f"CA_ROTOR{n}_KM"].value for n in range(4)]
    assert km == pytest.approx([0.016, -0.016, 0.016, -0.016])  # + for paper rotors 1 and 3
    assert ENTRIES["CA_AIRFRAME"].value == 0 and ENTRIES["CA_ROTOR_COUNT"].value == 4


def test_overlay_replaces_values_appends_new_names_and_refuses_a_type_change(tmp_path):
    overlay = tmp_path / "trial.params"
    overlay.write_text("1\t1\tMQ_MASS\t2.5\t9\n1\t1\tSYS_AUTOSTART\t4001\t6\n")
    table, added = ParamTable.load(FIRMWARE_PARAMS, overlay)
    assert table.get("MQ_MASS").value == 2.5 and added == ["SYS_AUTOSTART"]
    assert table.index_of("SYS_AUTOSTART") == len(table) - 1
    overlay.write_text("1\t1\tMQ_MASS\t2\t6\n")
    with pytest.raises(ParamError, match="type"):
        ParamTable.load(FIRMWARE_PARAMS, overlay)
    write_params(overlay, [ENTRIES["MQ_CTRL_MODE"]])
    table, added = ParamTable.load(FIRMWARE_PARAMS, overlay)
    assert added == [] and len(table) == len(ENTRIES)


def test_table_refuses_values_its_type_cannot_hold():
    table, _ = ParamTable.load()
    with pytest.raises(ParamError):
        table.set("MQ_CTRL_MODE", 0.5)
    with pytest.raises(ParamError):
        table.set("MQ_MASS", math.inf)
    with pytest.raises(ParamError):
        table.set("NO_SUCH", 1.0)
    assert table.set("MQ_MASS", 2.25).value == 2.25


def test_readme_documents_every_custom_parameter():
    readme = (FIRMWARE_PARAMS.parent / "README.md").read_text()
    for name in ENTRIES:
        documented = f"`{name}`" in readme or (name.startswith("MQ_ARM") and "`MQ_ARMn_DEG`" in readme)
        assert documented or not name.startswith("MQ_"), name
