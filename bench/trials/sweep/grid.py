"""The hover grid a sweep flies (TOML, ``bench sweep SPEC.toml``), validated with errors that name the key.

::

    grid = load_grid("sweeps/paper_hover_grid.toml")   # or HoverGrid() for the paper's grid
    for key in grid.runs(): ...

A spec has a top-level ``name`` and the tables ``[payload]`` (mass, distances, directions),
``[runs]`` (variants, seeds), ``[flight]`` (duration, hold window, take-off altitude, sample rate)
and ``[grasp]`` (the grasp figure's flight); every key is optional, the defaults are the paper's
grid (``sweeps/paper_hover_grid.toml`` spells them out). Unknown keys are errors.

One run is a :class:`RunKey`: a variant (:mod:`bench.trials.variants`), a payload position and a
seed. A distance of 0 is the same position in every direction, so it is flown once: the paper's
grid (0-20 cm in 5 cm steps on +x, +y and the diagonal) has 13 positions, x 3 variants x 3 seeds
= 117 runs.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from bench.checks import check_number
from bench.errors import SpecError
from bench.tomlspec import SpecTable, read_toml

# the calibration spec's table reader: every error names ``table.key``, unknown keys included
from bench.trials.variants import VARIANTS
from bench.vehicles import load_vehicle

#: unit vectors (body x, y) of the directions a payload may be moved in
DIRECTIONS: dict[str, tuple[float, float]] = {
    "+x": (1.0, 0.0),
    "-x": (-1.0, 0.0),
    "+y": (0.0, 1.0),
    "-y": (0.0, -1.0),
    "diagonal": (math.sqrt(0.5), math.sqrt(0.5)),
}
#: the direction label of the payload at the body centre (distance 0)
CENTRE = "centre"
MAX_DURATION_S = 3600.0
MAX_SEED = 2**63 - 1
#: a grid's name, which names its default output folder (sweep-<name>)
NAME = re.compile(r"[A-Za-z0-9._-]{1,64}")


@dataclass(frozen=True)
class FlightSettings:
    """How one hover run is flown and measured; every run of a grid shares them (and their hash)."""

    payload_mass_kg: float = 1.0
    #: simulated flight from arming (take-off at t = 0), s
    duration_s: float = 40.0
    #: the hold is measured over the last ``hold_s`` seconds
    hold_s: float = 15.0
    takeoff_alt_m: float = 2.0
    #: how often the hold is sampled (sim time), Hz
    sample_hz: float = 50.0

    def digest(self) -> str:
        """A short hash of the settings: a finished run is reused only when it matches."""
        text = json.dumps(asdict(self), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class GraspSettings:
    """The grasp figure's flight: the adaptive vehicle grabs an object in hover, carries it, lets go."""

    enabled: bool = True
    mass_kg: float = 0.5
    at_m: tuple[float, float] = (0.0, 0.20)
    grab_s: float = 20.0
    release_s: float = 45.0
    duration_s: float = 65.0
    seed: int = 0
    takeoff_alt_m: float = 2.0
    #: samples of the time series (sim time), Hz
    sample_hz: float = 10.0

    def digest(self) -> str:
        text = json.dumps(asdict(self), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class RunKey:
    """One hover run of the grid."""

    variant: str
    direction: str  # one of DIRECTIONS, or CENTRE at distance 0
    distance_m: float
    seed: int

    @property
    def payload_at_m(self) -> tuple[float, float]:
        """The payload's position, body x and y (m)."""
        if self.direction == CENTRE:
            return (0.0, 0.0)
        ux, uy = DIRECTIONS[self.direction]
        return (self.distance_m * ux, self.distance_m * uy)

    @property
    def run_id(self) -> str:
        """A file name: variant, position in mm, seed (``morphing__x+0150_y+0000__seed2``)."""
        x_mm, y_mm = (round(1000 * v) for v in self.payload_at_m)
        return f"{self.variant}__x{x_mm:+05d}_y{y_mm:+05d}__seed{self.seed}"


def _default_grasp() -> GraspSettings:
    p = load_vehicle().payload
    return GraspSettings(mass_kg=p.grasp_mass_kg, at_m=(float(p.grasp_at_body_m[0]), float(p.grasp_at_body_m[1])))


@dataclass(frozen=True)
class HoverGrid:
    """A validated grid; the defaults are the paper's."""

    name: str = "paper-hover-grid"
    distances_m: tuple[float, ...] = (0.0, 0.05, 0.10, 0.15, 0.20)
    directions: tuple[str, ...] = ("+x", "+y", "diagonal")
    variants: tuple[str, ...] = ("fixed", "morphing-conventional", "morphing")
    seeds: tuple[int, ...] = (0, 1, 2)
    flight: FlightSettings = field(default_factory=FlightSettings)
    grasp: GraspSettings = field(default_factory=_default_grasp)

    def positions(self) -> list[tuple[str, float]]:
        """(direction, distance) of every distinct payload position: the centre once, then each direction."""
        out: list[tuple[str, float]] = []
        if any(d == 0.0 for d in self.distances_m):
            out.append((CENTRE, 0.0))
        out += [(c, d) for c in self.directions for d in self.distances_m if d > 0.0]
        return out

    def runs(self) -> list[RunKey]:
        """Every run: position by position, seed by seed, the variants side by side (so the runs that
        finish first are comparable, and the slower variants do not all come last)."""
        return [RunKey(v, c, d, s) for c, d in self.positions() for s in self.seeds for v in self.variants]


def _number_list(t: SpecTable, key: str, default: tuple[float, ...], *, ge: float, le: float) -> tuple[float, ...]:
    name = f"{t.name}.{key}"
    value = t.table.get(key, list(default))
    if not isinstance(value, list) or not value:
        raise SpecError(f"{name}: must be a non-empty list of numbers", field=name)
    out = tuple(check_number(f"{name}[{i}]", v, ge=ge, le=le, error=SpecError) for i, v in enumerate(value))
    if len(set(out)) != len(out):
        raise SpecError(f"{name}: holds a value twice", field=name)
    return out


def _choice_list(t: SpecTable, key: str, default: tuple[str, ...], choices: tuple[str, ...]) -> tuple[str, ...]:
    name = f"{t.name}.{key}"
    value = t.table.get(key, list(default))
    if not isinstance(value, list) or not value:
        raise SpecError(f"{name}: must be a non-empty list of {', '.join(choices)}", field=name)
    for i, v in enumerate(value):
        if v not in choices:
            raise SpecError(f"{name}[{i}]: must be one of {', '.join(choices)}, got {v!r}", field=f"{name}[{i}]")
    if len(set(value)) != len(value):
        raise SpecError(f"{name}: holds a value twice", field=name)
    return tuple(value)


def _seed_list(t: SpecTable, key: str, default: tuple[int, ...]) -> tuple[int, ...]:
    name = f"{t.name}.{key}"
    value = t.table.get(key, list(default))
    if not isinstance(value, list) or not value:
        raise SpecError(f"{name}: must be a non-empty list of seeds", field=name)
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= MAX_SEED:
            raise SpecError(f"{name}[{i}]: must be an integer in [0, 2^63), got {v!r}", field=f"{name}[{i}]")
    if len(set(value)) != len(value):
        raise SpecError(f"{name}: holds a value twice", field=name)
    return tuple(value)


def _flight(doc: dict[str, Any], mass_kg: float) -> FlightSettings:
    t = SpecTable(doc, "flight", {"duration_s", "hold_s", "takeoff_alt_m", "sample_hz"})
    d = FlightSettings()
    duration_s = t.num("duration_s", d.duration_s, gt=0.0, le=MAX_DURATION_S)
    hold_s = t.num("hold_s", d.hold_s, gt=0.0)
    if not hold_s < duration_s:
        raise SpecError(f"flight.hold_s: must be below flight.duration_s ({duration_s:g} s)", field="flight.hold_s")
    return FlightSettings(
        payload_mass_kg=mass_kg,
        duration_s=duration_s,
        hold_s=hold_s,
        takeoff_alt_m=t.num("takeoff_alt_m", d.takeoff_alt_m, gt=0.0, le=50.0),
        sample_hz=t.num("sample_hz", d.sample_hz, gt=0.0, le=1000.0),
    )


def _grasp(doc: dict[str, Any]) -> GraspSettings:
    keys = {"enabled", "mass_kg", "at_m", "grab_s", "release_s", "duration_s", "seed", "takeoff_alt_m", "sample_hz"}
    t = SpecTable(doc, "grasp", keys)
    d = _default_grasp()
    at = t.table.get("at_m", list(d.at_m))
    if not isinstance(at, list) or len(at) != 2:
        raise SpecError(f"grasp.at_m: must be [x, y] in m, got {at!r}", field="grasp.at_m")
    at_m = tuple(check_number(f"grasp.at_m[{i}]", v, ge=-1.0, le=1.0, error=SpecError) for i, v in enumerate(at))
    duration_s = t.num("duration_s", d.duration_s, gt=0.0, le=MAX_DURATION_S)
    grab_s = t.num("grab_s", d.grab_s, gt=0.0)
    release_s = t.num("release_s", d.release_s, gt=0.0)
    if not grab_s < release_s < duration_s:
        raise SpecError("grasp.release_s: must lie between grasp.grab_s and grasp.duration_s", field="grasp.release_s")
    return GraspSettings(
        enabled=t.flag("enabled", d.enabled),
        mass_kg=t.num("mass_kg", d.mass_kg, gt=0.0, le=10.0),
        at_m=(at_m[0], at_m[1]),
        grab_s=grab_s,
        release_s=release_s,
        duration_s=duration_s,
        seed=t.integer("seed", d.seed, ge=0, le=MAX_SEED),
        takeoff_alt_m=t.num("takeoff_alt_m", d.takeoff_alt_m, gt=0.0, le=50.0),
        sample_hz=t.num("sample_hz", d.sample_hz, gt=0.0, le=1000.0),
    )


def parse_grid(doc: dict[str, Any]) -> HoverGrid:
    """Validate a parsed TOML document into a :class:`HoverGrid` (SpecError naming the key)."""
    top = set(doc) - {"name", "payload", "runs", "flight", "grasp"}
    if top:
        key = sorted(top)[0]
        raise SpecError(f"{key}: unknown table or key (expected name, payload, runs, flight, grasp)", field=key)
    d = HoverGrid()
    name = doc.get("name", d.name)
    if not isinstance(name, str) or not NAME.fullmatch(name):
        raise SpecError(f"name: must be letters, digits, '.', '_' or '-' (a folder name), got {name!r}", field="name")
    payload = SpecTable(doc, "payload", {"mass_kg", "distances_m", "directions"})
    runs = SpecTable(doc, "runs", {"variants", "seeds"})
    mass_kg = payload.num("mass_kg", d.flight.payload_mass_kg, gt=0.0, le=10.0)
    return HoverGrid(
        name=name,
        distances_m=_number_list(payload, "distances_m", d.distances_m, ge=0.0, le=1.0),
        directions=_choice_list(payload, "directions", d.directions, tuple(DIRECTIONS)),
        variants=_choice_list(runs, "variants", d.variants, tuple(VARIANTS)),
        seeds=_seed_list(runs, "seeds", d.seeds),
        flight=_flight(doc, mass_kg),
        grasp=_grasp(doc),
    )


def load_grid(path: str | Path) -> HoverGrid:
    """Read and validate a grid spec file (SpecError: one line with the file and the key)."""
    p = Path(path)
    doc, _text = read_toml(p, "sweep spec")
    try:
        return parse_grid(doc)
    except SpecError as exc:
        raise SpecError(f"{p.name}: {exc}", field=exc.field) from None
