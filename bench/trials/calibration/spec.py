"""Sweep specs (TOML): what a calibration run does, validated with errors that name the field.

::

    spec = load_sweep_spec("sweeps/default.toml")
    for step in spec.schedule(): ...

A spec has a top-level ``name`` and the tables ``[stream]``, ``[steps]`` (or ``[ramp]``),
``[timing]``, ``[tare]``, ``[plateau]``, ``[fit]`` and ``[limits]``; see ``sweeps/default.toml``
for every field with its unit. Unknown keys are errors (a typo must not silently fall back to a
default). All times are stand time, seconds.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from bench.devices.stand.base import LIMIT_RANGES, THROTTLE_MAX_US, THROTTLE_MIN_US, SafetyLimits
from bench.devices.stand.protocol import MAX_STREAM_HZ
from bench.errors import SpecError
from bench.tomlspec import SpecTable, read_toml

DIRECTIONS = ("up", "down", "up-down")
#: the longest any one wait of a step may be (settle, average, cooldown, spin-down), stand seconds:
#: ten minutes is far past any rotor's settling; a bigger number is a typo that would hold the
#: motor running for hours
MAX_STEP_TIME_S = 600.0
#: thrusts in a spec (spread, fit cut-off) are bounded by the stand's thrust ceiling
MAX_THRUST_N = LIMIT_RANGES["thrust_n_max"][1]
MODES = ("steps", "ramp")


@dataclass(frozen=True)
class Step:
    """One throttle step of the schedule."""

    index: int  # position in the schedule of one repeat, from 0
    repeat: int
    direction: str  # "up" or "down"
    throttle_us: float


@dataclass(frozen=True)
class RampSpec:
    """A continuous ramp from ``start_us`` to ``stop_us``, binned into ``bin_us``-wide plateaus."""

    start_us: float
    stop_us: float
    rate_us_per_s: float
    bin_us: float


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep spec; every time is stand time in seconds."""

    name: str
    rate_hz: int
    mode: str
    throttle_us: tuple[float, ...]  # steps mode: the step levels, ascending
    direction: str
    repeats: int
    ramp: RampSpec | None
    slew_us_per_s: float
    settle_s: float
    average_s: float
    max_settle_s: float
    cooldown_s: float
    cooldown_throttle_us: float
    tare_initial: bool
    retare_between_steps: bool
    spin_down_s: float
    max_thrust_std_n: float
    max_thrust_std_rel: float
    min_thrust_n: float
    watchdog_s: float
    limits: SafetyLimits = field(default_factory=SafetyLimits)
    source_text: str = ""

    def schedule(self) -> list[Step]:
        """The steps in order, over all repeats (steps mode; empty for a ramp)."""
        if self.mode != "steps":
            return []
        up = list(self.throttle_us)
        if self.direction == "up":
            legs = [("up", up)]
        elif self.direction == "down":
            legs = [("down", up[::-1])]
        else:
            legs = [("up", up), ("down", up[-2::-1])]
        steps = []
        for repeat in range(self.repeats):
            index = 0
            for direction, levels in legs:
                for level in levels:
                    steps.append(Step(index, repeat, direction, level))
                    index += 1
        return steps

    def as_dict(self) -> dict[str, Any]:
        """Plain values (for records and recording metadata)."""
        d = asdict(self)
        d.pop("source_text")
        return d


def _throttle_ok(value: float, name: str, limits: SafetyLimits) -> None:
    if not THROTTLE_MIN_US <= value <= limits.throttle_us_max:
        raise SpecError(
            f"{name}: {value:g} us outside [{THROTTLE_MIN_US}, {limits.throttle_us_max:g}] (limits.throttle_us_max)",
            field=name,
        )


def _limits(doc: dict[str, Any]) -> tuple[SafetyLimits, float]:
    names = {
        "current_a_max",
        "voltage_v_min",
        "voltage_v_max",
        "thrust_n_max",
        "rpm_max",
        "motor_temp_c_max",
        "throttle_us_max",
        "watchdog_s",
    }
    t = SpecTable(doc, "limits", names)
    d = SafetyLimits()
    # each value a finite number here; its hard range (LIMIT_RANGES) is SafetyLimits' own check
    limits = SafetyLimits(**{f: t.num(f, getattr(d, f)) for f in sorted(names - {"watchdog_s"})})
    return limits, t.num("watchdog_s", 1.0, ge=0.05, le=10.0)


