"""`bench calibrate` and `bench stand ...`: the rotor test stand (thin: parse, call, present).

Exit status: 0 done, 2 a user error (bad spec, CSV, connection, lost link, a fit the quality
gates rejected, an e-stop the stand did not confirm), 3 a safety trip or a replay divergence in
strict mode stopped the sweep (the recording and plateaus are kept).
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
from collections.abc import Callable
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from bench import project, shipped
from bench.checks import check_int, check_number
from bench.commands.connect_opt import accept, connect_help, connect_option
from bench.devices.stand.base import LIMIT_RANGES
from bench.devices.stand.protocol import MAX_STREAM_HZ
from bench.errors import CalibrationError, DeviceError, SafetyTrip, SpecError, UserError

if TYPE_CHECKING:
    from rich.console import Console
    from rich.progress import Progress, TaskID

    from bench.trials.calibration.calibrate import CalibrationOutcome  # scipy and matplotlib: only when calibrating
    from bench.trials.calibration.spec import SweepSpec

DEFAULT_SPEC = shipped.SWEEPS / "default.toml"
#: a simulated stand's clock, stand seconds per wall second, unless the connection string gives one:
#: the Python twin's (the default sweep in about 35 s; at 20x a host stalled for half a second on a
#: loaded machine misses a plateau's deadline), and the emulated AVR's (simavr keeps about 4x)
SIM_TIME_SCALE = 10.0
SIM_TIME_SCALE_AVR = 4.0
DEFAULT_CONNECT = f"sim://?time_scale={SIM_TIME_SCALE:g}"
EXAMPLES = {
    "serial": "serial:///dev/ttyACM0?baud=1000000",
    "sim": "sim://?seed=1&gamma=8.9&time_scale=20 (the simulated stand; &firmware=avr: its real firmware, emulated)",
    "replay": "replay://REC.mcap (a recording)",
}
#: what each command takes: a recording can be read (identify, monitor) but not tared or stopped
READ_SCHEMES = ("serial", "sim", "replay")
DRIVE_SCHEMES = ("serial", "sim")
EXIT_STOPPED = 3

stand_app = typer.Typer(
    help="The rotor thrust stand: identify, tare, e-stop, monitor, calibration store.", no_args_is_help=True
)
ReadConnect = connect_option(EXAMPLES, READ_SCHEMES, DEFAULT_CONNECT, envvar="BENCH_STAND")
DriveConnect = connect_option(EXAMPLES, DRIVE_SCHEMES, DEFAULT_CONNECT, envvar="BENCH_STAND")


class Backend(StrEnum):
    sim = "sim"
    replay = "replay"


def _connection(connect: str | None, backend: Backend | None, recording: Path | None) -> str:
    if backend is Backend.replay or (backend is None and recording is not None):
        if recording is None:
            raise UserError("--backend replay needs --recording REC.mcap", field="recording")
        if connect is not None:
            raise UserError("give either --connect or --backend replay --recording, not both", field="connect")
        return f"replay://{recording}"
    if recording is not None:
        raise UserError("--recording goes with --backend replay", field="recording")
    if backend is Backend.sim and connect is not None and not connect.startswith("sim://"):
        raise UserError("--backend sim conflicts with --connect " + connect, field="connect")
    return DEFAULT_CONNECT if connect is None else connect  # an empty -c '' is refused by the parser


def _present(outcome: CalibrationOutcome, as_json: bool, source: str) -> None:
    if as_json:
        typer.echo(json.dumps(outcome.summary(), indent=2))
        return
    from rich.console import Console
    from rich.table import Table

    console = Console()
    fit = outcome.fit
    table = Table(title=f"rotor calibration: {source}", box=None, show_header=False)
    table.add_column(style="bold")
    table.add_column()
    if fit is not None:
        lo, hi = fit.gamma_ci95
        table.add_row("gamma (eq 3)", f"{fit.gamma_w_per_n1_5:.4f} W/N^1.5  (95 % CI {lo:.4f} .. {hi:.4f}; paper 8.9)")
        table.add_row("R^2 / RMSE", f"{fit.r2:.6f} / {fit.rmse_w:.3g} W")
        table.add_row(
            "points",
            f"{fit.n_points} used, {fit.n_excluded} left out (< {fit.min_thrust_n:g} N or "
            f"unsteady) of {len(outcome.plateaus)} plateaus",
        )
        if fit.exponent is not None:
            e = fit.exponent
            table.add_row(
                "free exponent", f"P = {e.a:.4g} f^{e.b:.4f}  (b 95 % CI {e.b_ci95[0]:.4f} .. {e.b_ci95[1]:.4f})"
            )
        o = fit.offset
        table.add_row("with offset", f"P = {o.c_w:.3g} W + {o.gamma_w_per_n1_5:.4f} f^1.5")
        if outcome.outliers:
            left = "left out of the fit" if outcome.outliers_dropped else "in the fit"
            table.add_row(
                "outliers", f"{len(outcome.outliers)} {left}: " + "; ".join(o.describe() for o in outcome.outliers)
            )
        table.add_row("quality", "REJECTED, not made current (why: on stderr)" if outcome.rejected else "passed")
    for label, path in (
        ("record", outcome.record_path),
        ("recording", outcome.recording_path),
        ("plot", outcome.plot_path),
        ("plateaus", outcome.plateaus_csv),
    ):
        if path is not None:
            table.add_row(label, str(path))
    if outcome.sweep is not None:
        stats = outcome.sweep.link_stats
        table.add_row("link", ", ".join(f"{k} {v}" for k, v in stats.items()))
    console.print(table)


def _out_dir(out: Path | None) -> Path:
    return out or project.current().output("out") / "calibration" / _dt.datetime.now().strftime("%Y%m%d-%H%M%S")


def calibrate(
    connect: str | None = typer.Option(
        None, "--connect", "-c", help=connect_help(EXAMPLES, READ_SCHEMES) + f" [default: {DEFAULT_CONNECT}]"
    ),
    backend: Backend | None = typer.Option(None, "--backend", help="sim, or replay with --recording"),
    recording: Path | None = typer.Option(None, "--recording", help="the MCAP to replay (--backend replay)"),
    spec_path: Path | None = typer.Option(
        None,
        "--spec",
        help="sweep spec TOML, or the name of a shipped one (sweeps/*.toml) "
        "(default: default; for a replay the recording's own)",
    ),
    out: Path | None = typer.Option(
        None, "-o", "--out", help="output folder (default: out/calibration/<time> in the project folder)"
    ),
    from_csv: Path | None = typer.Option(None, "--from-csv", help="fit an RCbenchmark / Tyto CSV log instead"),
    min_thrust_n: float | None = typer.Option(None, "--min-thrust", help="leave out plateaus below this, N"),
    settle_s: float = typer.Option(1.0, "--settle", help="CSV continuous logs: settling time dropped per step, s"),
    activate: bool | None = typer.Option(
        None, "--activate/--no-activate", help="make the record current [default: yes for serial:// and CSV]"
    ),
    drop_outliers: bool = typer.Option(
        False, "--drop-outliers", help="leave the outliers the quality gates find out of the fit (named in the record)"
    ),
    as_json: bool = typer.Option(False, "--json", help="print the fit as JSON"),
) -> None:
    """Calibrate the rotor power law P = gamma f^1.5 (eq 3) on the stand, a recording, or a CSV log.

    The fit must pass the quality gates (R^2, residuals, a plausible gamma, enough plateaus, no
    outliers) to be stored as usable; one that fails is stored as rejected, never made current,
    and the command exits with status 2 saying why.
    """
    if min_thrust_n is not None:
        check_number("--min-thrust", min_thrust_n, ge=0, le=LIMIT_RANGES["thrust_n_max"][1], unit="N")
    check_number("--settle", settle_s, ge=0, le=60.0, unit="s")
    out_dir = _out_dir(out)
    if from_csv is not None:
        if connect is not None or backend is not None or recording is not None or spec_path is not None:
            raise UserError(
                "--from-csv fits a log: it takes no --connect/--backend/--recording/--spec", field="from_csv"
            )
        from bench.trials.calibration.calibrate import calibrate_csv

        outcome = calibrate_csv(
            from_csv,
            out_dir,
            min_thrust_n=1.5 if min_thrust_n is None else min_thrust_n,
            settle_s=settle_s,
            activate=True if activate is None else activate,
            drop_outliers=drop_outliers,
        )
        _present(outcome, as_json, str(from_csv))
        _refuse_rejected(outcome)
        return
    connection = _connection(connect, backend, recording)
    cs = accept(connection, READ_SCHEMES)
    fast = None
    if cs.scheme == "sim" and cs.option("time_scale") is None:
        # the simulated stand's clock runs fast unless asked otherwise: the default sweep in seconds, not minutes
        scale = SIM_TIME_SCALE_AVR if cs.option("firmware") == "avr" else SIM_TIME_SCALE
        connection += f"{'&' if '?' in connection else '?'}time_scale={scale:g}"
        cs = accept(connection, READ_SCHEMES)
        fast = f"simulated stand at {scale:g}x real time (add ?time_scale=1 for real time)"
    spec = _sweep_spec(spec_path, cs.target if cs.scheme == "replay" else None)
    if min_thrust_n is not None:
        spec = dataclasses.replace(spec, min_thrust_n=min_thrust_n)
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from bench.connect import open_stand
    from bench.trials.calibration.calibrate import calibrate_stand, prepare_output

    with open_stand(
        connection, limits=spec.limits, slew_us_per_s=spec.slew_us_per_s, watchdog_s=spec.watchdog_s
    ) as stand:
        prepare_output(out_dir)  # before the sweep: a run must never end with nowhere to write
        if fast is not None and not as_json:  # said once the stand is up: a bad string stays one line
            typer.echo(fast, err=True)
        err = Console(stderr=True)
        with Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            TextColumn("{task.fields[step]}"),
            TimeElapsedColumn(),
            console=err,
            disable=as_json,
            transient=True,
        ) as bar:
            task = bar.add_task(f"sweep {spec.name}", total=1.0, step="")
            outcome = calibrate_stand(
                stand,
                spec,
                out_dir,
                source_path=connection,
                activate=(cs.scheme == "serial") if activate is None else activate,
                progress=_progress(bar, task, err, quiet=as_json),
                drop_outliers=drop_outliers,
            )
    _present(outcome, as_json, connection)
    if outcome.divergence_report:
        typer.echo(f"warning: commands diverged from the recording\n{outcome.divergence_report}", err=True)
        if outcome.fit is None and outcome.sweep is not None and outcome.sweep.stopped_by is None:
            raise UserError(
                f"not fitted: the commands are not the recording's; kept the recording {outcome.recording_path}",
                field="connect",
            )
    sweep = outcome.sweep
    if sweep is not None and sweep.stopped_by is not None:
        stop = sweep.stopped_by
        kept = f"kept {len(outcome.plateaus)} plateaus and the recording {outcome.recording_path}"
        if isinstance(stop, UserError):
            raise UserError(f"sweep stopped: {stop} ({kept})", field=stop.field)
        what = f"by a safety trip ({stop.limit}): {stop}" if isinstance(stop, SafetyTrip) else f"by {stop}"
        typer.echo(f"error: sweep stopped {what}; throttle cut, e-stop latched; {kept}", err=True)
        raise SystemExit(EXIT_STOPPED)  # not typer.Exit: bench.cli runs click with standalone_mode=False
    _refuse_rejected(outcome)


def _progress(bar: Progress, task: TaskID, err: Console, *, quiet: bool) -> Callable[[float, str], None]:
    """The sweep's progress: the bar on a terminal; else one plain line per step (a log, a pipe, CI)."""
    if err.is_terminal or quiet:
        return lambda f, text: bar.update(task, completed=f, step=text)
    last = [""]

    def line(f: float, text: str) -> None:
        if text != last[0]:
            last[0] = text
            err.print(f"{100 * f:5.1f} %  {text}", markup=False, highlight=False)

    return line


