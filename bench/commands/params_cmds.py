"""``bench params pull|push|diff|generate``: autopilot parameters over MAVLink, and the airframe file."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from bench.checks import check_int, check_number
from bench.errors import ParamError

if TYPE_CHECKING:
    from rich.progress import Progress

    from bench.devices.vehicle.params_file import ParamEntry

DEFAULT_CONNECT = "udpin://0.0.0.0:14550"
#: the shipped airframe file (bench.shipped.PARAMS_FILE), as the checkout spells it
FIRMWARE_FILE = "firmware_params/morphing_quad.params"


# --- bench params --------------------------------------------------------------------------
params_app = typer.Typer(
    help="Pull, push and compare autopilot parameters over MAVLink (pymavlink).", no_args_is_help=True
)
ConnectOpt = Annotated[
    str,
    typer.Option("--connect", help="udpin://HOST:PORT, udpout://HOST:PORT, tcp://HOST:PORT or serial://DEVICE?baud=N"),
]
TimeoutOpt = Annotated[float, typer.Option(help="seconds to wait for the vehicle")]


def _progress(label: str) -> Progress:
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    return Progress(
        TextColumn(label),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=Console(stderr=True),
        transient=True,
    )


def _check_timeout(timeout: float) -> float:
    return check_number("--timeout", timeout, gt=0.0, le=600.0, unit="s")


def _pull(connect: str, timeout: float) -> list[ParamEntry]:
    timeout_s = _check_timeout(timeout)
    from bench.devices.vehicle.param_client import ParamClient  # pymavlink: once the input is checked

    with ParamClient.connect(connect, timeout_s=timeout_s) as client, _progress("pulling") as bar:
        task = bar.add_task("pull", total=None)
        return client.pull(progress=lambda done, total: bar.update(task, completed=done, total=total))


@params_app.command("pull")
def params_pull(
    file: Annotated[Path, typer.Argument(help="the .params file to write")] = Path("vehicle.params"),
    connect: ConnectOpt = DEFAULT_CONNECT,
    timeout: TimeoutOpt = 10.0,
) -> None:
    """Read every parameter of the vehicle into a .params file."""
    from bench.devices.vehicle.params_file import write_params

    entries = _pull(connect, timeout)
    write_params(file, entries, comment=(f"Parameters pulled from {connect} by `bench params pull`",))
    typer.echo(f"pulled {len(entries)} parameters into {file}")


def _reference(file: Path | None) -> tuple[Path, list[ParamEntry]]:
    from bench.devices.vehicle.params_file import read_params
    from bench.sim.mavlink.param_table import FIRMWARE_PARAMS

    path = file or FIRMWARE_PARAMS
    return path, read_params(path)


@params_app.command("push")
def params_push(
    file: Annotated[Path | None, typer.Argument(help=f"the .params file (default: {FIRMWARE_FILE})")] = None,
    connect: ConnectOpt = DEFAULT_CONNECT,
    timeout: TimeoutOpt = 10.0,
    retries: Annotated[int, typer.Option(help="tries per parameter after the first")] = 3,
    armed_ok: Annotated[bool, typer.Option("--armed-ok", help="push even if the vehicle is armed")] = False,
) -> None:
    """Set every parameter of FILE on the vehicle, each confirmed by its echo."""
    path, entries = _reference(file)
    check_int("--retries", retries, ge=0, le=100, error=ParamError)
    timeout_s = _check_timeout(timeout)
    from bench.devices.vehicle.param_client import ParamClient  # pymavlink: once the input is checked

    with ParamClient.connect(connect, timeout_s=timeout_s) as client:
        if client.armed and not armed_ok:
            raise ParamError("the vehicle is armed: land first, or pass --armed-ok")
        with _progress("pushing") as bar:
            task = bar.add_task("push", total=len(entries))
            report = client.push(entries, retries=retries, progress=lambda done, _t: bar.update(task, completed=done))
    for name, reason in report.failed.items():
        typer.echo(f"  {name}: {reason}", err=True)
    if not report.ok:
        raise ParamError(f"{len(report.failed)} of {len(entries)} parameters from {path} not confirmed")
    typer.echo(f"pushed {len(report.confirmed)} parameters from {path}, all confirmed")


@params_app.command("diff")
def params_diff(
    file: Annotated[Path | None, typer.Argument(help=f"the reference .params file (default: {FIRMWARE_FILE})")] = None,
    connect: ConnectOpt = DEFAULT_CONNECT,
    timeout: TimeoutOpt = 10.0,
    show_all: Annotated[bool, typer.Option("--all", help="also list the vehicle's parameters FILE lacks")] = False,
) -> None:
    """Show how the vehicle's parameters differ from FILE. Exit status 1 if they differ."""
    from rich.console import Console
    from rich.table import Table

    from bench.devices.vehicle.params_file import DiffKind, diff_params

    path, reference = _reference(file)
    diffs = diff_params(reference, _pull(connect, timeout))
    extra = [d for d in diffs if d.kind is DiffKind.EXTRA]
    shown = diffs if show_all else [d for d in diffs if d.kind is not DiffKind.EXTRA]
    if shown:
        table = Table("parameter", str(path.name), "vehicle", "difference")
        for d in shown:
            table.add_row(
                d.name,
                d.reference.formatted_value() if d.reference else "-",
                d.other.formatted_value() if d.other else "-",
                d.kind.value,
            )
        Console().print(table)
    typer.echo(
        f"{len(diffs) - len(extra)} differences from {path}"
        + (f"; the vehicle has {len(extra)} more parameters" if extra and not show_all else "")
    )
    if shown:
        raise typer.Exit(1)  # like diff(1): status 1 when the files differ


@params_app.command("generate")
def params_generate(
    output: Annotated[
        Path | None, typer.Option("-o", "--output", help=f"where to write (default: {FIRMWARE_FILE})")
    ] = None,
    check: Annotated[
        bool, typer.Option("--check", help="write nothing; exit status 1 if the file differs from the generator")
    ] = False,
) -> None:
    """Regenerate the airframe file from the model and the simulated firmware's defaults.

    In a checkout the default is the committed file; an installed package's own copy is not
    rewritten (give -o).
    """
    from bench.devices.vehicle.params_file import diff_params, read_params, write_params
    from bench.shipped import IN_CHECKOUT
    from bench.sim.mavlink.airframe_file import FILE_COMMENT, generated_entries
    from bench.sim.mavlink.param_table import FIRMWARE_PARAMS

    if output is None and not check and not IN_CHECKOUT:
        raise ParamError(
            f"{FIRMWARE_PARAMS} belongs to the installed package: give -o FILE (or run from a checkout)", field="output"
        )
    path = output or FIRMWARE_PARAMS
    entries = generated_entries()
    if not check:
        write_params(path, entries, comment=FILE_COMMENT)
        typer.echo(f"wrote {len(entries)} parameters to {path}")
        return
    diffs = diff_params(entries, read_params(path))
    for d in diffs:
        typer.echo(f"{d.kind.value:>12}  {d.name}")
    typer.echo(f"{path}: {'up to date' if not diffs else f'{len(diffs)} differences from the generator'}")
    if diffs:
        raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    """Add ``params`` to the app."""
    app.add_typer(params_app, name="params")
