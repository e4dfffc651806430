"""``bench sweep [SPEC.toml]``: the paper's hover grid in lockstep simulation, on local workers or Ray;
``bench mismatch``: what a simulated plant unlike the model costs the estimate and the hover power."""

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


def mismatch(
    plants: Annotated[
        list[str] | None,
        typer.Option(
            "--plants",
            metavar="FILE",
            help="a plant vehicle file or a shipped plant's name (plant_gamma_high); repeat for several "
            "(default: the paper's vehicle, then every stated mismatch)",
        ),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print the rows as JSON instead of a markdown table")] = False,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="also write mismatch.json and mismatch.md into this folder")
    ] = None,
    seed: Annotated[int, typer.Option(help="seed of the noise, gusts and seeded rotor spread")] = 0,
) -> None:
    """Fly the adaptive morphing hover with 1 kg at (0, 0.15) and (0.15, 0) m on each plant, in lockstep.

    The companion, the optimiser and the firmware keep the paper's model; each row gives the estimate's
    error against the plant's truth, the hold's true hover power, the plant's true optimum and the
    power lost.
    """
    import dataclasses
    import json

    from bench.checks import MAX_SEED, check_int
    from bench.errors import UserError
    from bench.files import write_text_atomic

    check_int("--seed", seed, ge=0, le=MAX_SEED)
    from bench.trials.sweep.mismatch import DEFAULT_PLANTS, MISMATCH_HOVER, mismatch_sweep, mismatch_table

    if out is not None:  # the folder before the flights: a bad one is refused before anything flies
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UserError(f"--out {out}: cannot make the folder ({exc.strerror or exc})", field="out") from None
    rows = mismatch_sweep(plants or DEFAULT_PLANTS, hover=dataclasses.replace(MISMATCH_HOVER, seed=seed))
    doc = json.dumps([r.to_dict() for r in rows], indent=2)
    table = mismatch_table(rows)
    if out is not None:
        write_text_atomic(out / "mismatch.json", doc + "\n")
        write_text_atomic(out / "mismatch.md", table + "\n")
    typer.echo(doc if as_json else table)


def register(app: typer.Typer) -> None:
    """Add ``sweep`` and ``mismatch`` to the app."""
    app.command("sweep")(sweep)
    app.command("mismatch")(mismatch)