def _sweep_spec(spec_path: Path | None, replayed: str | None) -> SweepSpec:
    """The sweep to run: ``--spec``, else the default; a replay checks it against the recording's own.

    A replay needs the spec it was recorded with (its commands are compared with the recorded
    ones), so without ``--spec`` it takes the recording's, and a ``--spec`` that differs is
    refused up front rather than reported as a dump of diverging commands.
    """
    from bench.trials.calibration.spec import load_sweep_spec, recorded_sweep_spec, spec_differences

    recorded = recorded_sweep_spec(replayed) if replayed is not None else None
    if spec_path is None:
        return recorded if recorded is not None else load_sweep_spec(DEFAULT_SPEC)
    spec = load_sweep_spec(shipped.find_spec(spec_path, shipped.SWEEPS, "sweep spec"))
    if recorded is not None:
        differ = spec_differences(spec, recorded)
        if differ:
            shown = ", ".join(differ[:6]) + (" ..." if len(differ) > 6 else "")
            raise SpecError(
                f"--spec {spec_path} differs from the sweep spec recorded in {replayed} "
                f"({spec.name!r} vs {recorded.name!r}: {shown}); leave out --spec to replay with the recorded one",
                field="spec",
            )
    return spec


def _refuse_rejected(outcome: CalibrationOutcome) -> None:
    """Exit status 2 naming the failed gates, when the quality gates rejected the fit."""
    if outcome.rejected:
        raise CalibrationError(
            f"fit rejected, not made current: {'; '.join(outcome.rejected_because)}; "
            f"kept as the rejected record {outcome.record_path}",
            field="fit",
        )


