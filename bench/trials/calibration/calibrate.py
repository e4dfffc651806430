"""A whole calibration: sweep (recorded) or CSV import -> plateaus -> fit -> record, plot, CSV.

:func:`calibrate_stand` runs a sweep on any stand backend with every sample, command and plateau
recorded to ``OUT_DIR/stand_sweep.mcap``; :func:`calibrate_csv` fits an existing stand log. Both
write ``plateaus.csv`` and ``calibration.png`` to the output folder and a record to the store
(``store=FOLDER``, else the store in effect: :func:`bench.trials.calibration.store.calibration_dir`).
A run that stopped early (trip, lost link) keeps its recording and plateaus but makes no record.
Every fit goes through the quality gates (:mod:`bench.trials.calibration.quality`): one that
fails any is stored as a rejected record, never made current, and ``rejected_because`` says why.
"""

from __future__ import annotations

import csv
import dataclasses
import datetime as _dt
import logging
from dataclasses import dataclass, field, fields
from pathlib import Path

from bench.devices.stand.base import Stand
from bench.devices.stand.recording import RecordingStand
from bench.devices.stand.replay import ReplayStand
from bench.errors import CalibrationError
from bench.telemetry.metadata import standard_metadata
from bench.telemetry.recorder import Recorder
from bench.trials.calibration.csv_import import CsvImport, import_stand_csv
from bench.trials.calibration.fit import PowerLawFit, fit_power_law
from bench.trials.calibration.plateau import Plateau
from bench.trials.calibration.procedure import ProgressFn, SweepResult, run_sweep
from bench.trials.calibration.quality import Outlier, QualityGates, find_outliers, judge
from bench.trials.calibration.spec import SweepSpec
from bench.trials.calibration.store import (
    CalibrationRecord,
    calibration_metadata,
    check_store,
    record_name,
    save_record,
)
from bench.vehicles import vehicle_toml_text

log = logging.getLogger(__name__)

RECORDING_NAME = "stand_sweep.mcap"
PLATEAU_TOPIC = "/stand/plateau"


@dataclass
class CalibrationOutcome:
    """Everything a calibration produced; ``fit``/``record`` are None when the run stopped early."""

    plateaus: list[Plateau]
    out_dir: Path
    fit: PowerLawFit | None = None
    record: CalibrationRecord | None = None
    record_path: Path | None = None
    recording_path: Path | None = None
    plot_path: Path | None = None
    plateaus_csv: Path | None = None
    sweep: SweepResult | None = None
    csv: CsvImport | None = None
    #: replay only: the command check (None when every command matched)
    divergence_report: str | None = None
    #: the quality gates the fit failed (empty: accepted), and the outliers they found
    rejected_because: list[str] = field(default_factory=list)
    outliers: list[Outlier] = field(default_factory=list)
    outliers_dropped: bool = False

    @property
    def rejected(self) -> bool:
        return bool(self.rejected_because)

    def summary(self) -> dict[str, object]:
        """The ``--json`` output."""
        out: dict[str, object] = dict(self.fit.summary()) if self.fit else {}
        out.update(
            {
                "record": str(self.record_path) if self.record_path else None,
                "recording": str(self.recording_path) if self.recording_path else None,
                "plot": str(self.plot_path) if self.plot_path else None,
                "plateaus_csv": str(self.plateaus_csv) if self.plateaus_csv else None,
                "n_plateaus": len(self.plateaus),
            }
        )
        if self.sweep is not None:
            out["complete"] = self.sweep.complete
            out["stopped_by"] = None if self.sweep.complete else str(self.sweep.stopped_by)
            out["link_stats"] = self.sweep.link_stats
        if self.divergence_report is not None:
            out["divergences"] = self.divergence_report
        if self.fit is not None:
            out["status"] = "rejected" if self.rejected else "accepted"
            out["rejected_because"] = list(self.rejected_because)
            out["outliers"] = [o.describe() for o in self.outliers]
            out["outliers_dropped"] = self.outliers_dropped
        return out


