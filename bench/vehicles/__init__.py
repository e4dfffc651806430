"""Vehicle spec files (TOML) and their validated loader.

``load_vehicle()`` returns the paper's reference vehicle (``paper.toml`` beside this file, shipped
package data: :data:`bench.shipped.VEHICLES`);
``load_vehicle(path)`` loads another. A bad file raises :class:`bench.errors.SpecError`
naming the field, e.g. ``arm.length_m: must be > 0, got -1``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from bench import shipped
from bench.checks import check_int, check_number, short
from bench.errors import SpecError
from bench.model.vehicle import (
    ArmSpec,
    BatterySpec,
    BodySpec,
    PayloadSpec,
    RotorSpec,
    ServoSpec,
    VehicleSpec,
)
from bench.tomlspec import read_toml

PAPER_VEHICLE = shipped.VEHICLES / "paper.toml"
#: Upper bounds of the file's numbers: far beyond any multirotor a bench stand holds (the paper's
#: is 2 kg and 0.4 m across), so that a number past them is a typo, not a vehicle. Every field
#: has one; the unit-free ones are bounded where they are read.
MAX_LENGTH_M = 5.0
MAX_MASS_KG = 100.0
MAX_THRUST_N = 1000.0


class _Fields:
    """Reads typed, range-checked fields out of one TOML table, naming the field on error."""

    def __init__(self, table: Any, prefix: str) -> None:
        if not isinstance(table, dict):
            raise SpecError(f"{prefix}: missing table [{prefix}]", field=prefix)
        self.table, self.prefix = table, prefix

    def _raw(self, key: str, default: Any) -> Any:
        if key in self.table:
            return self.table[key]
        if default is not None:
            return default
        raise SpecError(f"{self.prefix}.{key}: missing", field=f"{self.prefix}.{key}")

    def num(
        self,
        key: str,
        *,
        gt: float | None = None,
        ge: float | None = None,
        le: float | None = None,
        default: float | None = None,
    ) -> float:
        name = f"{self.prefix}.{key}"
        return check_number(name, self._raw(key, default), gt=gt, ge=ge, le=le, error=SpecError)

    def integer(self, key: str, *, ge: int, le: int) -> int:
        return check_int(f"{self.prefix}.{key}", self._raw(key, None), ge=ge, le=le, error=SpecError)

    def text(self, key: str, default: str | None = None) -> str:
        value = self._raw(key, default)
        if not isinstance(value, str):
            raise SpecError(f"{self.prefix}.{key}: must be a string, got {value!r}", field=f"{self.prefix}.{key}")
        return value

    def vector(self, key: str, n: int, bound: float = MAX_LENGTH_M) -> tuple[float, ...]:
        """``n`` finite numbers, each within +-``bound``."""
        name = f"{self.prefix}.{key}"
        value = self._raw(key, None)
        if not isinstance(value, list) or len(value) != n:
            raise SpecError(f"{name}: must be a list of {n} numbers, got {short(value)}", field=name)
        return tuple(check_number(name, v, ge=-bound, le=bound, error=SpecError) for v in value)


def parse_vehicle(doc: dict[str, Any]) -> VehicleSpec:
    """Validate a parsed TOML document into a :class:`VehicleSpec`."""
    body, mass, arm = _Fields(doc.get("body"), "body"), _Fields(doc.get("mass"), "mass"), _Fields(doc.get("arm"), "arm")
    rotor, payload = _Fields(doc.get("rotor"), "rotor"), _Fields(doc.get("payload"), "payload")
    servo, battery = _Fields(doc.get("servo"), "servo"), _Fields(doc.get("battery"), "battery")
    cons = _Fields(doc.get("constraints", {}), "constraints")
    env = _Fields(doc.get("environment", {}), "environment")

    signs = rotor.vector("spin_signs", 4)
    if abs(signs[0]) != 1 or signs != (signs[0], -signs[0], signs[0], -signs[0]):
        raise SpecError(
            f"rotor.spin_signs: rotors 1, 3 spin one way and 2, 4 the other (+1/-1 alternating), got {list(signs)}",
            field="rotor.spin_signs",
        )
    arm_spec = ArmSpec(
        length_m=arm.num("length_m", gt=0, le=MAX_LENGTH_M),
        rod_mass_kg=arm.num("rod_mass_kg", ge=0, le=MAX_MASS_KG),
        tip_mass_kg=arm.num("tip_mass_kg", ge=0, le=MAX_MASS_KG),
        theta_min_deg=arm.num("theta_min_deg", ge=0, le=90, default=0.0),
        theta_max_deg=arm.num("theta_max_deg", ge=0, le=90, default=90.0),
    )
    if arm_spec.theta_max_deg <= arm_spec.theta_min_deg:
        raise SpecError("arm.theta_max_deg: must be > arm.theta_min_deg", field="arm.theta_max_deg")
    total = mass.num("total_kg", gt=0, le=MAX_MASS_KG)
    if total <= 4 * arm_spec.mass_kg:
        raise SpecError(
            f"mass.total_kg: {total:g} kg leaves no mass for the body after 4 arms of {arm_spec.mass_kg:g} kg",
            field="mass.total_kg",
        )
    spacing = cons.num("min_rotor_spacing_m", ge=0, le=MAX_LENGTH_M, default=0.0)
    name = doc.get("name", "vehicle")
    if not isinstance(name, str):
        raise SpecError(f"name: must be a string, got {name!r}", field="name")
    return VehicleSpec(
        name=name,
        body=BodySpec(
            width_m=body.num("width_m", gt=0, le=MAX_LENGTH_M), height_m=body.num("height_m", gt=0, le=MAX_LENGTH_M)
        ),
        total_mass_kg=total,
        arm=arm_spec,
        rotor=RotorSpec(
            disk_radius_m=rotor.num("disk_radius_m", gt=0, le=MAX_LENGTH_M),
            air_density_kg_m3=rotor.num("air_density_kg_m3", gt=0, le=2.0),
            gamma_w_per_n1_5=rotor.num("gamma_w_per_n1_5", gt=0, le=1000.0),
            torque_per_thrust_m=rotor.num("torque_per_thrust_m", gt=0, le=1.0),
            spin_signs=tuple(int(s) for s in signs),  # type: ignore[arg-type]
            mu_n_per_rad2_s2=rotor.num("mu_n_per_rad2_s2", gt=0, le=1.0),
            max_thrust_n=rotor.num("max_thrust_n", gt=0, le=MAX_THRUST_N),
            time_constant_s=rotor.num("time_constant_s", ge=0, le=10.0),
            prop=rotor.text("prop", ""),
        ),
        payload=PayloadSpec(
            cube_side_m=payload.num("cube_side_m", gt=0, le=MAX_LENGTH_M),
            grasp_mass_kg=payload.num("grasp_mass_kg", ge=0, le=MAX_MASS_KG),
            grasp_at_body_m=payload.vector("grasp_at_body_m", 2),  # type: ignore[arg-type]
        ),
        servo=ServoSpec(
            model=servo.text("model", "servo"), max_speed_rad_s=servo.num("max_speed_rad_s", gt=0, le=100.0)
        ),
        battery=BatterySpec(
            cells=battery.integer("cells", ge=1, le=24),
            capacity_mah=battery.num("capacity_mah", gt=0, le=1e6),
            nominal_voltage_v=battery.num("nominal_voltage_v", gt=0, le=100.0),
            usable_fraction=battery.num("usable_fraction", gt=0, le=1),
            avionics_power_w=battery.num("avionics_power_w", ge=0, le=10_000.0),
        ),
        min_rotor_spacing_m=spacing if spacing > 0 else None,
        gravity_m_s2=env.num("gravity_m_s2", gt=0, le=30.0, default=9.81),
    )


def load_vehicle(path: str | Path | None = None) -> VehicleSpec:
    """Load and validate a vehicle TOML file (default: the paper's reference vehicle)."""
    p = Path(path) if path is not None else PAPER_VEHICLE
    doc, _text = read_toml(p, "vehicle file")
    try:
        return parse_vehicle(doc)
    except SpecError as exc:
        raise SpecError(f"{p.name}: {exc}", field=exc.field) from None


def vehicle_toml_text(path: str | Path | None = None) -> str:
    """The raw TOML of a vehicle file, for recording metadata."""
    return (Path(path) if path is not None else PAPER_VEHICLE).read_text()
