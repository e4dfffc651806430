"""One service per data folder: ``DATA/service.lock``, held for the service's life.

``bench serve`` takes the lock before it touches anything in the folder (before the history marks
a job ``interrupted``, before any device is opened): an exclusive ``flock`` on the file, which the
kernel releases when the process ends however it ends, so a lock left by a killed service is
stale by construction and simply taken over (a service that ends in order empties the file, so a
file still naming a holder that no longer holds it was left by a killed one, and is said so). The
file says who holds it (pid, host, port, since
when); a second service on the same folder is refused in one line naming that owner
(:class:`DataFolderInUse`, exit status 2), and the first one's jobs are untouched.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import fcntl
import json
import os
from collections.abc import Iterator
from pathlib import Path

from bench.errors import UserError

LOCK_NAME = "service.lock"


class DataFolderInUse(UserError):
    """Another ``bench serve`` owns the data folder."""


def owner_of(path: Path) -> str:
    """Who the lock file says holds it, in words (``pid 1234, http://127.0.0.1:8000, since ...``)."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        host = str(doc.get("host", "?"))
        shown = f"[{host}]" if ":" in host else host
        return f"pid {int(doc['pid'])}, http://{shown}:{int(doc['port'])}/, since {doc.get('since', '?')}"
    except (OSError, ValueError, KeyError, TypeError):
        return "a process that has not yet said who it is"


@contextlib.contextmanager
def data_lock(data: Path, *, host: str, port: int) -> Iterator[str | None]:
    """Hold ``data``'s lock while the block runs; :class:`DataFolderInUse` naming the owner when another
    process holds it. A stale lock (its holder is gone) is taken over and rewritten: the block gets
    who held it then (None when nobody did)."""
    path = data / LOCK_NAME
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise UserError(f"--data {data}: cannot make its lock file ({exc.strerror or exc})", field="data") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise DataFolderInUse(
                f"--data {data} is in use by another bench serve ({owner_of(path)}); stop it, or give another --data",
                field="data",
            ) from None
        stale = owner_of(path) if os.fstat(fd).st_size else None
        since = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds").replace("+00:00", "Z")
        doc = json.dumps({"pid": os.getpid(), "host": host, "port": port, "since": since}) + "\n"
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, doc.encode(), 0)
        except OSError as exc:
            why = exc.strerror or exc
            raise UserError(f"--data {data}: cannot write its lock file ({why})", field="data") from None
        try:
            yield stale
        finally:
            with contextlib.suppress(OSError):
                os.ftruncate(fd, 0)  # released in order: what a later start finds written was left by a killed one
    finally:
        os.close(fd)  # releases the flock; the file stays (removing it would race a newcomer's open)
