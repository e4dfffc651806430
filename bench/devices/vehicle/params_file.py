"""QGroundControl / PX4 ``.params`` files: read, write and compare.

The format QGC saves and loads::

    # Onboard parameters for Vehicle 1
    #
    # Vehicle-Id Component-Id Name Value Type
    1	1	CA_AIRFRAME	0	6
    1	1	CA_ROTOR0_PX	0.15475	9

``#`` lines are comments; each row is tab-separated vehicle id, component id, name (at most 16
characters), value and MAV_PARAM_TYPE (6 INT32, 9 REAL32). Only component 1 (the autopilot)
rows are kept; rows of other components (a camera, a gimbal) are skipped. A malformed file
raises :class:`bench.errors.ParamError` naming the file and line.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from enum import Enum
from pathlib import Path

from bench.devices.vehicle import param_codec
from bench.errors import ParamError
from bench.files import write_text_atomic

HEADER = "# Vehicle-Id Component-Id Name Value Type"
#: MAVLink's param_id is 16 bytes
MAX_NAME_LEN = 16
_NAME_RE = re.compile(r"^[A-Za-z0-9_]{1,16}$")
AUTOPILOT_COMPONENT = 1


@dataclass(frozen=True)
class ParamEntry:
    """One parameter: name, value (an integral float for INT32) and MAV_PARAM_TYPE."""

    name: str
    value: float
    type: int

    def formatted_value(self) -> str:
        """The value as a .params file writes it (shortest float32 round trip for REAL32)."""
        return format_value(self.value, self.type)


class DiffKind(Enum):
    CHANGED = "changed"
    TYPE = "type differs"
    MISSING = "missing"  # in the reference, not in the other set
    EXTRA = "extra"  # in the other set, not in the reference


@dataclass(frozen=True)
class ParamDiff:
    """One difference between a reference parameter set and another one."""

    name: str
    kind: DiffKind
    reference: ParamEntry | None
    other: ParamEntry | None


def format_value(value: float, param_type: int) -> str:
    """``value`` as text: an integer for INT32, the shortest text that survives float32 for REAL32."""
    if param_type == param_codec.INT32:
        return str(int(value))
    for digits in range(1, 10):
        shortest = float(f"{value:.{digits}g}")
        if param_codec.same_value(shortest, value, param_codec.REAL32):
            return repr(shortest)
    return repr(float(value))


def check_name(name: str) -> None:
    """Raise :class:`ParamError` unless ``name`` is a valid PX4 parameter name."""
    if not _NAME_RE.match(name):
        raise ParamError(f"bad parameter name {name!r}: 1-{MAX_NAME_LEN} characters of A-Z, 0-9, _")


def make_entry(name: str, value: float, param_type: int) -> ParamEntry:
    """A validated :class:`ParamEntry` (name, value in range for its type)."""
    check_name(name)
    if param_type not in param_codec.SUPPORTED_TYPES:
        raise ParamError(f"{name}: type {param_type} is not 6 (INT32) or 9 (REAL32)")
    if not param_codec.is_valid_value(value, param_type):
        raise ParamError(f"{name}: value {value!r} is not a valid {param_codec.TYPE_NAMES[param_type]}")
    return ParamEntry(name, float(value), param_type)


def parse_params(text: str, source: str = "<text>") -> list[ParamEntry]:
    """Parse the text of a .params file into entries in file order (component 1 rows only)."""
    entries: list[ParamEntry] = []
    seen: set[str] = set()
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        fields = line.split("\t") if "\t" in line else line.split()
        fields = [f.strip() for f in fields]
        where = f"{source}:{lineno}"
        if len(fields) != 5:
            raise ParamError(
                f"{where}: expected 5 tab-separated fields (vehicle, component, name, value, type), got {len(fields)}"
            )
        vehicle_id, component_id, name, value_text, type_text = fields
        try:
            int(vehicle_id)
            component = int(component_id)
            param_type = int(type_text)
        except ValueError:
            raise ParamError(f"{where}: vehicle id, component id and type must be integers") from None
        if component != AUTOPILOT_COMPONENT:
            continue
        try:
            value = float(value_text)
        except ValueError:
            raise ParamError(f"{where}: {name}: value {value_text!r} is not a number") from None
        if param_type == param_codec.INT32 and math.isfinite(value) and value != int(value):
            raise ParamError(f"{where}: {name}: INT32 value {value_text!r} is not an integer")
        try:
            entry = make_entry(name, value, param_type)
        except ParamError as exc:
            raise ParamError(f"{where}: {exc}") from None
        if name in seen:
            raise ParamError(f"{where}: {name} appears twice")
        seen.add(name)
        entries.append(entry)
    return entries


def read_params(path: str | Path) -> list[ParamEntry]:
    """Read a .params file; a missing, unreadable or malformed file raises :class:`ParamError`."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ParamError(f"{p}: cannot read parameter file ({getattr(exc, 'strerror', None) or exc})") from None
    entries = parse_params(text, source=str(p))
    if not entries:
        raise ParamError(f"{p}: no parameters for component {AUTOPILOT_COMPONENT} in the file")
    return entries


def format_params(entries: Iterable[ParamEntry], *, comment: Sequence[str] = (), vehicle_id: int = 1) -> str:
    """The .params text for ``entries`` (in the order given), with ``comment`` lines on top."""
    lines = [f"# {c}".rstrip() for c in comment]
    lines += ["#", HEADER] if lines else [HEADER]
    lines += [f"{vehicle_id}\t{AUTOPILOT_COMPONENT}\t{e.name}\t{e.formatted_value()}\t{e.type}" for e in entries]
    return "\n".join(lines) + "\n"


def write_params(path: str | Path, entries: Iterable[ParamEntry], *, comment: Sequence[str] = ()) -> None:
    """Write ``entries`` as a .params file (a write error raises :class:`ParamError`)."""
    write_text_atomic(path, format_params(entries, comment=comment), ParamError, "parameter file")


def diff_params(reference: Sequence[ParamEntry], other: Sequence[ParamEntry]) -> list[ParamDiff]:
    """Differences of ``other`` from ``reference``: changed values and types first, then missing, extra.

    Values compare as the vehicle stores them (float32 for REAL32), so a value that only differs
    in digits float32 cannot hold is not a difference.
    """
    ref = {e.name: e for e in reference}
    oth = {e.name: e for e in other}
    changed, missing = [], []
    for name, r in ref.items():
        o = oth.get(name)
        if o is None:
            missing.append(ParamDiff(name, DiffKind.MISSING, r, None))
        elif o.type != r.type:
            changed.append(ParamDiff(name, DiffKind.TYPE, r, o))
        elif not param_codec.same_value(r.value, o.value, r.type):
            changed.append(ParamDiff(name, DiffKind.CHANGED, r, o))
    extra = [ParamDiff(name, DiffKind.EXTRA, None, o) for name, o in oth.items() if name not in ref]
    return changed + missing + extra
