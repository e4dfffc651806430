"""Trial specs (TOML): what a scripted hover or grasp flies, validated with errors that name the key.

::

    spec = load_trial_spec("trials/hover_offset.toml", kind="hover", overrides={"seed": 3})

Top-level keys: ``kind`` (``hover`` | ``grasp``), ``vehicle`` (``morphing`` | ``morphing-conventional``
| ``fixed`` | ``morphing-at-x``, :mod:`bench.trials.variants`), ``solver`` (the companion's: ``exact`` |
``paper``, eq 10 in the loop), ``estimator`` (``hover`` | ``dynamic``), ``firmware`` (``modified``, the
``MQ_*`` contract, | ``stock``, PX4 as it ships; default: the vehicle's, stock for ``fixed`` and
``morphing-conventional``; ``morphing`` on ``stock`` runs its companion as ``morph``, said in one
line), ``gains`` (the firmware's
rate-loop gain set: ``bench`` | ``bench-i50`` | ``px4``), ``seed``, ``flown_as`` (``offboard``, the
default: setpoints streamed by the script | ``mission``: the same flight uploaded as a MAVLink mission,
:func:`bench.trials.script.mission_items`); tables ``[payload]`` (mounted from the start:
``mass_kg``, ``at_m = [x, y]`` body frame), ``[flight]`` (``takeoff_alt_m``, ``hover_s``,
``waypoints_ned_m`` = a list of [north, east, down] visited before the hold), ``[grasp]`` (the
object within reach and the gripper events: ``mass_kg``, ``at_m``, ``settle_s`` before the grab,
``carry_s``, ``after_s``) and ``[limits]`` (``geofence_m`` horizontal, ``max_altitude_m``,
``max_tilt_deg``). Unknown keys are errors (a typo must not fall back to a default silently).
The shipped examples are in the top-level ``trials/`` folder.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bench.bounds import FLIGHT_PAYLOAD
from bench.checks import MAX_SEED, check_int, check_number
from bench.companion.decision import ESTIMATORS, SOLVERS
from bench.devices.vehicle.firmware import FIRMWARES
from bench.errors import SpecError
from bench.sim.build import DEFAULT_LINKS, SimSpec, sim_spec
from bench.sim.vehicle.gain_sets import GAIN_SETS
from bench.tomlspec import read_toml
from bench.trials.variants import VARIANTS, Variant, variant

KINDS = ("hover", "grasp")
FLOWN_AS = ("offboard", "mission")


@dataclass(frozen=True)
class TrialSpec:
    """A validated trial; lengths in m (NED from home, body x/y for payloads), times in s."""

    kind: str = "hover"
    vehicle: str = "morphing"
    #: the companion's morphology solver: ``exact`` or ``paper`` (eq 10, a few steps per estimate)
    solver: str = "exact"
    #: the companion's estimator: ``hover`` (eq 11-14, steady hover only) or ``dynamic`` (whole balance)
    estimator: str = "dynamic"
    #: the simulated firmware's rate-loop gain set (``bench.sim.vehicle.gain_sets``)
    gains: str = "bench"
    #: the firmware personality (``modified`` | ``stock``); "" is the vehicle's own
    firmware: str = ""
    seed: int = 1
    #: ``offboard`` (setpoints from the script) or ``mission`` (uploaded, flown by the autopilot)
    flown_as: str = "offboard"
    payload_mass_kg: float = 0.0
    payload_at_m: tuple[float, float] = (0.0, 0.0)
    takeoff_alt_m: float = 2.0
    hover_s: float = 20.0
    waypoints_ned_m: tuple[tuple[float, float, float], ...] = ()
    pickup_mass_kg: float = 0.5
    pickup_at_m: tuple[float, float] = (0.0, 0.20)
    settle_s: float = 12.0
    carry_s: float = 14.0
    after_s: float = 12.0
    geofence_m: float = 20.0
    max_altitude_m: float = 10.0
    max_tilt_deg: float = 35.0
    #: the hold's first seconds are the companion's to settle; the summary covers the rest
    settle_hold_s: float = field(default=0.0)

    @property
    def variant(self) -> Variant:
        return VARIANTS[self.vehicle]

    @property
    def firmware_flown(self) -> str:
        """The firmware personality flown: ``firmware``, or the vehicle's own."""
        return self.firmware or self.variant.firmware

    @property
    def hover_ned_m(self) -> tuple[float, float, float]:
        return (0.0, 0.0, -self.takeoff_alt_m)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


_TOP = {
    "kind",
    "vehicle",
    "solver",
    "estimator",
    "gains",
    "firmware",
    "seed",
    "flown_as",
    "payload",
    "flight",
    "grasp",
    "limits",
}
_TABLES: dict[str, set[str]] = {
    "payload": {"mass_kg", "at_m"},
    "flight": {"takeoff_alt_m", "hover_s", "waypoints_ned_m", "settle_hold_s"},
    "grasp": {"mass_kg", "at_m", "settle_s", "carry_s", "after_s"},
    "limits": {"geofence_m", "max_altitude_m", "max_tilt_deg"},
}