#: the plateau's labels lead each CSV row; its statistics follow in the dataclass's order
_CSV_FIRST = ("step_index", "repeat_index", "direction", "throttle_us", "n_samples", "steady")


def write_plateaus_csv(plateaus: list[Plateau], path: Path) -> Path:
    """One row per plateau, SI units in the headers."""
    columns = [*_CSV_FIRST, *(f.name for f in fields(Plateau) if f.name not in _CSV_FIRST)]
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for p in plateaus:
            w.writerow([getattr(p, c) for c in columns])
    return path


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds").replace("+00:00", "Z")


def prepare_output(out_dir: str | Path, store: Path | None = None) -> Path:
    """The output folder, created, once the store is checked writable: before any work is written."""
    check_store(store)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise CalibrationError(f"-o {out}: exists and is not a folder", field="out")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CalibrationError(
            f"-o {out}: cannot create the output folder ({exc.strerror or exc})", field="out"
        ) from None
    return out


def _judged_fit(
    plateaus: list[Plateau], min_thrust_n: float, drop_outliers: bool, outcome: CalibrationOutcome
) -> PowerLawFit:
    """Fit the steady plateaus at or above ``min_thrust_n`` and judge the fit (into ``outcome``)."""
    gates = QualityGates.for_vehicle()
    steady = [p for p in plateaus if p.steady]
    in_fit = [p for p in steady if p.thrust_n_mean >= min_thrust_n and p.thrust_n_mean > 0]  # as fit_power_law
    outcome.outliers = find_outliers(in_fit, gates)
    outcome.outliers_dropped = drop_outliers and bool(outcome.outliers)
    if outcome.outliers_dropped:
        dropped = {id(o.plateau) for o in outcome.outliers}
        steady = [p for p in steady if id(p) not in dropped]
    fit = fit_power_law([p.thrust_n_mean for p in steady], [p.electrical_power_w_mean for p in steady], min_thrust_n)
    outcome.rejected_because = judge(fit, gates, [] if drop_outliers else outcome.outliers)
    return fit


def _with_verdict(record: CalibrationRecord, outcome: CalibrationOutcome) -> CalibrationRecord:
    """``record`` with the gates' verdict on its fit."""
    return dataclasses.replace(
        record,
        status="rejected" if outcome.rejected else "accepted",
        rejected_because=tuple(outcome.rejected_because),
        outliers=tuple(o.describe() for o in outcome.outliers),
        outliers_dropped=outcome.outliers_dropped,
    )


def _finish(
    outcome: CalibrationOutcome,
    fit: PowerLawFit,
    record: CalibrationRecord,
    activate: bool,
    title: str,
    store: Path | None,
) -> CalibrationOutcome:
    outcome.fit = fit
    outcome.record = record = _with_verdict(record, outcome)
    outcome.record_path = save_record(record, activate=activate and not outcome.rejected, directory=store)
    try:  # matplotlib is the optional [plots] extra: a calibration is complete without its figure
        from bench.trials.calibration.plot import plot_calibration
    except ImportError:
        log.warning("no calibration.png: matplotlib is not installed (pip install 'morphing-bench[plots]')")
    else:
        outliers = [o.plateau for o in outcome.outliers]
        outcome.plot_path = plot_calibration(
            fit, outcome.plateaus, outcome.out_dir / "calibration.png", title, outliers
        )
    return outcome


