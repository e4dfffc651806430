"""The calibration store: one TOML record per rotor calibration, and a pointer to the one in use.

::

    calibrations/rotor/
        paper-eq23.toml                  gamma = 8.9 from the paper (eq 23), the default
        20260102T101500Z-SIM-1.toml      a record written by `bench calibrate`
        current.toml                     record = "paper-eq23.toml"

The folder is ``$BENCH_CALIBRATION_DIR`` when set (tests point it at a temporary folder), else
``calibrations/rotor`` in the project folder (:mod:`bench.project`: ``bench --project``,
``$BENCH_PROJECT`` or the current directory). :func:`active_gamma` is the gamma of the record
``current.toml`` names (None without one, or without a store: the vehicle spec's own gamma, the
paper's eq (23), then holds); :func:`load_vehicle_calibrated` is :func:`bench.vehicles.load_vehicle`
with that gamma, so the model uses the calibrated rotor.
"""

from __future__ import annotations

import datetime as _dt
import math
import os
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from bench.checks import check_number, short
from bench.errors import CalibrationError, UserError
from bench.files import write_text_atomic
from bench.model.vehicle import VehicleSpec
from bench.project import CALIBRATION_DIR_ENV as CALIBRATION_DIR_ENV
from bench.project import rotor_store
from bench.tomlspec import read_toml
from bench.trials.calibration.quality import plausible_gamma_range
from bench.vehicles import load_vehicle

CURRENT = "current.toml"


@dataclass(frozen=True)
class CalibrationRecord:
    """One calibration of the rotor power law P = gamma f^1.5 (eq 3)."""

    name: str
    gamma_w_per_n1_5: float
    gamma_ci95: tuple[float, float]
    gamma_se: float
    r2: float
    n_points: int
    created_utc: str
    source: str  # "sweep", "replay", "csv" or "paper"
    source_path: str = ""  # connection string, recording or CSV
    stand_id: str = ""
    recording: str = ""
    notes: str = ""
    fit: dict[str, Any] = field(default_factory=dict)
    points: dict[str, Any] = field(default_factory=dict)
    spec: dict[str, Any] = field(default_factory=dict)
    #: "accepted", or "rejected" by the quality gates (bench.trials.calibration.quality): never current
    status: str = "accepted"
    #: the gates a rejected fit failed
    rejected_because: tuple[str, ...] = ()
    #: outliers the gates found, described; ``outliers_dropped``: left out of the fit (--drop-outliers)
    outliers: tuple[str, ...] = ()
    outliers_dropped: bool = False

    @property
    def accepted(self) -> bool:
        return self.status == "accepted"


def calibration_dir() -> Path:
    """The store's folder: ``$BENCH_CALIBRATION_DIR``, else the project folder's ``calibrations/rotor``."""
    return rotor_store()[0]


def where(folder: Path) -> str:
    """``folder`` for a message, with how it was found when it is the store in effect."""
    store, found_by = rotor_store()
    return f"{folder} ({found_by})" if folder == store else str(folder)


def check_store(directory: Path | None = None) -> Path:
    """The store's folder if a record could be written there, creating nothing; ``CalibrationError``
    if it is a file, or neither it nor the folder it would be made in is writable.

    ``bench calibrate`` calls it before a sweep, so a run never ends with nowhere to put its record.
    """
    folder = directory or calibration_dir()
    if folder.exists() and not folder.is_dir():
        raise CalibrationError(f"calibration store {where(folder)} is not a folder", field="store")
    existing = next(p for p in (folder, *folder.absolute().parents) if p.exists())
    if not existing.is_dir() or not os.access(existing, os.W_OK | os.X_OK):
        what = "is not writable" if existing == folder else f"cannot be made: {existing} is not a writable folder"
        raise CalibrationError(f"calibration store {where(folder)} {what}", field="store")
    return folder


def writable_store(directory: Path | None = None) -> Path:
    """The store's folder, created if missing (``CalibrationError`` as :func:`check_store`)."""
    folder = check_store(directory)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CalibrationError(
            f"calibration store {where(folder)}: cannot create it ({exc.strerror or exc})", field="store"
        ) from None
    return folder


def record_name(stand_id: str, when: _dt.datetime | None = None) -> str:
    """``YYYYmmddTHHMMSSZ-<stand>``: sortable, one file per run."""
    when = when or _dt.datetime.now(_dt.UTC)
    stand = re.sub(r"[^A-Za-z0-9._-]+", "_", stand_id.split("#")[-1] or "stand")[:40]
    return f"{when.strftime('%Y%m%dT%H%M%SZ')}-{stand}"


# --- TOML out (tomllib only reads; tomli-w writes) ----------------------------------------
def dump_toml(doc: dict[str, Any], header: str = "") -> str:
    """Nested dicts as tables, lists as arrays; None values and empty tables are left out."""
    comment = "".join(f"# {line}\n" for line in header.splitlines())
    return comment + tomli_w.dumps(_without_none(doc))


