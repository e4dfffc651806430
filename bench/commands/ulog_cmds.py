"""CLI commands for PX4 logs: ``bench import FLIGHT.ulg -o FLIGHT.mcap`` and ``bench estimate REC``.

:func:`as_recording` lets ``bench info`` and ``bench replay`` take a ``.ulg`` as they take an ``.mcap``:
the log is imported into a temporary MCAP first (``docs/ulog.md``).
"""

from __future__ import annotations

import contextlib
import json
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

if TYPE_CHECKING:
    from bench.telemetry.ulog_import import ImportReport

PARTIAL_HELP = "Use the readable part of a truncated or damaged ULog (a note says what is missing)."


def register(app: typer.Typer) -> None:
    """Add ``import`` and ``estimate`` to the app."""
    app.command("import")(import_cmd)
    app.command("estimate")(estimate_cmd)


def is_ulog(path: Path) -> bool:
    return path.suffix.lower() == ".ulg"


@contextlib.contextmanager
def as_recording(path: Path, partial: bool = False) -> Iterator[tuple[Path, ImportReport | None]]:
    """``path`` itself for an MCAP; for a ``.ulg`` the path of a temporary import (and its report)."""
    if not is_ulog(path):
        yield path, None
        return
    from bench.telemetry.ulog_import import import_ulog, read_ulog

    log = read_ulog(path, partial=partial)
    with tempfile.TemporaryDirectory(prefix="bench-ulog-") as tmp:
        report = import_ulog(log, Path(tmp) / f"{path.stem}.mcap")
        yield report.output, report


def import_cmd(
    log: Annotated[Path, typer.Argument(help="A PX4 flight log (.ulg).")],
    output: Annotated[Path, typer.Option("-o", "--output", help="The MCAP recording to write.")],
    partial: Annotated[bool, typer.Option("--partial", help=PARTIAL_HELP)] = False,
) -> None:
    """Convert a PX4 ULog to a bench recording: mapped topics onto the catalogue, the rest as /px4/<topic>."""
    from bench.telemetry.ulog_import import import_ulog, read_ulog

    report = import_ulog(read_ulog(log, partial=partial), output)
    mapped = ", ".join(f"{t} {n}" for t, n in report.counts.items() if not t.startswith("/px4/"))
    kept = sum(1 for t in report.counts if t.startswith("/px4/"))
    typer.echo(f"imported {report.messages} messages -> {output}: {mapped}; {kept} PX4 topics kept as /px4/...")
    for note in report.notes:
        typer.echo(f"note: {note}", err=True)


def estimate_cmd(
    recording: Annotated[Path, typer.Argument(help="A recorded flight: .mcap, or a PX4 .ulg.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
    partial: Annotated[bool, typer.Option("--partial", help=PARTIAL_HELP)] = False,
) -> None:
    """Run the companion's estimator offline on a flight: mass, CoG, inertia, their confidence and
    windows; beside it the mass PX4's hover_thrust_estimate implies, where the log has one."""
    import numpy as np

    from bench.trials.offline_estimate import estimate_recording

    with as_recording(recording, partial) as (path, report):
        result = estimate_recording(path, shown=recording)
    notes = (report.notes if report else []) + result.notes
    est = result.final
    doc: dict[str, Any] = {
        "recording": str(recording),
        "samples": result.samples,
        "airborne_samples": result.airborne,
        "accepted_samples": result.accepted,
        "arms": result.arms,
        "window_s": result.window_s,
        "estimate": None,
        "windows": [
            {
                "end_s": w.time_s,
                "samples": w.samples,
                "mass_kg": float(w.estimate.mass_kg),
                "mass_sigma_kg": w.mass_sigma_kg,
            }
            for w in result.history
        ],
        "hover_thrust_estimate": None,
        "notes": notes,
    }
    if est is not None:
        e = est.estimate
        doc["estimate"] = {
            "time_s": est.time_s,
            "mass_kg": float(e.mass_kg),
            "mass_sigma_kg": est.mass_sigma_kg,
            "cog_body_m": [float(v) for v in e.cog_body_m],
            "cog_sigma_m": est.cog_sigma_m,
            "inertia_body_kg_m2": [float(v) for v in np.asarray(e.mass.inertia_body_kg_m2).ravel()],
            "samples": est.samples,
            "confident": est.confident,
            "valid": est.valid,
            "note": est.note,
        }
    if result.hte is not None:
        h = result.hte
        doc["hover_thrust_estimate"] = {
            "time_s": h.time_s,
            "hover_thrust": h.hover_thrust,
            "hover_thrust_sigma": h.hover_thrust_sigma,
            "thr_mdl_fac": h.thr_mdl_fac,
            "mass_kg": h.mass_kg,
            "assumption": h.assumption,
        }
    if as_json:
        typer.echo(json.dumps(doc, indent=2))
        return
    typer.echo(
        f"{recording}: {result.samples} samples at 50 Hz, {result.airborne} in the air, "
        f"{result.accepted} taken; arms: {result.arms}"
    )
    if est is None:
        typer.echo("no usable estimate (no steady flight the estimator could use)")
    else:
        e = est.estimate
        cog = ", ".join(f"{v * 1000:.1f}" for v in e.cog_body_m[:2])
        j = np.asarray(e.mass.inertia_body_kg_m2)
        typer.echo(
            f"estimate at {est.time_s:.2f} s (window of {est.samples} samples, up to {result.window_s:g} s): "
            f"mass {e.mass_kg:.3f} +/- {est.mass_sigma_kg:.3f} kg, CoG ({cog}) +/- {est.cog_sigma_m * 1000:.1f} mm, "
            f"J diag ({j[0, 0]:.4f}, {j[1, 1]:.4f}, {j[2, 2]:.4f}) kg m^2"
            + ("" if est.usable else f" [not usable: {est.note}]")
        )
        typer.echo(
            f"{len(result.history)} usable windows, ending at "
            + ", ".join(f"{w.time_s:.1f}" for w in result.history)
            + " s"
        )
    if result.hte is not None:
        h = result.hte
        typer.echo(
            f"PX4 hover_thrust_estimate {h.hover_thrust:.4f} (+/- {h.hover_thrust_sigma:.4f}) at {h.time_s:.2f} s: "
            f"mass {h.mass_kg:.3f} kg, assuming THR_MDL_FAC {h.thr_mdl_fac:g} and {h.assumption}"
        )
    for note in notes:
        typer.echo(f"note: {note}", err=True)
