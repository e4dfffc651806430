"""Where log records go: the bench's own lines on the terminal, the libraries' to a log file.

The bench speaks to its user through its own lines (progress, tables, ``error: ...``) and, for
what it warns of, through the ``bench.*`` loggers. Libraries log too: MAVSDK's C++ core
(``[12:00:00|Debug] MAVLink: info: Armed``, routed to the ``mavsdk`` logger by
:func:`bench.devices.vehicle.hw.route_mavsdk_log`), pymavlink, uvicorn, asyncio. Mixed into the
bench's lines they are noise, so by default:

* ``bench.*`` records at WARNING and above: on stderr, as the bench's own lines (the message alone);
* every record at INFO and above, the libraries' included: appended to the log file,
  ``$BENCH_LOG`` or else ``$XDG_STATE_HOME/bench/bench.log`` (``~/.local/state/bench/bench.log``),
  made on the first record, never a colour code in it.

``bench --verbose`` adds every record at DEBUG and above to stderr as well, each tagged with its
logger's name. A log file that cannot be written is skipped in silence: logging never stops a
command, nor prints a traceback of its own.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
from pathlib import Path

LOG_ENV = "BENCH_LOG"
#: the loggers whose warnings are the bench's own lines
OWN = "bench"


def log_path() -> Path:
    """The log file: ``$BENCH_LOG``, else the XDG state folder's ``bench/bench.log``."""
    if os.environ.get(LOG_ENV):
        return Path(os.environ[LOG_ENV]).expanduser()
    state = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(state) / "bench" / "bench.log"


class _Stderr(logging.StreamHandler):  # type: ignore[type-arg]
    """stderr as it is when the record is emitted (a test runner swaps it), never a logging traceback."""

    def emit(self, record: logging.LogRecord) -> None:
        self.stream = sys.stderr  # not setStream(): it flushes the old stream, which may be closed
        super().emit(record)

    def handleError(self, record: logging.LogRecord) -> None:
        pass


class _LogFile(logging.FileHandler):
    """The log file, its folder made when the first record comes; a file it cannot write is skipped."""

    def _open(self):  # type: ignore[no-untyped-def]
        Path(self.baseFilename).parent.mkdir(parents=True, exist_ok=True)
        return super()._open()

    def emit(self, record: logging.LogRecord) -> None:
        with contextlib.suppress(OSError):
            super().emit(record)

    def handleError(self, record: logging.LogRecord) -> None:
        pass


class _OwnWarnings(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        own = record.name == OWN or record.name.startswith(OWN + ".")
        return own and record.levelno >= logging.WARNING


def setup(verbose: bool = False) -> None:
    """Install the bench's handlers on the root logger, replacing any it installed before."""
    root = logging.getLogger()
    for h in [h for h in root.handlers if getattr(h, "bench", False)]:
        root.removeHandler(h)
        h.close()
    console = _Stderr()
    if verbose:
        console.setLevel(logging.DEBUG)
        console.setFormatter(logging.Formatter("[%(name)s] %(levelname)s: %(message)s"))
    else:
        console.addFilter(_OwnWarnings())
        console.setFormatter(logging.Formatter("%(message)s"))
    logfile = _LogFile(log_path(), delay=True, encoding="utf-8")
    logfile.setLevel(logging.INFO)
    logfile.setFormatter(logging.Formatter("%(asctime)s %(process)d %(name)s %(levelname)s: %(message)s"))
    for h in (console, logfile):
        setattr(h, "bench", True)  # noqa: B010 - the mark the next setup() removes by
        root.addHandler(h)
    root.setLevel(logging.DEBUG if verbose else logging.INFO)
