"""Reading TOML spec files with one-line errors that name the file and the field.

Shared by the vehicle spec (``bench.vehicles``), the arm calibration, the sweep spec and the
calibration store, so that every bad file fails the same way: ``<file>: <table.key>: <why>``.
Numbers in them are checked by :func:`bench.checks.check_number`.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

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