def _without_none(doc: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in doc.items():
        if isinstance(value, dict):
            value = _without_none(value)
            if not value:
                continue
        elif isinstance(value, (list, tuple)):
            value = [v for v in value if v is not None]
        elif value is None:
            continue
        out[key] = value
    return out


# --- records -------------------------------------------------------------------------------
def save_record(record: CalibrationRecord, *, activate: bool = False, directory: Path | None = None) -> Path:
    """Write ``<name>.toml`` into the store (never overwriting); make it current if ``activate``
    and the record was accepted (a rejected one is kept, never current)."""
    folder = writable_store(directory)
    path = folder / f"{record.name}.toml"
    k = 1
    while path.exists():
        k += 1
        path = folder / f"{record.name}-{k}.toml"
    doc = asdict(record)
    doc["name"] = path.stem
    header = "rotor calibration record: P = gamma f^1.5 (eq 3), written by `bench calibrate`"
    if not record.accepted:
        header += "\nREJECTED by the quality gates: never made current (see rejected_because)"
    write_text_atomic(path, dump_toml(doc, header), CalibrationError, "the calibration record")
    if activate and record.accepted:
        set_current(path.name, directory=folder)
    return path


def rerecord(path: Path, recording: Path) -> None:
    """Record ``path`` names ``recording`` as its recording (the file was moved after the fit: ``bench
    serve`` keeps its jobs' recordings in one folder); its header comment and every other field kept."""
    text = path.read_text(encoding="utf-8")
    header = "\n".join(line[2:] if line.startswith("# ") else line[1:] for line in _header_lines(text))
    doc, _text = read_toml(path, "calibration record", CalibrationError)
    doc["recording"] = str(recording)
    write_text_atomic(path, dump_toml(doc, header), CalibrationError, "the calibration record")


def _header_lines(text: str) -> list[str]:
    lines = []
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        lines.append(line)
    return lines


def load_record(path: str | Path) -> CalibrationRecord:
    """Read a record; ``CalibrationError`` naming the file and field when it is unusable."""
    p = Path(path)
    doc, _text = read_toml(p, "calibration record", CalibrationError)
    status = _status(p, doc.get("status", "accepted"))
    gamma = doc.get("gamma_w_per_n1_5")
    if isinstance(gamma, bool) or not isinstance(gamma, (int, float)):
        raise CalibrationError(
            f"{p.name}: gamma_w_per_n1_5 must be a number, got {short(gamma)}", field="gamma_w_per_n1_5"
        )
    if status == "accepted":  # a rejected record keeps whatever its fit gave
        lo, hi = plausible_gamma_range()
        try:
            check_number("gamma_w_per_n1_5", gamma, ge=lo, le=hi, unit="W/N^1.5")
        except UserError as exc:
            raise CalibrationError(f"{p.name}: {exc} (the plausible range of a real rotor)", field=exc.field) from None
    ci = doc.get("gamma_ci95", [math.nan, math.nan])
    if not isinstance(ci, list) or len(ci) != 2:
        raise CalibrationError(f"{p.name}: gamma_ci95 must be [lo, hi]", field="gamma_ci95")
    try:
        return CalibrationRecord(
            name=str(doc.get("name", p.stem)),
            gamma_w_per_n1_5=float(gamma),
            gamma_ci95=(float(ci[0]), float(ci[1])),
            gamma_se=float(doc.get("gamma_se", math.nan)),
            r2=float(doc.get("r2", math.nan)),
            n_points=int(doc.get("n_points", 0)),
            created_utc=str(doc.get("created_utc", "")),
            source=str(doc.get("source", "")),
            source_path=str(doc.get("source_path", "")),
            stand_id=str(doc.get("stand_id", "")),
            recording=str(doc.get("recording", "")),
            notes=str(doc.get("notes", "")),
            fit=dict(doc.get("fit", {})),
            points=dict(doc.get("points", {})),
            spec=dict(doc.get("spec", {})),
            status=status,
            rejected_because=tuple(str(v) for v in doc.get("rejected_because", ())),
            outliers=tuple(str(v) for v in doc.get("outliers", ())),
            outliers_dropped=bool(doc.get("outliers_dropped", False)),
        )
    except (TypeError, ValueError) as exc:
        raise CalibrationError(f"{p.name}: malformed record ({exc})") from None


def _status(p: Path, value: object) -> str:
    if value not in ("accepted", "rejected"):
        raise CalibrationError(f"{p.name}: status must be accepted or rejected, got {value!r}", field="status")
    return str(value)


def list_records(directory: Path | None = None) -> list[tuple[Path, CalibrationRecord]]:
    """Every record in the store, oldest first (``current.toml`` is not a record); raises on a damaged one."""
    good, damaged = scan_store(directory)
    if damaged:
        raise damaged[0][1]
    return good


def scan_store(
    directory: Path | None = None,
) -> tuple[list[tuple[Path, CalibrationRecord]], list[tuple[Path, CalibrationError]]]:
    """The readable records, oldest first, and the damaged ones with why, by name."""
    folder = directory or calibration_dir()
    if folder.exists() and not folder.is_dir():
        raise CalibrationError(f"calibration store {where(folder)} is not a folder", field="store")
    if not folder.is_dir():
        return [], []
    good, damaged = [], []
    for p in sorted(folder.glob("*.toml")):
        if p.name == CURRENT:
            continue
        try:
            good.append((p, load_record(p)))
        except CalibrationError as exc:
            damaged.append((p, exc))
    return sorted(good, key=lambda pr: (pr[1].created_utc, pr[0].name)), damaged


def set_current(name: str, *, directory: Path | None = None) -> Path:
    """Make the record ``name`` (file name, with or without ``.toml``) the one in use."""
    folder = check_store(directory)  # the record must be in it already: nothing to create
    if not folder.is_dir():
        raise CalibrationError(
            f"no calibration store at {where(folder)}: `bench calibrate` writes the first record there", field="store"
        )
    file = name if name.endswith(".toml") else f"{name}.toml"
    path = folder / Path(file).name
    _usable(path, load_record(path))  # must exist, be valid and accepted
    write_text_atomic(
        folder / CURRENT, dump_toml({"record": path.name}, "the calibration in use (bench stand use NAME)")
    )
    return path


def _usable(path: Path, record: CalibrationRecord) -> CalibrationRecord:
    """``record`` if it may be the one in use, else ``CalibrationError`` saying why not."""
    if not record.accepted:
        why = "; ".join(record.rejected_because) or "no reason recorded"
        raise CalibrationError(f"{path.name} was rejected by the quality gates ({why}): it cannot be current")
    return record


def current_record(directory: Path | None = None) -> tuple[Path, CalibrationRecord] | None:
    """The record ``current.toml`` names, or None when there is no ``current.toml``."""
    folder = directory or calibration_dir()
    pointer = folder / CURRENT
    if folder.exists() and not folder.is_dir():
        raise CalibrationError(f"calibration store {where(folder)} is not a folder", field="store")
    if not pointer.exists():
        return None
    doc, _text = read_toml(pointer, "the calibration pointer", CalibrationError)
    name = doc.get("record")
    if not isinstance(name, str) or not name:
        raise CalibrationError(f'{pointer}: needs record = "<file>.toml"', field="record")
    path = folder / Path(name).name
    return path, _usable(path, load_record(path))


@dataclass(frozen=True)
class StoreEntry:
    """A record as a list of the store shows it: its file, the record, and whether it is the one in use."""

    path: Path
    record: CalibrationRecord
    current: bool

    @property
    def name(self) -> str:
        return self.path.stem


def store_entries(directory: Path | None = None) -> list[StoreEntry]:
    """Every record, newest first, each marked whether ``current.toml`` names it (raises on a damaged one)."""
    current = current_record(directory)
    current_name = current[0].stem if current else None
    return [StoreEntry(path, record, path.stem == current_name) for path, record in reversed(list_records(directory))]


def find_record(name: str, directory: Path | None = None) -> Path | None:
    """The record file named ``name`` (with or without ``.toml``) in the store, None when there is none."""
    path = check_store(directory) / f"{Path(name).name.removesuffix('.toml')}.toml"
    return path if path.is_file() else None


def make_current(name: str, directory: Path | None = None) -> StoreEntry | None:
    """:func:`set_current` of the record ``name`` and its entry now; None when the store has no such record."""
    path = find_record(name, directory)
    if path is None:
        return None
    set_current(path.name, directory=directory)
    return next(e for e in store_entries(directory) if e.name == path.stem)


def active_gamma() -> float | None:
    """gamma (W/N^1.5) of the calibration in use, or None when the store names none."""
    current = current_record()
    return None if current is None else current[1].gamma_w_per_n1_5


def load_vehicle_calibrated(path: str | Path | None = None) -> VehicleSpec:
    """:func:`bench.vehicles.load_vehicle` with the active calibration's gamma (if any)."""
    spec = load_vehicle(path)
    gamma = active_gamma()
    return spec if gamma is None else spec.with_gamma(gamma)


def calibration_metadata() -> dict[str, Any]:
    """The calibration in use, as recording metadata (``standard_metadata(calibration=...)``).

    With no record in use that is the vehicle spec's own gamma (the paper's eq (23) value).
    """
    current = current_record()
    if current is None:
        return {"record": "", "gamma_w_per_n1_5": load_vehicle().rotor.gamma_w_per_n1_5, "source": "vehicle spec"}
    path, record = current
    return {
        "record": path.name,
        "gamma_w_per_n1_5": record.gamma_w_per_n1_5,
        "gamma_ci95": list(record.gamma_ci95),
        "r2": record.r2,
        "source": record.source,
        "stand_id": record.stand_id,
        "created_utc": record.created_utc,
    }