def calibrate_stand(
    stand: Stand,
    spec: SweepSpec,
    out_dir: str | Path,
    *,
    source_path: str = "",
    activate: bool = False,
    progress: ProgressFn | None = None,
    drop_outliers: bool = False,
    store: Path | None = None,
) -> CalibrationOutcome:
    """Run ``spec`` on ``stand`` recording to ``out_dir``; fit, judge and store (in ``store``, default
    the store in effect) when it completes. A replay whose commands diverged from its recording's is
    never fitted (``divergence_report`` says where), even when its sweep ran to the end."""
    out = prepare_output(out_dir, store)
    # the calibration in use before this sweep, and the vehicle it is for
    metadata, attachments = standard_metadata(vehicle_toml_text(), calibration_metadata(), spec=spec.as_dict())
    if spec.source_text:
        attachments["sweep.toml"] = ("application/toml", spec.source_text.encode())
    recording_path = out / RECORDING_NAME
    with Recorder(recording_path, metadata, attachments) as rec:
        result = run_sweep(
            RecordingStand(stand, rec),
            spec,
            progress=progress,
            on_plateau=lambda p: rec.write(PLATEAU_TOPIC, p.message()),
        )
    outcome = CalibrationOutcome(
        result.plateaus,
        out,
        recording_path=recording_path,
        sweep=result,
        plateaus_csv=write_plateaus_csv(result.plateaus, out / "plateaus.csv"),
    )
    if isinstance(stand, ReplayStand) and (stand.commands.divergences or stand.commands.missing):
        outcome.divergence_report = stand.commands.report()
    if not result.complete or (isinstance(stand, ReplayStand) and stand.commands.divergences):
        return outcome  # a replay given other commands than its recording's: its data are not of them, no fit
    fit = _judged_fit(result.plateaus, spec.min_thrust_n, drop_outliers, outcome)
    source = "replay" if isinstance(stand, ReplayStand) else "sweep"
    record = CalibrationRecord(
        name=record_name(stand.info.stand_id),
        gamma_w_per_n1_5=fit.gamma_w_per_n1_5,
        gamma_ci95=fit.gamma_ci95,
        gamma_se=fit.gamma_se,
        r2=fit.r2,
        n_points=fit.n_points,
        created_utc=_now(),
        source=source,
        source_path=source_path,
        stand_id=stand.info.stand_id,
        recording=str(recording_path),
        notes=f"sweep {spec.name!r}: {len(result.plateaus)} plateaus, {result.samples} samples",
        fit=fit.summary(),
        points={"thrust_n": list(fit.thrust_n), "power_w": list(fit.power_w), "residuals_w": list(fit.residuals_w)},
        spec=spec.as_dict(),
    )
    return _finish(outcome, fit, record, activate, f"{stand.info.stand_id}: sweep {spec.name}", store)


def calibrate_csv(
    csv_path: str | Path,
    out_dir: str | Path,
    *,
    min_thrust_n: float = 1.5,
    settle_s: float = 1.0,
    activate: bool = False,
    drop_outliers: bool = False,
    store: Path | None = None,
) -> CalibrationOutcome:
    """Fit an RCbenchmark / Tyto CSV log, judge the fit and store the record (in ``store``, default the
    store in effect)."""
    imported = import_stand_csv(csv_path, settle_s=settle_s)
    outcome = CalibrationOutcome(imported.plateaus, Path(out_dir), csv=imported)
    fit = _judged_fit(imported.plateaus, min_thrust_n, drop_outliers, outcome)  # before anything is written
    outcome.out_dir = prepare_output(out_dir, store)
    outcome.plateaus_csv = write_plateaus_csv(imported.plateaus, outcome.out_dir / "plateaus.csv")
    record = CalibrationRecord(
        name=record_name(f"csv#{imported.path.stem}"),
        gamma_w_per_n1_5=fit.gamma_w_per_n1_5,
        gamma_ci95=fit.gamma_ci95,
        gamma_se=fit.gamma_se,
        r2=fit.r2,
        n_points=fit.n_points,
        created_utc=_now(),
        source="csv",
        source_path=str(imported.path),
        stand_id=f"csv:{imported.path.name}",
        notes=f"{imported.kind} log, thrust in {imported.thrust_unit}, {imported.rows} rows "
        f"({imported.rows_skipped} skipped){', power = V*I' if imported.power_computed else ''}",
        fit=fit.summary(),
        points={"thrust_n": list(fit.thrust_n), "power_w": list(fit.power_w), "residuals_w": list(fit.residuals_w)},
        spec={"min_thrust_n": min_thrust_n, "settle_s": settle_s},
    )
    return _finish(outcome, fit, record, activate, f"{imported.path.name} ({imported.kind})", store)