def parse_sweep_spec(doc: dict[str, Any], source_text: str = "") -> SweepSpec:
    """Validate a parsed TOML document into a :class:`SweepSpec`."""
    top = set(doc) - {"name", "stream", "steps", "ramp", "timing", "tare", "plateau", "fit", "limits"}
    if top:
        key = sorted(top)[0]
        raise SpecError(f"{key}: unknown table or key", field=key)
    name = doc.get("name", "sweep")
    if not isinstance(name, str) or not name:
        raise SpecError(f"name: must be a non-empty string, got {name!r}", field="name")
    limits, watchdog_s = _limits(doc)
    stream = SpecTable(doc, "stream", {"rate_hz"})
    timing = SpecTable(
        doc, "timing", {"slew_us_per_s", "settle_s", "average_s", "max_settle_s", "cooldown_s", "cooldown_throttle_us"}
    )
    tare = SpecTable(doc, "tare", {"initial", "between_steps", "spin_down_s"})
    plateau = SpecTable(doc, "plateau", {"max_thrust_std_n", "max_thrust_std_rel"})
    fit = SpecTable(doc, "fit", {"min_thrust_n"})
    steps = SpecTable(doc, "steps", {"throttle_us", "start_us", "stop_us", "step_us", "direction", "repeats"})

    mode = "ramp" if "ramp" in doc else "steps"
    if mode == "ramp" and "steps" in doc:
        raise SpecError("ramp: give either [steps] or [ramp], not both", field="ramp")
    levels: tuple[float, ...] = ()
    ramp = None
    if mode == "steps":
        if steps.has("throttle_us"):
            if steps.has("start_us") or steps.has("stop_us") or steps.has("step_us"):
                raise SpecError(
                    "steps.throttle_us: give a list or start_us/stop_us/step_us, not both", field="steps.throttle_us"
                )
            levels = steps.levels("throttle_us")
            if list(levels) != sorted(set(levels)):
                raise SpecError("steps.throttle_us: must be strictly ascending", field="steps.throttle_us")
        elif not steps.has("start_us"):
            raise SpecError(
                "steps.throttle_us: missing (give a list of levels, or start_us/stop_us/step_us, or a [ramp])",
                field="steps.throttle_us",
            )
        else:
            start = steps.num("start_us", ge=THROTTLE_MIN_US, le=THROTTLE_MAX_US)
            stop = steps.num("stop_us", ge=THROTTLE_MIN_US, le=THROTTLE_MAX_US)
            step = steps.num("step_us", gt=0, le=THROTTLE_MAX_US - THROTTLE_MIN_US)
            if stop < start:
                raise SpecError("steps.stop_us: must be >= steps.start_us", field="steps.stop_us")
            count = math.floor((stop - start) / step + 1e-9) + 1
            if count > 1000:
                raise SpecError(f"steps.step_us: {count} steps is too many (max 1000)", field="steps.step_us")
            levels = tuple(start + i * step for i in range(count))
        for i, level in enumerate(levels):
            _throttle_ok(level, f"steps.throttle_us[{i}]", limits)
        direction = steps.choice("direction", "up", DIRECTIONS)
        repeats = steps.integer("repeats", 1, ge=1, le=100)
    else:
        r = SpecTable(doc, "ramp", {"start_us", "stop_us", "rate_us_per_s", "bin_us", "direction", "repeats"})
        ramp = RampSpec(
            r.num("start_us"), r.num("stop_us"), r.num("rate_us_per_s", gt=0, le=1000), r.num("bin_us", 25.0, gt=0)
        )
        _throttle_ok(ramp.start_us, "ramp.start_us", limits)
        _throttle_ok(ramp.stop_us, "ramp.stop_us", limits)
        if not ramp.stop_us > ramp.start_us:
            raise SpecError("ramp.stop_us: must be > ramp.start_us", field="ramp.stop_us")
        direction = r.choice("direction", "up", DIRECTIONS)
        repeats = r.integer("repeats", 1, ge=1, le=100)

    slew = timing.num("slew_us_per_s", 500.0, gt=0, le=10000)
    settle_s = timing.num("settle_s", 1.0, ge=0, le=MAX_STEP_TIME_S)
    average_s = timing.num("average_s", 2.0, gt=0, le=MAX_STEP_TIME_S)
    max_settle_s = timing.num(
        "max_settle_s", settle_s + 3 * average_s, ge=settle_s + average_s, le=settle_s + 3 * MAX_STEP_TIME_S
    )
    cooldown_throttle = timing.num("cooldown_throttle_us", THROTTLE_MIN_US)
    _throttle_ok(cooldown_throttle, "timing.cooldown_throttle_us", limits)
    spec = SweepSpec(
        name=name,
        rate_hz=stream.integer("rate_hz", 200, ge=1, le=MAX_STREAM_HZ),
        mode=mode,
        throttle_us=levels,
        direction=direction,
        repeats=repeats,
        ramp=ramp,
        slew_us_per_s=slew,
        settle_s=settle_s,
        average_s=average_s,
        max_settle_s=max_settle_s,
        cooldown_s=timing.num("cooldown_s", 0.0, ge=0, le=MAX_STEP_TIME_S),
        cooldown_throttle_us=cooldown_throttle,
        tare_initial=tare.flag("initial", True),
        retare_between_steps=tare.flag("between_steps", False),
        spin_down_s=tare.num("spin_down_s", 1.0, ge=0.1, le=MAX_STEP_TIME_S),
        max_thrust_std_n=plateau.num("max_thrust_std_n", 0.3, gt=0, le=MAX_THRUST_N),
        max_thrust_std_rel=plateau.num("max_thrust_std_rel", 0.02, ge=0, le=1.0),
        min_thrust_n=fit.num("min_thrust_n", 1.5, ge=0, le=MAX_THRUST_N),
        watchdog_s=watchdog_s,
        limits=limits,
        source_text=source_text,
    )
    if spec.average_s * spec.rate_hz < 5:
        raise SpecError(
            f"timing.average_s: {spec.average_s:g} s at {spec.rate_hz} Hz averages fewer than 5 samples",
            field="timing.average_s",
        )
    return spec


