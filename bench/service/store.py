"""The job history in SQLite through SQLAlchemy 2: every job's request, state, progress and result.

The file is ``DATA/jobs.sqlite``. Its schema carries a version (SQLite's ``user_version``) and
:data:`MIGRATIONS` brings an older file up to :data:`SCHEMA_VERSION` at start; a file newer than
this code is refused rather than guessed at, and so is a file that is not a job history (damaged,
or empty: 0 bytes), in one line naming it (``bench serve --new-history`` keeps such a file aside and
starts anew). At start, the jobs a previous service left ``queued`` or ``running`` (it was killed,
or the machine lost power) are marked ``interrupted``, finished when they were last known alive
(``alive_utc``, written with every change of the job): the history says what happened to them.

A failed read or write (a full disk, a damaged page) is a :class:`HistoryError`, one line, never a
traceback. Job ids never repeat: a new id is above every id the file has held and above
``id_floor`` (the highest id the data folder's files carry, so a new history never reuses the name
of an old recording). What the file holds is JSON and text SQLite can store: a string that UTF-8
cannot carry (a lone surrogate) in an old row is shown escaped, never a 500.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import math
import sqlite3
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, Float, Integer, String, Text, create_engine, event, func, select, text, update
from sqlalchemy.exc import SQLAlchemyError
from sqlalchemy.orm import DeclarativeBase, Mapped, Session, mapped_column

from bench.errors import UserError

#: a job's states; all but the first two are final. ``aborted``: a safety abort ended it (a trial
#: landed early, a stand sweep tripped); ``stopped``: the e-stop; ``cancelled``: asked to stop.
STATES = ("queued", "running", "succeeded", "failed", "aborted", "cancelled", "stopped", "interrupted")
FINAL = frozenset(STATES[2:])


#: the first bytes of every SQLite database file
SQLITE_MAGIC = b"SQLite format 3\x00"


class HistoryError(UserError):
    """The job history cannot be read or written: a damaged or foreign file, a full disk."""


class Base(DeclarativeBase):
    pass


class JobRow(Base):
    __tablename__ = "jobs"

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    kind: Mapped[str] = mapped_column(String(32))
    device: Mapped[str] = mapped_column(String(32), index=True)
    status: Mapped[str] = mapped_column(String(16), index=True)
    created_utc: Mapped[str] = mapped_column(String(32))
    started_utc: Mapped[str | None] = mapped_column(String(32), nullable=True)
    finished_utc: Mapped[str | None] = mapped_column(String(32), nullable=True)
    request_json: Mapped[str] = mapped_column(Text, default="{}")
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    message: Mapped[str] = mapped_column(Text, default="")
    result_json: Mapped[str | None] = mapped_column(Text, nullable=True)
    error: Mapped[str | None] = mapped_column(Text, nullable=True)
    recording: Mapped[str | None] = mapped_column(Text, nullable=True)
    #: the last time the job was known alive: its last write (progress at most once a second)
    alive_utc: Mapped[str | None] = mapped_column(String(32), nullable=True)


def _v1(conn: Any) -> None:
    Base.metadata.create_all(conn)


def _v2(conn: Any) -> None:
    """``alive_utc``: when an interrupted job was last known alive (a v1 file lacks it)."""
    columns = {row[1] for row in conn.execute(text("PRAGMA table_info(jobs)"))}
    if "alive_utc" not in columns:
        conn.execute(text("ALTER TABLE jobs ADD COLUMN alive_utc VARCHAR(32)"))


#: each entry brings the file from its index's version to the next one
MIGRATIONS: list[Callable[[Any], None]] = [_v1, _v2]
SCHEMA_VERSION = len(MIGRATIONS)


def now_utc() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def job_dict(row: JobRow) -> dict[str, Any]:
    """A row as the API shows it; what an old row holds that JSON cannot carry is shown escaped."""
    status = row.status if row.status in STATES else "failed"
    return {
        "id": row.id,
        "kind": shown(row.kind),
        "device": shown(row.device),
        "status": status,
        "created_utc": shown(row.created_utc),
        "started_utc": shown(row.started_utc),
        "finished_utc": shown(row.finished_utc),
        "request": _loaded(row.request_json, {}),
        "progress": row.progress if isinstance(row.progress, float) and math.isfinite(row.progress) else 0.0,
        "message": shown(row.message) or "",
        "result": _loaded(row.result_json, None),
        "error": shown(row.error),
        "recording": shown(row.recording),
    }


def _loaded(doc: str | bytes | None, empty: Any) -> Any:
    """A JSON column as the API shows it: its value with every string :func:`shown`; a column that is
    not JSON says so."""
    if not doc:
        return empty
    doc = shown(doc)
    try:
        value = json.loads(doc)
    except (TypeError, ValueError):
        return {"damaged": "this column of the history is not JSON"}
    return shown(value)


def shown(value: Any) -> Any:
    """``value`` with every string as UTF-8 can carry it (a lone surrogate becomes ``\\ud800``; bytes
    where text belongs, as a damaged file may hold, are decoded with the same escapes)."""
    if isinstance(value, bytes):
        return value.decode("utf-8", "backslashreplace")
    if isinstance(value, str):
        try:
            value.encode("utf-8")
        except UnicodeEncodeError:
            return value.encode("utf-8", "backslashreplace").decode("utf-8")
        return value
    if isinstance(value, dict):
        return {shown(str(k)): shown(v) for k, v in value.items()}
    if isinstance(value, list):
        return [shown(v) for v in value]
    return value


def check_storable(value: Any, field: str = "") -> None:
    """:class:`~bench.errors.UserError` naming the field when a string in ``value`` (a request: dicts,
    lists, strings, numbers) cannot be stored and shown as it was given: a lone surrogate (UTF-8
    cannot carry it), NUL or another control character (a tab and a newline are text)."""
    if isinstance(value, str):
        bad = next((c for c in value if _unstorable(c)), None)
        if bad is not None:
            what = "a lone surrogate" if 0xD800 <= ord(bad) <= 0xDFFF else "a control character"
            raise UserError(
                f"{field or 'body'}: {what} (U+{ord(bad):04X}) cannot be stored; use plain text",
                field=field or None,
            )
    elif isinstance(value, dict):
        for k, v in value.items():
            key = str(k)
            check_storable(key, f"{field}.{_shown_key(key)}" if field else _shown_key(key))
            check_storable(v, f"{field}.{_shown_key(key)}" if field else _shown_key(key))
    elif isinstance(value, list | tuple):
        for i, v in enumerate(value):
            check_storable(v, f"{field}.{i}" if field else str(i))


def _unstorable(c: str) -> bool:
    o = ord(c)
    return (o < 0x20 and c not in "\t\n\r") or 0x7F <= o < 0xA0 or 0xD800 <= o <= 0xDFFF


def _shown_key(key: str) -> str:
    """A key as a field name in an error: what cannot be stored is escaped."""
    return "".join(f"\\u{ord(c):04x}" if _unstorable(c) else c for c in key)[:64]


def _refuse_foreign(path: Path) -> None:
    """:class:`HistoryError` when ``path`` exists and is not a SQLite file: empty (0 bytes), or another kind of file."""
    if not path.exists():
        return
    try:
        with open(path, "rb") as f:
            head = f.read(len(SQLITE_MAGIC))
    except OSError as exc:
        raise damaged(path, f"cannot be read: {exc.strerror or exc}") from None
    if not head:
        raise damaged(path, "is empty (0 bytes), not a job history")
    if head != SQLITE_MAGIC:
        raise damaged(path, "is not a job history (not an SQLite file)")


def damaged(path: Path, why: str) -> HistoryError:
    """The one line a damaged history is refused with, with the way out."""
    return HistoryError(
        f"{path} {why}: move it aside, or start with --new-history (it is then kept as "
        f"{path.name}.damaged-TIME and a new history begins)",
        field="data",
    )


def move_aside(path: Path) -> Path:
    """Keep a damaged history (and its -wal and -shm files) as ``NAME.damaged-TIME``; the new name."""
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y%m%dT%H%M%SZ")
    target = path.with_name(f"{path.name}.damaged-{stamp}")
    k = 1
    while target.exists():
        k += 1
        target = path.with_name(f"{path.name}.damaged-{stamp}-{k}")
    path.replace(target)
    for suffix in ("-wal", "-shm"):
        side = path.with_name(path.name + suffix)
        if side.exists():
            side.replace(target.with_name(target.name + suffix))
    return target


class JobStore:
    """The history; safe to use from the request handlers and the job threads at once.

    ``alive``: for each job left ``queued``/``running``, when it was last known alive beyond the
    history's own word (its recording's last write): the later of the two is its ``finished_utc``.
    """

    def __init__(
        self, path: Path, *, id_floor: int = 0, alive: Callable[[dict[str, Any]], str | None] | None = None
    ) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        _refuse_foreign(path)
        self.engine: Engine = create_engine(f"sqlite:///{path}", connect_args={"check_same_thread": False})
        event.listen(self.engine, "connect", _pragmas)
        self._lock = threading.Lock()
        try:
            self._check_whole()
            self.interrupted_at_start = self._migrate_and_recover(alive)
            self._last_id = max(id_floor, self._highest_id())
        except SQLAlchemyError as exc:
            self.engine.dispose()
            raise damaged(path, f"is not a usable job history ({_reason(exc)})") from None
        except BaseException:
            self.engine.dispose()
            raise

    @staticmethod
    def check_file(path: Path) -> None:
        """:class:`HistoryError` (one line, with the way out) unless ``path`` is missing or a sound
        SQLite file; the file is only read."""
        _refuse_foreign(path)
        if not path.exists():
            return
        try:
            with contextlib.closing(sqlite3.connect(f"{path.as_uri()}?mode=ro", uri=True)) as db:
                verdict = [row[0] for row in db.execute("PRAGMA quick_check(5)")]
        except sqlite3.Error as exc:
            raise damaged(path, f"is not a usable job history ({str(exc).splitlines()[0][:200]})") from None
        if verdict != ["ok"]:
            raise damaged(path, f"is damaged ({'; '.join(str(v) for v in verdict)[:200]})")

    def _check_whole(self) -> None:
        """:class:`HistoryError` unless SQLite finds the file whole (``PRAGMA quick_check``)."""
        with self.engine.connect() as conn:
            verdict = [row[0] for row in conn.execute(text("PRAGMA quick_check(5)"))]
        if verdict != ["ok"]:
            raise damaged(self.path, f"is damaged ({'; '.join(str(v) for v in verdict)[:200]})")

    def _migrate_and_recover(self, alive: Callable[[dict[str, Any]], str | None] | None) -> list[int]:
        with self.engine.begin() as conn:
            version = conn.execute(text("PRAGMA user_version")).scalar_one()
            if version > SCHEMA_VERSION:
                raise UserError(
                    f"{self.path}: job history schema version {version} is newer than this bench's "
                    f"({SCHEMA_VERSION}); use a newer bench or another --data folder",
                    field="data",
                )
            for migrate in MIGRATIONS[version:]:
                migrate(conn)
            conn.execute(text(f"PRAGMA user_version = {SCHEMA_VERSION}"))
        with self.session() as s:
            stale = s.scalars(select(JobRow).where(JobRow.status.in_(("queued", "running")))).all()
            for row in stale:
                known = [t for t in (row.alive_utc, row.started_utc, row.created_utc) if t]
                seen = alive(job_dict(row)) if alive is not None else None
                row.status = "interrupted"
                row.finished_utc = row.finished_utc or max([*known, *([seen] if seen else [])])
                row.error = (
                    "the service stopped while this job ran (killed, or the machine went down); "
                    "finished_utc is when it was last known alive"
                )
            return [row.id for row in stale]

    def _highest_id(self) -> int:
        with self.session() as s:
            return int(s.scalar(select(func.max(JobRow.id))) or 0)

    @contextlib.contextmanager
    def session(self) -> Iterator[Session]:
        """A transaction; a failure of the database (a full disk, a damaged page) is a :class:`HistoryError`."""
        try:
            with self._lock, Session(self.engine, expire_on_commit=False) as s, s.begin():
                yield s
        except SQLAlchemyError as exc:
            raise HistoryError(
                f"the job history {self.path.name} cannot be read or written ({_reason(exc)})", field=None
            ) from None

    def create(self, kind: str, device: str, request: dict[str, Any]) -> dict[str, Any]:
        """A new ``queued`` job, its id above every id used before (:class:`HistoryError` if it cannot
        be written: then there is no job)."""
        check_storable(request)
        now = now_utc()
        doc = json.dumps(plain(request), allow_nan=False)
        with self.session() as s:
            self._last_id = max(self._last_id, int(s.scalar(select(func.max(JobRow.id))) or 0))
            row = JobRow(
                id=self._last_id + 1,
                kind=kind,
                device=device,
                status="queued",
                created_utc=now,
                alive_utc=now,
                request_json=doc,
            )
            s.add(row)
            s.flush()
            job = job_dict(row)
        self._last_id = job["id"]
        return job

    def update(self, job_id: int, **values: Any) -> None:
        """Write ``values`` to job ``job_id`` (and that it was alive now); :class:`HistoryError` if it cannot."""
        if "result" in values:
            values["result_json"] = json.dumps(plain(values.pop("result")), allow_nan=False)
        values = {k: shown(v) if isinstance(v, str) else v for k, v in values.items()}
        values.setdefault("alive_utc", now_utc())
        with self.session() as s:
            s.execute(update(JobRow).where(JobRow.id == job_id).values(**values))

    def get(self, job_id: int) -> dict[str, Any] | None:
        with self.session() as s:
            row = s.get(JobRow, job_id)
            return job_dict(row) if row is not None else None

    def list(self, *, limit: int = 100, status: str | None = None, kind: str | None = None) -> list[dict[str, Any]]:
        query = select(JobRow).order_by(JobRow.id.desc()).limit(limit)
        if status is not None:
            query = query.where(JobRow.status == status)
        if kind is not None:
            query = query.where(JobRow.kind == kind)
        with self.session() as s:
            return [job_dict(r) for r in s.scalars(query).all()]

    def close(self) -> None:
        self.engine.dispose()


def _reason(exc: SQLAlchemyError) -> str:
    """The database's own one-line reason (``database or disk is full``), without SQLAlchemy's SQL and link."""
    orig = getattr(exc, "orig", None)
    return str(orig if orig is not None else exc).splitlines()[0][:200]


def _pragmas(dbapi_conn: Any, _record: Any) -> None:
    cur = dbapi_conn.cursor()
    cur.execute("PRAGMA journal_mode=WAL")  # a reader never blocks the job threads' writes
    cur.execute("PRAGMA synchronous=NORMAL")
    cur.close()


def plain(value: Any) -> Any:
    """``value`` as strict JSON holds it: a non-finite number becomes null, a path or enum its text."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {shown(str(k)): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if isinstance(value, str):
        return shown(value)
    if value is None or isinstance(value, bool | int):
        return value
    return shown(str(value))