@stand_app.command("identify")
def identify(connect: str = ReadConnect) -> None:
    """Ask the stand who it is (vendor, model, serial, firmware, protocol)."""
    accept(connect, READ_SCHEMES)  # a bad string is one line before the rig (and its twins) is imported
    from bench.connect import open_stand

    with open_stand(connect) as stand:
        info = stand.info
        typer.echo(f"{info.stand_id}  firmware {info.firmware}  protocol {info.protocol_version}")


@stand_app.command("tare")
def tare(connect: str = DriveConnect) -> None:
    """Zero the load cells (the motor must be stopped)."""
    accept(connect, DRIVE_SCHEMES)  # a recording's samples are tared already; there is nothing to zero
    from bench.connect import open_stand

    with open_stand(connect) as stand:
        result = stand.tare()
        typer.echo(
            f"tared: thrust offset {result.thrust_offset_n:.4f} N, torque offset {result.torque_offset_n_m:.5f} N m"
        )


@stand_app.command("estop")
def estop(connect: str = connect_option(EXAMPLES, ("serial",), None, envvar="BENCH_STAND")) -> None:
    """Throttle to minimum and latch the stand's e-stop, straight onto the port (no handshake).

    Exit status 2 when the stand does not confirm (OK,ESTOP) within half a second.
    """
    cs = accept(connect, ("serial",))
    from bench.devices.stand.hw import DEFAULT_BAUD, ESTOP_CONFIRM_S, send_estop

    if not send_estop(cs.target, cs.baud(DEFAULT_BAUD)):
        raise DeviceError(
            f"e-stop sent to {cs.target}, not confirmed: no OK,ESTOP within {ESTOP_CONFIRM_S:g} s "
            "(is the stand on this port, powered, at this baud?); cut its power if in doubt",
            field="connect",
        )
    typer.echo(f"e-stop sent to {cs.target}, confirmed by the stand")