def load_sweep_spec(path: str | Path) -> SweepSpec:
    """Load and validate a sweep TOML file; ``SpecError`` names the file and the field."""
    p = Path(path)
    doc, text = read_toml(p, "sweep spec", field="spec")
    try:
        return parse_sweep_spec(doc, text)
    except SpecError as exc:
        raise SpecError(f"{p.name}: {exc}", field=exc.field) from None


#: the attachment of a sweep recording that holds the spec it ran (bench.trials.calibration.calibrate)
SPEC_ATTACHMENT = "sweep.toml"


def recorded_sweep_spec(recording_path: str | Path) -> SweepSpec | None:
    """The sweep spec a stand recording ran (its ``sweep.toml`` attachment), or None if it has none."""
    from bench.telemetry.reader import open_recording

    attached = open_recording(recording_path).attachments.get(SPEC_ATTACHMENT)
    if attached is None:
        return None
    try:
        text = attached[1].decode("utf-8")
        return parse_sweep_spec(tomllib.loads(text), text)
    except (UnicodeDecodeError, tomllib.TOMLDecodeError, SpecError) as exc:
        raise SpecError(f"{recording_path}: its {SPEC_ATTACHMENT} does not load ({exc})", field="recording") from None


def spec_differences(a: SweepSpec, b: SweepSpec) -> list[str]:
    """The fields (``as_dict`` names, ``limits.*`` for the limits) in which two specs differ."""
    da, db = a.as_dict(), b.as_dict()
    out = []
    for key in da:
        if isinstance(da[key], dict) and isinstance(db.get(key), dict):
            out += [f"{key}.{k}" for k in da[key] if da[key][k] != db[key].get(k)]
        elif da[key] != db.get(key):
            out.append(key)
    return out
