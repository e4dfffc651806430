"""Safety limits have hard ceilings a spec cannot type away (issue 16, item 3)."""

from __future__ import annotations

from pathlib import Path

import pytest

from bench.devices.stand.base import LIMIT_RANGES, SafetyLimits
from bench.errors import SpecError
from bench.trials.calibration.spec import load_sweep_spec
from bench.vehicles import load_vehicle

DEFAULT_SPEC = Path(__file__).resolve().parents[3] / "sweeps" / "default.toml"


def spec_with(tmp_path: Path, key: str, value: str) -> Path:
    text = DEFAULT_SPEC.read_text()
    lines = [f"{key} = {value}" if line.split("=")[0].strip() == key else line for line in text.splitlines()]
    path = tmp_path / "spec.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("current_a_max", "1e9"),  # the values
        ("thrust_n_max", "1e9"),
        ("rpm_max", "1e12"),
        ("motor_temp_c_max", "1e6"),
        ("voltage_v_max", "1e6"),
        ("current_a_max", "450.0"),  # a typo for 45
        ("voltage_v_min", "1.8"),  # a typo for 18: no under-voltage trip at all
    ],
)
def test_a_limit_past_its_ceiling_is_refused_naming_the_key(tmp_path: Path, key: str, value: str) -> None:
    with pytest.raises(SpecError, match=rf"limits\.{key}: must be") as err:
        load_sweep_spec(spec_with(tmp_path, key, value))
    assert err.value.field == f"limits.{key}"


def test_each_limit_may_sit_at_its_ceiling_and_not_past_it() -> None:
    for name, (_lo, hi, _inclusive) in LIMIT_RANGES.items():
        if name == "voltage_v_min":
            continue  # must stay below voltage_v_max
        assert getattr(SafetyLimits(**{name: hi}), name) == hi
        with pytest.raises(SpecError, match=f"limits.{name}"):
            SafetyLimits(**{name: hi * 1.0001})


def test_the_ceilings_follow_from_the_ratings() -> None:
    """docs/stand-protocol.md: rpm from KV x the voltage ceiling, thrust 1.5 x the rotor's."""
    rotor = load_vehicle().rotor
    assert LIMIT_RANGES["thrust_n_max"][1] == pytest.approx(1.5 * rotor.max_thrust_n)
    assert LIMIT_RANGES["rpm_max"][1] == pytest.approx(1500 * LIMIT_RANGES["voltage_v_max"][1])
    assert LIMIT_RANGES["voltage_v_max"][1] == pytest.approx(6 * 4.5) and LIMIT_RANGES["voltage_v_min"][0] == 15.0
    defaults = SafetyLimits()  # the defaults lie inside
    for name, (lo, hi, _inclusive) in LIMIT_RANGES.items():
        assert lo <= getattr(defaults, name) <= hi