@stand_app.command("monitor")
def monitor(
    connect: str = ReadConnect,
    seconds: float = typer.Option(2.0, help="stand time to stream, s"),
    rate_hz: int = typer.Option(100, "--rate", help=f"stream rate, Hz (1..{MAX_STREAM_HZ})"),
) -> None:
    """Stream with the motor stopped and show the link counters and mean readings."""
    check_number("--seconds", seconds, gt=0, le=600, unit="s")
    check_int("--rate", rate_hz, ge=1, le=MAX_STREAM_HZ)
    accept(connect, READ_SCHEMES)
    from bench.connect import open_stand

    with open_stand(connect) as stand:
        stand.start_stream(rate_hz)
        first = stand.next_sample()
        n, sums = 1, [first.thrust_n, first.voltage_v, first.current_a, first.motor_temp_c]
        last = first
        while last.t_s - first.t_s < seconds:
            last = stand.next_sample()
            n += 1
            for i, v in enumerate((last.thrust_n, last.voltage_v, last.current_a, last.motor_temp_c)):
                sums[i] += v
        stand.stop_stream()
        span = last.t_s - first.t_s
        typer.echo(
            f"{n} samples over {span:.3f} s of stand time ({(n - 1) / span if span else 0:.1f} Hz); "
            f"mean thrust {sums[0] / n:.3f} N, {sums[1] / n:.3f} V, {sums[2] / n:.3f} A, "
            f"{sums[3] / n:.1f} degC"
        )
        typer.echo("link: " + ", ".join(f"{k} {v}" for k, v in stand.stats.as_dict().items()))


