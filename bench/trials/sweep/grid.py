"""The hover grid a sweep flies (TOML, ``bench sweep SPEC.toml``), validated with errors that name the key.

::

    grid = load_grid("sweeps/paper_hover_grid.toml")   # or HoverGrid() for the paper's grid
    for key in grid.runs(): ...

A spec has a top-level ``name`` and the tables ``[payload]`` (mass, distances, directions),
``[runs]`` (variants, solvers, gains, seeds), ``[flight]`` (take-off altitude, the hover and the hold measured at its
end) and ``[grasp]`` (the grasp figure's flight); every key is optional, the defaults are the paper's
grid (``sweeps/paper_hover_grid.toml`` spells them out). Unknown keys are errors.

Every flight of a grid is a :class:`~bench.trials.spec.TrialSpec`, the spec ``bench trial`` flies:
:attr:`HoverGrid.hover` is the hover every run shares (its payload mass, take-off, hover and hold),
:meth:`HoverGrid.spec_for` makes one run's (its variant, payload position and seed), and
:attr:`HoverGrid.grasp` is the grasp figure's flight. Numbers are checked against the trial spec's
own bounds (:data:`bench.trials.spec.FIELD_BOUNDS`, :data:`bench.bounds.FLIGHT_PAYLOAD`).

One run is a :class:`RunKey`: a variant (:mod:`bench.trials.variants`), the companion's solver
(``exact`` or ``paper``, eq 10 in the loop; a vehicle that does not morph flies one solver only:
it never solves), the firmware's rate-loop gain set (``bench``, ``bench-i50`` or ``px4``,
``bench.sim.vehicle.gain_sets``), a payload position and a seed. A distance of 0 is the same
position in every direction, so it is flown once: the paper's grid (0-20 cm in 5 cm steps on +x, +y
and the diagonal) has 13 positions; with the three vehicles, both solvers, both gain sets and three
seeds that is 13 x 3 x (1 + 2 + 2) x 3 = 585 runs (three gain sets: ``bench``, ``bench-i50``, ``px4``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bench.bounds import FLIGHT_PAYLOAD
from bench.checks import MAX_SEED, check_number
from bench.companion.decision import MORPHING_MODES, SOLVERS
from bench.errors import SpecError
from bench.sim.vehicle.gain_sets import GAIN_SETS
from bench.tomlspec import SpecTable, read_toml
from bench.trials.spec import FIELD_BOUNDS, TrialSpec, check_spec
from bench.trials.variants import PAPER_VARIANTS, VARIANTS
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
#: a grid's name, which names its default output folder (sweep-<name>)
NAME = re.compile(r"[A-Za-z0-9._-]{1,64}")


def run_spec(hover: TrialSpec, key: RunKey) -> TrialSpec:
    """The trial spec of the run ``key`` of a grid whose runs share ``hover``."""
    return dataclasses.replace(
        hover, vehicle=key.variant, solver=key.solver, gains=key.gains, seed=key.seed, payload_at_m=key.payload_at_m
    )


def spec_digest(spec: TrialSpec) -> str:
    """A short hash of a flight's spec: a finished run is reused only when its flight matches.

    The run's own variant, solver, gains, seed and payload position are left out: they are its key."""
    own = ("vehicle", "solver", "gains", "seed", "payload_at_m")
    shared = {k: v for k, v in spec.to_dict().items() if k not in own}
    return hashlib.sha256(json.dumps(shared, sort_keys=True).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class RunKey:
    """One hover run of the grid."""

    variant: str
    direction: str  # one of DIRECTIONS, or CENTRE at distance 0
    distance_m: float
    seed: int
    solver: str = "exact"
    gains: str = "bench"

    @property
    def payload_at_m(self) -> tuple[float, float]:
        """The payload's position, body x and y (m)."""
        if self.direction == CENTRE:
            return (0.0, 0.0)
        ux, uy = DIRECTIONS[self.direction]
        return (self.distance_m * ux, self.distance_m * uy)

    @property
    def run_id(self) -> str:
        """A file name: variant, position in mm, seed, then the solver and gains where they are not the
        defaults (``morphing__x+0150_y+0000__seed2``, ``morphing__x+0150_y+0000__seed2__paper__px4``)."""
        x_mm, y_mm = (round(1000 * v) for v in self.payload_at_m)
        extra = "".join(f"__{v}" for v, d in ((self.solver, "exact"), (self.gains, "bench")) if v != d)
        return f"{self.variant}__x{x_mm:+05d}_y{y_mm:+05d}__seed{self.seed}{extra}"


#: the paper grid's hover: 1 kg unknown to the firmware; 35 s at the hover point, the last 15 s measured.
#: Its tilt limit is the trial spec's widest (60 deg): the grid studies how each vehicle copes, so a
#: vehicle that tips over shows as a crash, not as a trial stopped early
PAPER_HOVER = TrialSpec(
    kind="hover", payload_mass_kg=1.0, takeoff_alt_m=2.0, hover_s=35.0, settle_hold_s=20.0, max_tilt_deg=60.0
)


def _default_grasp() -> TrialSpec:
    """The grasp figure's flight: the vehicle file's object, grabbed after 16 s of hover, carried 25 s."""
    p = load_vehicle().payload
    return TrialSpec(
        kind="grasp",
        vehicle="morphing",
        seed=0,
        pickup_mass_kg=p.grasp_mass_kg,
        pickup_at_m=(float(p.grasp_at_body_m[0]), float(p.grasp_at_body_m[1])),
        takeoff_alt_m=2.0,
        settle_s=16.0,
        carry_s=25.0,
        after_s=20.0,
    )


@dataclass(frozen=True)
class HoverGrid:
    """A validated grid; the defaults are the paper's."""

    name: str = "paper-hover-grid"
    distances_m: tuple[float, ...] = (0.0, 0.05, 0.10, 0.15, 0.20)
    directions: tuple[str, ...] = ("+x", "+y", "diagonal")
    variants: tuple[str, ...] = PAPER_VARIANTS
    solvers: tuple[str, ...] = SOLVERS
    gains: tuple[str, ...] = GAIN_SETS
    seeds: tuple[int, ...] = (0, 1, 2)
    #: the hover every run flies (its payload mass included); a run sets its variant, position and seed
    hover: TrialSpec = PAPER_HOVER
    grasp: TrialSpec = field(default_factory=_default_grasp)
    grasp_enabled: bool = True

    @property
    def hold_s(self) -> float:
        """How long the summary's hold is: the hover's last seconds."""
        return self.hover.hover_s - self.hover.settle_hold_s

    def spec_for(self, key: RunKey) -> TrialSpec:
        """The trial spec of one run."""
        return run_spec(self.hover, key)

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
        return [
            RunKey(v, c, d, s, solver, g)
            for c, d in self.positions()
            for s in self.seeds
            for g in self.gains
            for v in self.variants
            for solver in self.solvers_of(v)
        ]

    def solvers_of(self, variant: str) -> tuple[str, ...]:
        """The solvers ``variant`` flies: all of the grid's if it morphs, else the first (it never solves)."""
        return self.solvers if VARIANTS[variant].companion in MORPHING_MODES else self.solvers[:1]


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


def _num(t: SpecTable, key: str, default: float, spec_key: str | None = None) -> float:
    """``t.key`` within the trial spec's bounds for ``spec_key`` (default: the same name)."""
    lo, hi = FIELD_BOUNDS[spec_key or key]
    return t.num(key, default, ge=lo, le=hi)


def _hover(doc: dict[str, Any], mass_kg: float) -> TrialSpec:
    t = SpecTable(doc, "flight", {"takeoff_alt_m", "hover_s", "hold_s"})
    d = PAPER_HOVER
    hover_s = _num(t, "hover_s", d.hover_s)
    hold_s = t.num("hold_s", d.hover_s - d.settle_hold_s, gt=0.0)
    if not hold_s <= hover_s:
        raise SpecError(f"flight.hold_s: must be at most flight.hover_s ({hover_s:g} s)", field="flight.hold_s")
    return check_spec(
        dataclasses.replace(
            d,
            payload_mass_kg=mass_kg,
            takeoff_alt_m=_num(t, "takeoff_alt_m", d.takeoff_alt_m),
            hover_s=hover_s,
            settle_hold_s=hover_s - hold_s,
        )
    )


def _grasp(doc: dict[str, Any]) -> tuple[TrialSpec, bool]:
    keys = {"enabled", "mass_kg", "at_m", "settle_s", "carry_s", "after_s", "seed", "takeoff_alt_m"}
    t = SpecTable(doc, "grasp", keys)
    d = _default_grasp()
    spec = dataclasses.replace(
        d,
        pickup_mass_kg=FLIGHT_PAYLOAD.check_mass(
            "grasp.mass_kg", t.table.get("mass_kg", d.pickup_mass_kg), error=SpecError
        ),
        pickup_at_m=FLIGHT_PAYLOAD.check_at("grasp.at_m", t.table.get("at_m", list(d.pickup_at_m)), error=SpecError),
        settle_s=_num(t, "settle_s", d.settle_s),
        carry_s=_num(t, "carry_s", d.carry_s),
        after_s=_num(t, "after_s", d.after_s),
        seed=t.integer("seed", d.seed, ge=0, le=MAX_SEED),
        takeoff_alt_m=_num(t, "takeoff_alt_m", d.takeoff_alt_m),
    )
    return check_spec(spec), t.flag("enabled", True)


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
    runs = SpecTable(doc, "runs", {"variants", "solvers", "gains", "seeds"})
    mass_kg = FLIGHT_PAYLOAD.check_mass(
        "payload.mass_kg", payload.table.get("mass_kg", d.hover.payload_mass_kg), error=SpecError
    )
    if mass_kg <= 0:
        raise SpecError("payload.mass_kg: must be > 0 kg (a grid moves a payload about)", field="payload.mass_kg")
    grasp, grasp_enabled = _grasp(doc)
    grid = HoverGrid(
        name=name,
        distances_m=_number_list(payload, "distances_m", d.distances_m, ge=0.0, le=1.0),
        directions=_choice_list(payload, "directions", d.directions, tuple(DIRECTIONS)),
        variants=_choice_list(runs, "variants", d.variants, tuple(VARIANTS)),
        solvers=_choice_list(runs, "solvers", d.solvers, SOLVERS),
        gains=_choice_list(runs, "gains", d.gains, GAIN_SETS),
        seeds=_seed_list(runs, "seeds", d.seeds),
        hover=_hover(doc, mass_kg),
        grasp=grasp,
        grasp_enabled=grasp_enabled,
    )
    lim = FLIGHT_PAYLOAD.offset_max_m
    for direction, distance in grid.positions():  # every position inside the payload bounds
        x, y = RunKey(grid.variants[0], direction, distance, 0).payload_at_m
        if max(abs(x), abs(y)) > lim:
            raise SpecError(
                f"payload.distances_m: {distance:g} m along {direction} puts the payload at ({x:.3g}, {y:.3g}) m, "
                f"beyond +-{lim:g} m",
                field="payload.distances_m",
            )
    return grid


def load_grid(path: str | Path) -> HoverGrid:
    """Read and validate a grid spec file (SpecError: one line with the file and the key)."""
    p = Path(path)
    doc, _text = read_toml(p, "sweep spec")
    try:
        return parse_grid(doc)
    except SpecError as exc:
        raise SpecError(f"{p.name}: {exc}", field=exc.field) from None
