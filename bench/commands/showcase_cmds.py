"""``bench showcase``: the whole bench on the simulated hardware (what ``make demo`` runs)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer


def showcase(
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            "-o",
            help="folder for the recordings, figures and summary (default: demo-out in the project folder)",
        ),
    ] = None,
) -> None:
    """Calibrate on the simulated stand, hover morphing vs fixed with 1 kg off centre, grasp and drop."""
    from bench import project
    from bench.errors import UserError
    from bench.trials.showcase import run_showcase

    out = out or project.current().output("demo-out")
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a folder", field="out")
    s = run_showcase(out, lambda line: typer.echo(line, err=True))
    s["rerun"] = _rerun_files(s)
    _report(s)
    aborted = [k for k in ("hover_morphing", "hover_fixed", "grasp") if s[k].get("aborted")]
    if aborted:
        raise typer.Exit(3)


def _rerun_files(s: dict[str, Any]) -> list[str]:
    """Each recording as a Rerun file with the bench's dashboards (``bench replay REC --save``), and the
    morphing and fixed hovers side by side."""
    from bench.dashboards.convert import build_replay, save_rrd

    out = Path(s["out"])
    recordings = [Path(s[k]["recording"]) for k in ("hover_morphing", "hover_fixed", "grasp")]
    recordings.append(Path(s["calibration"]["recording"]))
    written = [str(save_rrd(build_replay([r]), r.with_suffix(".rrd"))) for r in recordings]
    compare = build_replay([recordings[0], recordings[1]], align="takeoff")
    written.append(str(save_rrd(compare, out / "hover_morphing_vs_fixed.rrd")))
    return written


def _report(s: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title="the bench on simulated hardware")
    table.add_column("")
    table.add_column("morphing", justify="right")
    table.add_column("fixed X", justify="right")
    m, x = s["hover_morphing"], s["hover_fixed"]

    def both(key: str, fmt: str) -> tuple[str, str]:
        return tuple(fmt.format(d[key]) if d.get(key) is not None else "-" for d in (m, x))  # type: ignore[return-value]

    table.add_row("hover power (1 kg at 0.15 m)", *both("mean_power_w", "{:.0f} W"))
    table.add_row("flight time", *both("flight_time_min", "{:.2f} min"))
    table.add_row("thrust spread (max/min)", *both("thrust_spread", "{:.3f}"))
    table.add_row("arms", *("/".join(f"{t:.0f}" for t in d.get("theta_deg", [])) + " deg" for d in (m, x)))
    table.add_row("mass estimate error", *both("mass_error_rel", "{:+.1%}"))
    console = Console()
    console.print(table)
    cal = s["calibration"]
    lines = [
        f"calibration: gamma = {cal['gamma_w_per_n1_5']:.3f} W/N^1.5 (R^2 {cal['r2']:.5f}), {cal['recording']}",
    ]
    if "power_saving_rel" in s:
        lines.append(
            f"morphing saves {100 * s['power_saving_rel']:.1f} % of the hover power: "
            f"{100 * s['flight_time_gain_rel']:+.1f} % flight time"
        )
    for e in s["grasp"].get("events", []):
        lines.append(
            f"grasp {e['event']} at {e['t_s']:.1f} s: estimate {e['mass_before_kg']:.2f} -> {e['mass_after_kg']:.2f} kg"
            + (f", settled in {e['estimate_settled_s']:.1f} s" if e["estimate_settled_s"] is not None else "")
        )
    for key in ("hover_morphing", "hover_fixed", "grasp"):
        lines.append(f"{key}: {s[key]['recording']}" + (f"  ABORTED: {s[key]['aborted']}" if s[key]["aborted"] else ""))
    lines.append(f"Rerun files (open with `rerun FILE.rrd`, or `bench replay REC.mcap --web`): {', '.join(s['rerun'])}")
    lines.append(f"summary: {Path(s['out']) / 'summary.json'}")
    for line in lines:
        console.print(line)


def register(app: typer.Typer) -> None:
    """Add ``showcase`` to the app, and ``demo``, its other name: what `make demo` runs."""
    app.command("showcase")(showcase)
    app.command("demo", help="The same as `bench showcase` (what `make demo` runs).")(showcase)