#: the range of each plain number of a spec (the service's request schema shows the same)
FIELD_BOUNDS: dict[str, tuple[float, float]] = {
    "takeoff_alt_m": (0.5, 10.0),
    "hover_s": (1.0, 600.0),
    "settle_hold_s": (0.0, 300.0),
    "settle_s": (1.0, 120.0),
    "carry_s": (1.0, 300.0),
    "after_s": (1.0, 120.0),
    "geofence_m": (1.0, 100.0),
    "max_altitude_m": (1.0, 120.0),
    "max_tilt_deg": (5.0, 60.0),
}


def _unknown(where: str, got: dict[str, Any], allowed: set[str]) -> None:
    extra = sorted(set(got) - allowed)
    if extra:
        key = f"{where}.{extra[0]}" if where else extra[0]
        raise SpecError(f"{key}: unknown key (allowed: {', '.join(sorted(allowed))})", field=key)


def parse_trial_spec(data: dict[str, Any], *, kind: str | None = None) -> TrialSpec:
    """A :class:`TrialSpec` from parsed TOML (``SpecError`` naming the key for anything wrong)."""
    _unknown("", data, _TOP)
    values: dict[str, Any] = {}
    if "kind" in data:
        values["kind"] = data["kind"]
    if kind is not None:
        if "kind" in data and data["kind"] != kind:
            raise SpecError(f"kind: the spec is a {data['kind']!r} trial, not {kind!r}", field="kind")
        values["kind"] = kind
    if values.get("kind", "hover") not in KINDS:
        raise SpecError(f"kind: must be one of {', '.join(KINDS)}, got {values['kind']!r}", field="kind")
    if "vehicle" in data:
        values["vehicle"] = variant(str(data["vehicle"])).name
    for key in ("solver", "estimator", "gains", "firmware", "flown_as"):
        if key in data:
            values[key] = data[key]
    if "seed" in data:
        values["seed"] = check_int("seed", data["seed"], ge=0, le=MAX_SEED, error=SpecError)
    for table, keys in _TABLES.items():
        got = data.get(table, {})
        if not isinstance(got, dict):
            raise SpecError(f"{table}: must be a table", field=table)
        _unknown(table, got, keys)
        for key, value in got.items():
            name = f"{table}.{key}"
            values.update(_field(table, key, name, value))
    return check_spec(TrialSpec(**values))


def _field(table: str, key: str, name: str, value: Any) -> dict[str, Any]:
    if key == "at_m":
        at = FLIGHT_PAYLOAD.check_at(name, value, error=SpecError)
        return {"payload_at_m" if table == "payload" else "pickup_at_m": at}
    if key == "mass_kg":
        mass = FLIGHT_PAYLOAD.check_mass(name, value, error=SpecError)
        return {"payload_mass_kg" if table == "payload" else "pickup_mass_kg": mass}
    if key == "waypoints_ned_m":
        if not isinstance(value, list) or not all(isinstance(p, list) and len(p) == 3 for p in value):
            raise SpecError(f"{name}: must be a list of [north, east, down] in m", field=name)
        points = tuple(tuple(check_number(f"{name}[{i}]", v, error=SpecError) for v in p) for i, p in enumerate(value))
        return {"waypoints_ned_m": points}
    lo, hi = FIELD_BOUNDS[key]
    return {key: check_number(name, value, ge=lo, le=hi, error=SpecError)}


def check_spec(spec: TrialSpec) -> TrialSpec:
    """Cross-field checks: setpoints inside the limits, the hold's settling shorter than the hold."""
    variant(spec.vehicle)
    named = (
        ("solver", SOLVERS),
        ("estimator", ESTIMATORS),
        ("gains", GAIN_SETS),
        ("firmware", FIRMWARES),
        ("flown_as", FLOWN_AS),
    )
    for key, choices in named:
        value = getattr(spec, key)
        if value not in choices and not (key == "firmware" and value == ""):
            raise SpecError(f"{key}: must be one of {', '.join(choices)}, got {value!r}", field=key)
    if spec.kind not in KINDS:
        raise SpecError(f"kind: must be one of {', '.join(KINDS)}, got {spec.kind!r}", field="kind")
    if spec.takeoff_alt_m > spec.max_altitude_m:
        raise SpecError(
            f"flight.takeoff_alt_m: {spec.takeoff_alt_m:g} m is above limits.max_altitude_m {spec.max_altitude_m:g} m",
            field="flight.takeoff_alt_m",
        )
    for i, (n, e, d) in enumerate(spec.waypoints_ned_m):
        if math.hypot(n, e) > spec.geofence_m or not 0.0 < -d <= spec.max_altitude_m:
            raise SpecError(
                f"flight.waypoints_ned_m[{i}]: ({n:g}, {e:g}, {d:g}) m is outside the geofence "
                f"({spec.geofence_m:g} m, 0..{spec.max_altitude_m:g} m up)",
                field="flight.waypoints_ned_m",
            )
    if spec.settle_hold_s >= spec.hover_s:
        raise SpecError(
            f"flight.settle_hold_s: {spec.settle_hold_s:g} s leaves nothing of the {spec.hover_s:g} s hover",
            field="flight.settle_hold_s",
        )
    return spec


