"""The job history in SQLite through SQLAlchemy 2: every job's request, state, progress and result.

The file is ``DATA/jobs.sqlite``. Its schema carries a version (SQLite's ``user_version``) and
:data:`MIGRATIONS` brings an older file up to :data:`SCHEMA_VERSION` at start; a file newer than
this code is refused rather than guessed at. At start, the jobs a previous service left
``queued`` or ``running`` (it was killed, or the machine lost power) are marked ``interrupted``:
the history says what happened to them.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, Float, Integer, String, Text, create_engine, event, select, text, update
from sqlalchemy.orm import DeclarativeBase, Mapped, Session, mapped_column

from bench.errors import UserError

#: a job's states; all but the first two are final. ``aborted``: a safety abort ended it (a trial
#: landed early, a stand sweep tripped); ``stopped``: the e-stop; ``cancelled``: asked to stop.
STATES = ("queued", "running", "succeeded", "failed", "aborted", "cancelled", "stopped", "interrupted")
FINAL = frozenset(STATES[2:])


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


def _v1(conn: Any) -> None:
    Base.metadata.create_all(conn)


#: each entry brings the file from its index's version to the next one
MIGRATIONS: list[Callable[[Any], None]] = [_v1]
SCHEMA_VERSION = len(MIGRATIONS)


def now_utc() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def job_dict(row: JobRow) -> dict[str, Any]:
    """A row as the API shows it."""
    return {
        "id": row.id,
        "kind": row.kind,
        "device": row.device,
        "status": row.status,
        "created_utc": row.created_utc,
        "started_utc": row.started_utc,
        "finished_utc": row.finished_utc,
        "request": json.loads(row.request_json or "{}"),
        "progress": row.progress,
        "message": row.message,
        "result": json.loads(row.result_json) if row.result_json else None,
        "error": row.error,
        "recording": row.recording,
    }


class JobStore:
    """The history; safe to use from the request handlers and the job threads at once."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.engine: Engine = create_engine(f"sqlite:///{path}", connect_args={"check_same_thread": False})
        event.listen(self.engine, "connect", _pragmas)
        self._lock = threading.Lock()
        self.interrupted_at_start = self._migrate_and_recover()

    def _migrate_and_recover(self) -> list[int]:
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
                row.status = "interrupted"
                row.finished_utc = row.finished_utc or now_utc()
                row.error = "the service stopped while this job ran (killed, or the machine went down)"
            return [row.id for row in stale]

    @contextmanager
    def session(self) -> Iterator[Session]:
        with self._lock, Session(self.engine, expire_on_commit=False) as s, s.begin():
            yield s

    def create(self, kind: str, device: str, request: dict[str, Any]) -> dict[str, Any]:
        row = JobRow(kind=kind, device=device, status="queued", created_utc=now_utc(), request_json=json.dumps(request))
        with self.session() as s:
            s.add(row)
            s.flush()
            return job_dict(row)

    def update(self, job_id: int, **values: Any) -> None:
        if "result" in values:
            values["result_json"] = json.dumps(plain(values.pop("result")), allow_nan=False)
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
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if value is None or isinstance(value, bool | int | str):
        return value
    return str(value)