@stand_app.command("calibrations")
def calibrations() -> None:
    """List the calibration store; * marks the record in use, rejected fits say so.

    A damaged record is listed as such and the command exits with status 2 naming it.
    """
    from rich.console import Console
    from rich.table import Table

    from bench.trials.calibration.store import calibration_dir, current_record, scan_store, where
    from bench.vehicles import load_vehicle

    folder = calibration_dir()
    if not folder.exists():
        gamma = load_vehicle().rotor.gamma_w_per_n1_5
        typer.echo(
            f"no calibration store at {where(folder)}: the model uses the vehicle spec's gamma = {gamma:g} W/N^1.5 "
            "(the paper's eq 23); `bench calibrate` writes the first record there"
        )
        return
    records, damaged = scan_store()
    current: str | None = None
    damaged_current: CalibrationError | None = None
    try:
        found = current_record()
        current = None if found is None else found[0].name
    except CalibrationError as exc:
        damaged_current = exc
    table = Table(title=f"calibrations in {calibration_dir()}")
    for col in ("", "record", "created", "source", "gamma", "95 % CI", "R^2", "n", "status"):
        table.add_column(col)
    for path, rec in records:
        table.add_row(
            "*" if path.name == current else "",
            path.stem,
            rec.created_utc,
            rec.source,
            f"{rec.gamma_w_per_n1_5:.4f}",
            f"{rec.gamma_ci95[0]:.4f} .. {rec.gamma_ci95[1]:.4f}",
            f"{rec.r2:.5f}",
            str(rec.n_points),
            "accepted" if rec.accepted else "[red]rejected[/red]",
        )
    for path, _exc in damaged:
        table.add_row("", path.stem, "", "", "", "", "", "", "[red]damaged[/red]")
    Console().print(table)
    if damaged:
        names = ", ".join(p.name for p, _ in damaged)
        raise CalibrationError(f"{len(damaged)} damaged record(s) in the store: {names} ({damaged[0][1]})")
    if damaged_current is not None:
        raise damaged_current


@stand_app.command("use")
def use(record: str = typer.Argument(..., help="record name (file name in the store)")) -> None:
    """Make a calibration record the one the model uses."""
    from bench.trials.calibration.store import set_current

    path = set_current(record)
    typer.echo(f"current calibration: {path}")


@stand_app.command("sim")
def stand_sim(
    link: Path | None = typer.Option(None, "--link", help="also make this path a symlink to the pty"),
    seed: int = typer.Option(0, help="seed of the stand's noise"),
    gamma: float = typer.Option(8.9, help="the simulated rotor's true gamma, W/N^1.5 (eq 3)"),
    time_scale: float = typer.Option(1.0, help="simulated seconds per wall second"),
    firmware: bool = typer.Option(
        False,
        "--firmware",
        help="run the stand's own firmware (firmware/stand, `make firmware`) on an emulated board "
        "instead of the Python twin; the same physics feeds it",
    ),
) -> None:
    """Serve a simulated stand on a pty until Ctrl-C or SIGTERM; prints its port on the first line."""
    import signal
    import threading

    from bench.connect import check_stand_twin
    from bench.sim.stand.avr import start_avr_stand
    from bench.sim.stand.server import IDLE_W_DEFAULT, start_sim_stand

    check_stand_twin(gamma, IDLE_W_DEFAULT, time_scale, seed)
    start = start_avr_stand if firmware else start_sim_stand
    sim = start(link, seed=seed, gamma=gamma, idle_w=IDLE_W_DEFAULT, time_scale=time_scale)
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        typer.echo(sim.port_path)
        while sim.running and not stop.wait(0.5):
            pass
    finally:
        sim.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def register(app: typer.Typer) -> None:
    """Add `bench calibrate` and `bench stand ...` to the app."""
    app.command("calibrate")(calibrate)
    app.add_typer(stand_app, name="stand")
