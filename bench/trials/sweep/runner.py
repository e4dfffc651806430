"""Fly a grid: the runs not yet done, on local worker processes or on a Ray cluster; then the table and figures.

::

    report = run_sweep(HoverGrid(), Path("sweep-out"), workers=2)             # local processes
    report = run_sweep(HoverGrid(), Path("sweep-out"), ray_address="local")   # a local Ray instance

The output folder holds ``runs/<run_id>.json`` (one record per run: its key, outcome and hold
summary, :mod:`bench.trials.sweep.flights`), ``runs/grasp.json`` (the grasp flight),
``results.csv`` (one row per run of the grid, :mod:`bench.trials.sweep.table`; ``results.parquet``
beside it when pyarrow is installed) and ``figures/*.png`` (:mod:`bench.trials.sweep.figures`,
with the ``plots`` extra). A run whose record is there with the same settings hash is not flown
again, so an interrupted or extended sweep picks up where it stopped.

Workers: ``concurrent.futures.ProcessPoolExecutor`` (``workers`` processes, default one per CPU;
``workers=1`` flies in this process). With ``ray_address`` the same functions run as Ray tasks:
``"local"`` starts a Ray instance on this machine (``workers`` CPUs, default all), anything else
is the address of a running cluster (``ray.init(address=...)``; its nodes need this package
installed). The lockstep flights are deterministic, so either way gives the same numbers.
"""

from __future__ import annotations

import json
import logging
import os
import sys
import time
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bench.errors import UserError
from bench.trials.sweep.flights import fly_grasp, fly_hover
from bench.trials.sweep.grid import HoverGrid, spec_digest
from bench.trials.sweep.table import row_of, write_csv, write_parquet

log = logging.getLogger(__name__)
CLUSTER_HINT = "install the cluster extra: pip install .[cluster]"
Progress = Callable[[str], None]
#: a job: a name (the record's file stem), the function and its arguments
Job = tuple[str, Callable[..., dict[str, Any]], tuple[Any, ...]]


