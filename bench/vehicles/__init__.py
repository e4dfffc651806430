"""Vehicle spec files (TOML) and their validated loader.

``load_vehicle()`` returns the paper's reference vehicle (``paper.toml`` beside this file, shipped
package data: :data:`bench.shipped.VEHICLES`);
``load_vehicle(path)`` loads another. A bad file raises :class:`bench.errors.SpecError`
naming the field, e.g. ``arm.length_m: must be > 0, got -1``; an unknown key is an error too (a
typo must not fall back to the model's value silently).

A file may start from another: ``base = "paper.toml"`` (a path relative to the file, or a shipped
vehicle's name) takes every key the file does not give from that one, key by key (``[mass]``'s
``total_kg`` and ``body_kg`` are alternatives: the file's one replaces the base's). The simulator's
plant files (``plant_*.toml``, ``bench sim --plant``) are written so: only what the plant differs in.

What a plant can differ in beyond the paper's numbers, each defaulting to the model's: the arm's
``rod_mass_kg`` / ``tip_mass_kg`` with ``[mass] body_kg`` (the split), ``[payload] cog_z_m`` (the
carried payload's centre below the arm plane, body z down), ``[rotor] power_exponent`` (k of
P = gamma f^k, 1.5 in eq 3) and ``[rotor] thrust_scale`` (four fixed per-rotor thrust factors).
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
#: the keys a vehicle file may hold, per table ("" is the top level)
KEYS: dict[str, set[str]] = {
    "": {"name", "base", "body", "mass", "arm", "rotor", "payload", "servo", "battery", "constraints", "environment"},
    "body": {"width_m", "height_m"},
    "mass": {"total_kg", "body_kg"},
    "arm": {"length_m", "rod_mass_kg", "tip_mass_kg", "theta_min_deg", "theta_max_deg"},
    "rotor": {
        "prop",
        "disk_radius_m",
        "air_density_kg_m3",
        "gamma_w_per_n1_5",
        "power_exponent",
        "torque_per_thrust_m",
        "spin_signs",
        "mu_n_per_rad2_s2",
        "max_thrust_n",
        "time_constant_s",
        "thrust_scale",
    },
    "payload": {"cube_side_m", "grasp_mass_kg", "grasp_at_body_m", "cog_z_m"},
    "servo": {"model", "max_speed_rad_s"},
    "battery": {"cells", "capacity_mah", "nominal_voltage_v", "usable_fraction", "avionics_power_w"},
    "constraints": {"min_rotor_spacing_m"},
    "environment": {"gravity_m_s2"},
}
#: a plant's per-rotor thrust factor within this fraction of 1 (beyond it the rotor is broken, not spread)
MAX_THRUST_SCALE_DEV = 0.5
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


def _check_keys(doc: dict[str, Any]) -> None:
    """SpecError naming the first key no vehicle file has (``rotor.gama_w_per_n1_5: unknown key ...``)."""
    for table, allowed in KEYS.items():
        got = doc if table == "" else doc.get(table, {})
        if not isinstance(got, dict):
            continue  # _Fields names a table that is not one
        extra = sorted(set(got) - allowed)
        if extra:
            key = f"{table}.{extra[0]}" if table else extra[0]
            raise SpecError(f"{key}: unknown key (allowed: {', '.join(sorted(allowed))})", field=key)


def parse_vehicle(doc: dict[str, Any]) -> VehicleSpec:
    """Validate a parsed TOML document into a :class:`VehicleSpec` (a ``base`` must be resolved first:
    :func:`load_vehicle` does)."""
    _check_keys(doc)
    if "base" in doc:
        raise SpecError("base: a vehicle file's base is resolved when the file is loaded (load_vehicle)", field="base")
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
    if ("total_kg" in mass.table) == ("body_kg" in mass.table):
        raise SpecError(
            "mass.total_kg: give the total or mass.body_kg (the body alone), one of them", field="mass.total_kg"
        )
    if "body_kg" in mass.table:  # the split given the other way: the body, the arms beside it
        total = mass.num("body_kg", gt=0, le=MAX_MASS_KG) + 4 * arm_spec.mass_kg
    else:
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
            power_exponent=rotor.num("power_exponent", ge=1.0, le=2.0, default=1.5),
            thrust_scale=_thrust_scale(rotor),
        ),
        payload=PayloadSpec(
            cube_side_m=payload.num("cube_side_m", gt=0, le=MAX_LENGTH_M),
            grasp_mass_kg=payload.num("grasp_mass_kg", ge=0, le=MAX_MASS_KG),
            grasp_at_body_m=payload.vector("grasp_at_body_m", 2),  # type: ignore[arg-type]
            cog_z_m=payload.num("cog_z_m", ge=-0.5, le=0.5, default=0.0),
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


def _thrust_scale(rotor: _Fields) -> tuple[float, float, float, float]:
    if "thrust_scale" not in rotor.table:
        return (1.0, 1.0, 1.0, 1.0)
    s0, s1, s2, s3 = rotor.vector("thrust_scale", 4)
    for s in (s0, s1, s2, s3):
        check_number(
            "rotor.thrust_scale", s, ge=1.0 - MAX_THRUST_SCALE_DEV, le=1.0 + MAX_THRUST_SCALE_DEV, error=SpecError
        )
    return (s0, s1, s2, s3)


#: how deep ``base`` files may chain (a loop is an error, not a hang)
MAX_BASE_DEPTH = 4


def _with_base(doc: dict[str, Any], p: Path, depth: int = 0) -> dict[str, Any]:
    """``doc`` over its ``base`` file's document, key by key (the base's base first)."""
    if "base" not in doc:
        return doc
    name = doc["base"]
    if not isinstance(name, str) or not name:
        raise SpecError(f"base: must be a vehicle file's path or a shipped vehicle's name, got {name!r}", field="base")
    if depth >= MAX_BASE_DEPTH:
        raise SpecError(f"base: more than {MAX_BASE_DEPTH} base files deep (a loop?)", field="base")
    given = Path(name)
    path = p.parent / given
    if not path.exists() and (shipped.VEHICLES / given.with_suffix(".toml").name).exists() and given.parent == Path():
        path = shipped.VEHICLES / given.with_suffix(".toml").name
    if not path.exists():
        raise SpecError(f"base: no vehicle file {name!r} beside the file or shipped", field="base")
    base, _text = read_toml(path, "vehicle file", field="base")
    merged = dict(_with_base(base, path, depth + 1))
    for key, value in doc.items():
        if key == "base":
            continue
        under = merged.get(key)
        if isinstance(value, dict) and isinstance(under, dict):
            table = dict(under)
            if key == "mass" and ({"total_kg", "body_kg"} & set(value)):
                table.pop("total_kg", None)  # the file's mass split replaces the base's
                table.pop("body_kg", None)
            table.update(value)
            merged[key] = table
        else:
            merged[key] = value
    merged.pop("base", None)
    return merged


def load_vehicle(path: str | Path | None = None) -> VehicleSpec:
    """Load and validate a vehicle TOML file (default: the paper's reference vehicle)."""
    p = Path(path) if path is not None else PAPER_VEHICLE
    doc, _text = read_toml(p, "vehicle file")
    try:
        return parse_vehicle(_with_base(doc, p))
    except SpecError as exc:
        raise SpecError(f"{p.name}: {exc}", field=exc.field) from None


def vehicle_toml_text(path: str | Path | None = None) -> str:
    """The raw TOML of a vehicle file, for recording metadata."""
    return (Path(path) if path is not None else PAPER_VEHICLE).read_text()