def load_trial_spec(
    path: str | Path | None,
    *,
    kind: str,
    overrides: dict[str, Any] | None = None,
    spelled: dict[str, str] | None = None,
) -> TrialSpec:
    """The spec of ``path`` (None: the defaults) for a ``kind`` trial.

    ``overrides`` (the command's flags) are keyed as in the file, ``"payload.mass_kg"`` or ``"seed"``;
    None values are left out. They are checked as the file's values are, and a bad one is named as
    ``spelled`` spells its key (``{"payload.mass_kg": "--payload-mass"}``: the flag the user typed).
    """
    data: dict[str, Any] = {}
    source = "defaults"
    if path is not None:
        data, _text = read_toml(path, "trial spec")
        source = str(path)
    for key, value in (overrides or {}).items():
        if value is None:
            continue
        table, _, name = key.rpartition(".")
        target = data.setdefault(table, {}) if table else data
        if not isinstance(target, dict):
            raise SpecError(f"{source}: {table}: must be a table", field=table)
        target[name] = list(value) if isinstance(value, tuple) else value
    try:
        return parse_trial_spec(data, kind=kind)
    except SpecError as exc:
        field = exc.field or ""
        for key, flag in (spelled or {}).items():
            given = (overrides or {}).get(key) is not None
            if given and (field == key or field.startswith(key + "[")) and str(exc).startswith(field):
                named = flag + field[len(key) :]
                raise SpecError(named + str(exc)[len(field) :], field=named) from None
        raise SpecError(f"{source}: {exc}", field=exc.field) from None


def spec_from_metadata(metadata: dict[str, str]) -> TrialSpec:
    """The spec a recording was flown with (its ``spec`` metadata: values JSON-encoded or plain text)."""
    names = {f.name for f in dataclasses.fields(TrialSpec)}
    values: dict[str, Any] = {}
    for key, raw in metadata.items():
        if key not in names:
            continue
        try:
            value = json.loads(raw)
        except json.JSONDecodeError:
            value = raw
        if isinstance(value, list):
            value = tuple(tuple(v) if isinstance(v, list) else v for v in value)
        values[key] = value
    try:
        return check_spec(TrialSpec(**values))
    except TypeError as exc:
        raise SpecError(f"the recording's spec is not a trial spec ({exc})", field="spec") from None


def sim_spec_for(
    spec: TrialSpec,
    *,
    params: Path | None = None,
    noise: bool = True,
    links: Sequence[str] = DEFAULT_LINKS,
    plant: Path | None = None,
) -> SimSpec:
    """The simulated bench a trial flies on: the variant's airframe and controller, its payload from the
    start, the grasp's object within reach (a grasp only), its seed; ``params`` is the autopilot's
    parameter memory (a ``.params`` file), ``links`` its MAVLink endpoints (none: lockstep), ``plant``
    the vehicle file of its physics (None: the paper's, the model's)."""
    v = spec.variant
    firmware = spec.firmware_flown
    return sim_spec(
        vehicle=v.airframe,
        controller=v.controller if firmware == "modified" else None,
        firmware=firmware,
        payload_mass=spec.payload_mass_kg,
        payload_at=spec.payload_at_m,
        pickup_mass=spec.pickup_mass_kg if spec.kind == "grasp" else 0.0,
        pickup_at=spec.pickup_at_m,
        seed=spec.seed,
        gains=spec.gains,
        noise=noise,
        params=params,
        links=links,
        plant=plant,
    )


def lockstep_hover_spec(sim: SimSpec, hover_s: float) -> TrialSpec:
    """The hover trial ``bench sim --lockstep SECONDS`` flies on ``sim``: the vehicle its airframe and
    controller name (adaptive unless it says conventional), its payload and seed, ``hover_s`` at the
    hover point with the hold measured over the second half (UserError naming ``--lockstep``)."""
    lo, hi = FIELD_BOUNDS["hover_s"]
    check_number("--lockstep", hover_s, ge=lo, le=hi, unit="s")
    if sim.airframe == "fixed":
        name = "fixed"
    else:
        name = "morphing-conventional" if sim.controller == "conventional" else "morphing"
    payload = sim.payload
    return check_spec(
        TrialSpec(
            kind="hover",
            vehicle=name,
            seed=sim.seed,
            payload_mass_kg=payload.mass_kg if payload else 0.0,
            payload_at_m=payload.pos_body_m if payload else (0.0, 0.0),
            gains=sim.gains,
            firmware=sim.firmware,
            hover_s=float(hover_s),
            settle_hold_s=float(hover_s) / 2,
        )
    )
