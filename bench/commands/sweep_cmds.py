"""``bench sweep [SPEC.toml]``: the paper's hover grid in lockstep simulation, on local workers or Ray."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def sweep(
    spec: Annotated[
        Path | None,
        typer.Argument(
            help="the grid (TOML, or the name of a shipped one in sweeps/; "
            "default: the paper's, as sweeps/paper_hover_grid.toml spells it)"
        ),
    ] = None,
    workers: Annotated[
        int | None, typer.Option(help="local worker processes (default: one per CPU); with --ray local, its CPUs")
    ] = None,
    ray: Annotated[
        str | None,
        typer.Option(
            "--ray",
            metavar="ADDRESS",
            help="run the flights as Ray tasks: 'local' starts Ray here, else a cluster's address "
            "(needs the cluster extra: pip install .\\[cluster])",
        ),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="output folder (default: sweep-<the spec's name> in the project folder)"),
    ] = None,
) -> None:
    """Fly the hover grid (payload offsets x variants x seeds) with the companion in the loop.

    Into the output folder: runs/RUN.json, results.csv (and .parquet), figures/*.png.

    Runs already there with the same flight settings are not flown again.
    """
    from bench import project, shipped
    from bench.trials.sweep.grid import HoverGrid, load_grid
    from bench.trials.sweep.runner import run_sweep

    grid = load_grid(shipped.find_spec(spec, shipped.SWEEPS, "grid spec")) if spec is not None else HoverGrid()
    report = run_sweep(grid, out or project.current().output(f"sweep-{grid.name}"), workers=workers, ray_address=ray)
    typer.echo(
        f"{report.out_dir}: {report.total} runs ({report.flown} flown now, {report.reused} reused, "
        f"{report.crashed} crashed) in {report.wall_time_s:.1f} s"
        + (f", {report.real_time_factor:.0f}x real time over the sweep" if report.sim_time_s else "")
    )
    typer.echo(f"  table: {report.results_csv}" + (f", {report.results_parquet}" if report.results_parquet else ""))
    if report.figures:
        typer.echo(f"  figures: {', '.join(str(p) for p in report.figures)}")
    if report.figures_skipped:
        typer.echo(f"warning: {report.figures_skipped}", err=True)


def register(app: typer.Typer) -> None:
    """Add ``sweep`` to the app."""
    app.command("sweep")(sweep)
