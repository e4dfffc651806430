"""Checked numbers: the one validator every command, spec file and connection string uses.

A number a user gives (a CLI option, a TOML field, a ``?key=value`` of a connection string) goes
through :func:`check_number`: it must be a real, finite number inside its bounds, else the error
(``UserError`` or a subclass) names the option and shows the value short, so even a 300-digit
input gives a one-line message. :func:`short` is that formatting, for any message that quotes a
number the user typed.
"""

from __future__ import annotations

import math
import re
from typing import Any

from bench.errors import UserError

#: the largest seed a command takes (numpy takes any non-negative integer; this bounds a typo)
MAX_SEED = 2**63 - 1


def short(value: Any) -> str:
    """A number as at most ~12 characters (``1e+300``, ``nan``, ``-0.5``); anything else as repr, cut."""
    if isinstance(value, bool):
        return repr(value)
    if isinstance(value, int) and abs(value) >= 10**12:
        return f"{float(value):.6g}" if abs(value) < 10**308 else "a number of over 300 digits"
    if isinstance(value, (int, float)):
        return f"{value:.6g}"
    return short_text(repr(value), 40)


def short_text(text: str, limit: int = 120) -> str:
    """``text`` for a one-line message: runs of more than 12 digits shortened, cut to ``limit``."""
    text = _DIGITS.sub(lambda m: f"{m.group()[:6]}...({len(m.group())} digits)", text)
    return text if len(text) <= limit else text[: limit - 3] + "..."


_DIGITS = re.compile(r"\d{13,}")


def check_number(
    name: str,
    value: Any,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    unit: str = "",
    error: type[UserError] = UserError,
) -> float:
    """``value`` as a finite float within the bounds, else ``error`` naming ``name`` (its ``field``).

    ``unit`` (e.g. ``"s"``) is quoted after the bounds in the message.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise error(f"{name}: must be a finite number, got {short(value)}", field=name)
    x = float(value) if not isinstance(value, int) or abs(value) < 10**308 else math.inf  # float() would overflow
    if not math.isfinite(x):
        raise error(f"{name}: must be a finite number, got {short(x)}", field=name)
    u = f" {unit}" if unit else ""
    for ok, relation, bound in (
        (gt is None or x > gt, ">", gt),
        (ge is None or x >= ge, ">=", ge),
        (lt is None or x < lt, "<", lt),
        (le is None or x <= le, "<=", le),
    ):
        if not ok:
            raise error(f"{name}: must be {relation} {short(bound)}{u}, got {short(x)}", field=name)
    return x


def check_int(
    name: str, value: Any, *, ge: int | None = None, le: int | None = None, error: type[UserError] = UserError
) -> int:
    """``value`` as an int within ``[ge, le]``, else ``error`` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise error(f"{name}: must be an integer, got {short(value)}", field=name)
    if (ge is not None and value < ge) or (le is not None and value > le):
        span = f"[{'' if ge is None else ge}, {'' if le is None else le}]"
        raise error(f"{name}: must be an integer in {span}, got {short(value)}", field=name)
    return value
