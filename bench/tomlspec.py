"""Reading TOML spec files with one-line errors that name the file and the field.

Shared by the vehicle spec (``bench.vehicles``), the arm calibration, the sweep spec and the
calibration store, so that every bad file fails the same way: ``<file>: <table.key>: <why>``.
Numbers in them are checked by :func:`bench.checks.check_number`.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

from bench.checks import check_number
from bench.errors import SpecError, UserError


def read_toml(
    path: str | Path, what: str, error: type[UserError] = SpecError, field: str | None = None
) -> tuple[dict[str, Any], str]:
    """Parse a TOML file; ``error`` (one line: the path and why) if it is missing, not UTF-8 or malformed."""
    p = Path(path)
    try:
        text = p.read_bytes().decode("utf-8")
    except IsADirectoryError:
        raise error(f"{p}: cannot read {what} (is a directory)", field=field) from None
    except OSError as exc:
        raise error(f"{p}: cannot read {what} ({exc.strerror or exc})", field=field) from None
    except UnicodeDecodeError as exc:
        raise error(f"{p}: {what} is not UTF-8 text (byte {exc.start})", field=field) from None
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{p}: not valid TOML ({exc})", field=field) from None


class SpecTable:
    """Typed, range-checked reads from one TOML table; every error names ``table.key``
    (the sweep specs of the stand and of the paper's grid read their tables through it)."""

    def __init__(self, doc: dict[str, Any], name: str, allowed: set[str]) -> None:
        table = doc.get(name, {})
        if not isinstance(table, dict):
            raise SpecError(f"{name}: must be a table [{name}]", field=name)
        unknown = set(table) - allowed
        if unknown:
            key = sorted(unknown)[0]
            raise SpecError(
                f"{name}.{key}: unknown key (expected one of {', '.join(sorted(allowed))})", field=f"{name}.{key}"
            )
        self.table, self.name = table, name

    def has(self, key: str) -> bool:
        return key in self.table

    def num(
        self,
        key: str,
        default: float | None = None,
        *,
        gt: float | None = None,
        ge: float | None = None,
        le: float | None = None,
    ) -> float:
        name = f"{self.name}.{key}"
        value = self.table.get(key, default)
        if value is None:
            raise SpecError(f"{name}: missing", field=name)
        return check_number(name, value, gt=gt, ge=ge, le=le, error=SpecError)

    def integer(self, key: str, default: int, *, ge: int, le: int) -> int:
        name = f"{self.name}.{key}"
        value = self.table.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int) or not ge <= value <= le:
            raise SpecError(f"{name}: must be an integer in [{ge}, {le}], got {value!r}", field=name)
        return value

    def flag(self, key: str, default: bool) -> bool:
        value = self.table.get(key, default)
        if not isinstance(value, bool):
            raise SpecError(f"{self.name}.{key}: must be true or false, got {value!r}", field=f"{self.name}.{key}")
        return value

    def choice(self, key: str, default: str, choices: tuple[str, ...]) -> str:
        value = self.table.get(key, default)
        if value not in choices:
            raise SpecError(
                f"{self.name}.{key}: must be one of {', '.join(choices)}, got {value!r}", field=f"{self.name}.{key}"
            )
        return str(value)

    def levels(self, key: str) -> tuple[float, ...]:
        name = f"{self.name}.{key}"
        value = self.table.get(key)
        if not isinstance(value, list) or not value:
            raise SpecError(f"{name}: must be a non-empty list of throttle values (us)", field=name)
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value):
            raise SpecError(f"{name}: must hold finite numbers, got {value!r}", field=name)
        return tuple(float(v) for v in value)