@dataclass
class SweepReport:
    """What a sweep did."""

    out_dir: Path
    total: int  # runs in the grid (hover runs; the grasp flight is counted apart)
    flown: int  # hover runs flown now
    reused: int  # hover runs whose records were already there
    crashed: int  # hover runs of the grid that crashed (flown now or before)
    wall_time_s: float
    #: simulated seconds flown now (hover and grasp), and their wall seconds summed over the workers
    sim_time_s: float = 0.0
    run_wall_time_s: float = 0.0
    results_csv: Path | None = None
    results_parquet: Path | None = None
    figures: list[Path] = field(default_factory=list)
    figures_skipped: str = ""

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall second of the whole sweep (what the workers achieved together)."""
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else 0.0


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _load(path: Path, digest: str) -> dict[str, Any] | None:
    """The record at ``path`` if it is there, readable and made with the same settings (else None)."""
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) and record.get("settings_hash") == digest else None


def _save(path: Path, record: dict[str, Any]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(record, indent=1, allow_nan=True) + "\n")
    tmp.replace(path)


def _duration(seconds: float) -> str:
    m, s = divmod(round(seconds), 60)
    return f"{m}m{s:02d}s" if m else f"{s}s"


def run_sweep(
    grid: HoverGrid,
    out_dir: str | Path,
    *,
    workers: int | None = None,
    ray_address: str | None = None,
    progress: Progress = _stderr,
    figures: bool = True,
) -> SweepReport:
    """Fly what is missing of ``grid`` into ``out_dir``, then write the table and the figures."""
    if workers is not None and workers < 1:
        raise UserError(f"--workers must be at least 1, got {workers}", field="workers")
    if workers is not None and ray_address not in (None, "local"):
        raise UserError("--workers applies to local processes and --ray local, not to a cluster", field="workers")
    out = Path(out_dir)
    runs_dir = out / "runs"
    try:
        runs_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"{out}: cannot write the sweep there ({exc.strerror or exc})", field="out") from None
    t0 = time.perf_counter()
    keys = grid.runs()
    digest = spec_digest(grid.hover)
    records: dict[str, dict[str, Any]] = {}
    jobs: list[Job] = []
    grasp = _load(runs_dir / "grasp.json", spec_digest(grid.grasp)) if grid.grasp_enabled else None
    if grid.grasp_enabled and grasp is None:
        jobs.append(("grasp", fly_grasp, (grid.grasp,)))  # the longest flight first, not alone at the end
    for key in keys:
        have = _load(runs_dir / f"{key.run_id}.json", digest)
        if have is not None:
            records[key.run_id] = have
        else:
            jobs.append((key.run_id, fly_hover, (key, grid.hover)))
    reused = len(records)
    progress(
        f"sweep {grid.name}: {len(keys)} runs{' and the grasp flight' if grid.grasp_enabled else ''}, "
        f"{reused + (grasp is not None)} already done, {len(jobs)} to fly"
        + (f" on Ray ({ray_address})" if ray_address else f" on {workers or os.cpu_count() or 1} worker(s)")
    )
    report = SweepReport(out, len(keys), 0, reused, 0, 0.0)
    if jobs:
        results = _ray(jobs, ray_address, workers) if ray_address else _local(jobs, workers)
        started = time.perf_counter()
        for n, (name, record) in enumerate(results, start=1):
            _save(runs_dir / f"{name}.json", record)
            report.sim_time_s += record["sim_time_s"]
            report.run_wall_time_s += record["wall_time_s"]
            if record["kind"] == "grasp":
                grasp = record
            else:
                records[name] = record
                report.flown += 1
            elapsed = time.perf_counter() - started
            eta = elapsed / n * (len(jobs) - n)
            what = record.get("outcome") or ("crashed" if record.get("crashed") else "ok")
            progress(
                f"[{n}/{len(jobs)}] {name}: {what} ({record['wall_time_s']:.1f} s, "
                f"{record['sim_time_s'] / max(record['wall_time_s'], 1e-9):.0f}x real time), ETA {_duration(eta)}"
            )
    rows = [row_of(records[k.run_id]) for k in keys]
    report.crashed = sum(r["outcome"] == "crashed" for r in rows)
    report.results_csv = write_csv(rows, out / "results.csv")
    report.results_parquet = write_parquet(rows, out / "results.parquet")
    if figures:
        try:  # matplotlib is the optional [plots] extra: the table is complete without the figures
            from bench.trials.sweep.figures import write_figures
        except ImportError:
            report.figures_skipped = "no figures: install the plots extra: pip install .[plots]"
        else:
            report.figures = write_figures(rows, grid, grasp, out / "figures")
    report.wall_time_s = time.perf_counter() - t0
    return report


def _local(jobs: list[Job], workers: int | None) -> Iterator[tuple[str, dict[str, Any]]]:
    """Each job's (name, record) as it finishes, on ``workers`` processes (1: in this process)."""
    n = min(workers or os.cpu_count() or 1, len(jobs))
    if n == 1:
        for name, fn, args in jobs:
            yield name, fn(*args)
        return
    with ProcessPoolExecutor(max_workers=n) as pool:
        pending: dict[Future[dict[str, Any]], str] = {pool.submit(fn, *args): name for name, fn, args in jobs}
        try:
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for f in done:
                    yield pending.pop(f), f.result()
        finally:
            for f in pending:
                f.cancel()


def _ray(jobs: list[Job], address: str | None, workers: int | None) -> Iterator[tuple[str, dict[str, Any]]]:
    """Each job's (name, record) as it finishes, as Ray tasks (``local``: a Ray instance started here)."""
    try:
        import ray
    except ImportError:
        raise UserError(f"--ray needs Ray: {CLUSTER_HINT}", field="ray") from None
    started_here = not ray.is_initialized()
    if started_here:
        options: dict[str, Any] = {"logging_level": logging.WARNING, "log_to_driver": False}
        try:
            if address == "local":  # Ray's own spelling: a new local instance, whatever RAY_ADDRESS says
                ray.init(address="local", num_cpus=workers, include_dashboard=False, **options)
            else:
                ray.init(address=address, **options)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise UserError(f"--ray {address}: cannot reach the Ray cluster ({exc})", field="ray") from None
    try:
        remote = {fn: ray.remote(fn) for fn in {fn for _name, fn, _args in jobs}}
        pending = {remote[fn].remote(*args): name for name, fn, args in jobs}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                yield pending.pop(ref), ray.get(ref)
    finally:
        if started_here:
            ray.shutdown()
