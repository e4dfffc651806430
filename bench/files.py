"""Files written whole or not at all: a temporary file beside the target, renamed over it at the end.

A command that fails (bad input, Ctrl-C, a full disk) must not leave a half-written record,
parameter file or recording where the user expects a good one: :func:`write_text_atomic` and
:func:`atomic_output` write ``.<name>.<pid>.<random>.tmp`` in the same folder (created exclusively,
so two threads or processes writing the same target never share one) and ``os.replace`` it: the
last writer wins whole, none fails for another's temporary file.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

from bench.errors import UserError


def _temporary(path: Path) -> Path:
    """A name beside ``path`` no other writer uses: the process id and 64 random bits."""
    return path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(8)}.tmp")


def write_text_atomic(path: str | Path, text: str, error: type[UserError] = UserError, what: str = "") -> None:
    """Write ``text`` to ``path`` whole or not at all; ``error`` (one line) if it cannot be written."""
    with atomic_output(path, error, what) as f:
        f.write(text.encode("utf-8"))


@contextlib.contextmanager
def atomic_output(path: str | Path, error: type[UserError] = UserError, what: str = "") -> Iterator[BinaryIO]:
    """A binary file that becomes ``path`` when the block ends without an exception (else it is removed)."""
    target = Path(path)
    tmp = _temporary(target)
    label = f"{what} " if what else ""
    try:
        f = open(tmp, "xb")  # noqa: SIM115 - closed below, before the rename; "x": never another writer's file
    except OSError as exc:
        raise error(f"{target}: cannot write {label}({exc.strerror or exc})", field="output") from None
    try:
        with f:
            yield f
        os.replace(tmp, target)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise error(f"{target}: cannot write {label}({exc.strerror or exc})", field="output") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
