"""``bench trial hover|grasp``: scripted flights from a trial spec, on the simulated bench or a real vehicle."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Annotated, Any

import typer

from bench.commands.live_opt import DEFAULT_LIVE_PORT, LiveOpt, LivePortOpt, LiveSaveOpt, live_view
from bench.errors import UserError

trial_app = typer.Typer(
    help="Scripted flights (trial specs in trials/*.toml), flown through MAVSDK with the companion.",
    no_args_is_help=True,
)

SpecArg = Annotated[
    Path | None,
    typer.Argument(
        help="trial spec TOML, or the name of a shipped one (trials/*.toml: hover_offset); flags override it"
    ),
]
VehicleOpt = Annotated[
    str | None, typer.Option(help="morphing | morphing-conventional | fixed (the paper's three) | morphing-at-x")
]
SolverOpt = Annotated[
    str | None, typer.Option(help="the companion's morphology solver: exact | paper (eq 10 in the loop)")
]
FirmwareOpt = Annotated[
    str | None,
    typer.Option(
        help="the simulated firmware: modified (the MQ_* contract) | stock (PX4 as it ships; default: the "
        "vehicle's own, stock for fixed and morphing-conventional)"
    ),
]
MassOpt = Annotated[float | None, typer.Option("--payload-mass", help="payload mounted from the start, kg")]
AtOpt = Annotated[tuple[float, float] | None, typer.Option("--payload-at", help="its body x, y in m")]
DurationOpt = Annotated[float | None, typer.Option("--duration", help="hover: the hold, s")]
MissionOpt = Annotated[
    bool, typer.Option("--mission", help='fly it as a MAVLink mission (the spec\'s flown_as = "mission")')
]
SeedOpt = Annotated[int | None, typer.Option(help="seed of the simulator's noise, gusts and rotor spread")]
RecordOpt = Annotated[
    Path | None,
    typer.Option("--record", "-o", help="the MCAP file (default trial-KIND-TIME.mcap in the project folder)"),
]
JsonOpt = Annotated[bool, typer.Option("--json", help="print the summary as JSON on stdout")]
ConnectOpt = Annotated[
    str | None, typer.Option(help="fly a real vehicle or an outside simulator, e.g. udpin://0.0.0.0:14540")
]
ArmsOpt = Annotated[
    str | None,
    typer.Option(help="with --connect: run the companion here on these arm servos (e.g. serial:///dev/ttyUSB0)"),
]
CompanionLinkOpt = Annotated[
    str | None, typer.Option(help="with --arms: the companion's own MAVLink link [default: udpin://0.0.0.0:14541]")
]
#: the spec key each flag sets, spelled as the flag: a bad value is named as the user typed it
FLAG_OF = {
    "vehicle": "--vehicle",
    "solver": "--solver",
    "firmware": "--firmware",
    "seed": "--seed",
    "flight.hover_s": "--duration",
    "payload.mass_kg": "--payload-mass",
    "payload.at_m": "--payload-at",
}
#: exit status of a trial that ended early for a safety reason (2 is bad input)
EXIT_ABORTED = 3


def _run(
    kind: str,
    spec_path: Path | None,
    overrides: dict[str, Any],
    record: Path | None,
    as_json: bool,
    connect: str | None,
    arms: str | None = None,
    companion_link: str | None = None,
    live: str | None = None,
    live_port: int = DEFAULT_LIVE_PORT,
    live_save: Path | None = None,
) -> None:
    from bench import project, shipped
    from bench.trials.spec import load_trial_spec

    if spec_path is not None:
        spec_path = shipped.find_spec(spec_path, shipped.TRIALS, "trial spec")
    spec = load_trial_spec(spec_path, kind=kind, overrides=overrides, spelled=FLAG_OF)
    from bench.devices.uri import MAVLINK_SCHEMES, parse

    if connect is not None:
        parse(connect, allowed=MAVLINK_SCHEMES)  # a bad URL is one line before anything is created
    if (arms is not None or companion_link is not None) and connect is None:
        raise UserError("--arms and --companion-link go with --connect (the simulated bench has its own)", field="arms")
    if arms is not None:
        parse(arms, allowed=("serial", "sim"))
    if companion_link is not None:
        parse(companion_link, allowed=MAVLINK_SCHEMES)
    out = record or project.current().output(f"trial-{kind}-{time.strftime('%Y%m%d-%H%M%S')}.mcap")
    if out.exists() and out.is_dir():
        raise UserError(f"--record {out}: is a directory", field="record")
    if not out.parent.is_dir():
        raise UserError(f"cannot create recording {out}: No such file or directory", field="record")
    from bench.trials.trial import run_trial  # the rig, the companion, MAVSDK: once the input is checked

    with live_view(live, live_port, live_save) as tap:
        typer.echo(_what_it_flies(spec, spec_path), err=True)  # once the live view (if any) is up
        summary = run_trial(
            spec,
            out,
            connect=connect,
            arms=arms,
            companion_link=companion_link,
            progress=lambda line: typer.echo(line, err=True),
            on_recorder=tap,
        )
    if summary["aborted"]:  # said first, before any figure
        typer.echo(f"trial aborted: {summary['aborted']} (the figures are of the flight before the abort)", err=True)
    if as_json:
        typer.echo(json.dumps(summary, indent=2, allow_nan=False, default=_finite))
    else:
        _table(summary)
    if summary["aborted"]:
        raise typer.Exit(EXIT_ABORTED)


def _what_it_flies(spec: Any, spec_path: Path | None) -> str:
    """The first line of a trial: what it flies, in the spec's own terms (and where it came from)."""
    payload = (
        f"{spec.payload_mass_kg:g} kg payload at ({spec.payload_at_m[0]:g}, {spec.payload_at_m[1]:g}) m"
        if spec.payload_mass_kg > 0
        else "no payload"
    )
    hold = f"{spec.hover_s:g} s hold" if spec.kind == "hover" else f"grab {spec.pickup_mass_kg:g} kg, carry, drop"
    source = f"spec {spec_path}" if spec_path is not None else "no spec given: the defaults and flags"
    if spec_path is None and spec.kind == "hover":
        source += " (the README's 1 kg at 15 cm is trials/hover_offset.toml)"
    return (
        f"{spec.kind} trial: {spec.variant.name}, {payload}, {hold} at {spec.takeoff_alt_m:g} m, seed {spec.seed}; "
        f"{source}"
    )


def _finite(value: object) -> object:
    return None if isinstance(value, float) and not math.isfinite(value) else str(value)


def _table(summary: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    title = f"{summary['kind']} trial, {summary['vehicle']}, seed {summary['seed']}"
    if summary["aborted"]:
        title = f"ABORTED ({summary['aborted']}): {title}, the flight before the abort"
    table = Table(title=title)
    table.add_column("figure")
    table.add_column("value", justify="right")

    def xyz(d: dict[str, float] | None) -> str:
        return "-" if d is None else " / ".join(f"{100 * d[a]:.1f}" for a in "xyz") + " cm"

    phases = summary.get("phases") or {}
    takeoff, morph, hold = phases.get("takeoff") or {}, phases.get("morph"), phases.get("hold") or {}
    rows = [
        ("take-off: max tilt", _num(takeoff.get("tilt_max_deg"), "{:.1f} deg")),
        ("take-off: altitude overshoot", _num(takeoff.get("altitude_overshoot_m"), "{:.1f} cm", scale=100.0)),
        ("take-off to the hold", _num(takeoff.get("to_hold_s"), "{:.1f} s")),
    ]
    if morph is not None:
        rows.append(("morph", f"{_num(morph.get('duration_s'), '{:.1f} s')}, {morph.get('moves', 0)} move(s)"))
    rows.append(
        ("hold measured", f"{_num(hold.get('duration_s'), '{:.1f} s')} of {_num(hold.get('window_s'), '{:.1f} s')}")
    )
    if summary.get("crash"):
        crash = summary["crash"]
        rows.append(("crashed", f"{crash['t_s']:.1f} s after the take-off command, in the {crash['phase']}"))
    rows += [
        ("position error RMS x/y/z", xyz(summary.get("position_error_rms_m"))),
        ("position error max x/y/z", xyz(summary.get("position_error_max_m"))),
        ("thrust spread (max/min)", _num(summary.get("thrust_spread"), "{:.3f}")),
        ("mean rotor power", _num(summary.get("mean_power_w"), "{:.0f} W")),
        ("flight time", _num(summary.get("flight_time_min"), "{:.1f} min")),
        ("arms", "/".join(f"{t:.1f}" for t in summary.get("theta_deg", [])) + " deg"),
        ("mass estimate error", _num(summary.get("mass_error_rel"), "{:+.1%}")),
        ("CoG estimate error", _num(summary.get("cog_error_m"), "{:.1f} mm", scale=1000.0)),
        ("recording", summary["recording"]),
    ]
    for event in summary.get("events", []):
        rows.append((f"{event['event']} at {event['t_s']:.1f} s", _event_text(event)))
    for name, value in rows:
        table.add_row(name, value)
    Console(stderr=False).print(table)


def _event_text(e: dict[str, Any]) -> str:
    mass = f"{_num(e['mass_before_kg'], '{:.2f}')} -> {_num(e['mass_after_kg'], '{:.2f}')} kg"
    return f"{mass}, settled in {_num(e['estimate_settled_s'], '{:.1f} s')}"


def _num(value: Any, fmt: str, scale: float = 1.0) -> str:
    return "-" if value is None else fmt.format(value * scale)


@trial_app.command("hover")
def trial_hover(
    spec: SpecArg = None,
    vehicle: VehicleOpt = None,
    solver: SolverOpt = None,
    firmware: FirmwareOpt = None,
    payload_mass: MassOpt = None,
    payload_at: AtOpt = None,
    duration: DurationOpt = None,
    seed: SeedOpt = None,
    mission: MissionOpt = False,
    record: RecordOpt = None,
    as_json: JsonOpt = False,
    connect: ConnectOpt = None,
    arms: ArmsOpt = None,
    companion_link: CompanionLinkOpt = None,
    live: LiveOpt = None,
    live_port: LivePortOpt = DEFAULT_LIVE_PORT,
    live_save: LiveSaveOpt = None,
) -> None:
    """Take off, hold the setpoint for the given time with the payload mounted, land."""
    flags: dict[str, Any] = {"vehicle": vehicle, "solver": solver, "firmware": firmware, "seed": seed}
    flags["flight.hover_s"] = duration
    flags |= {"payload.mass_kg": payload_mass, "payload.at_m": payload_at, "flown_as": "mission" if mission else None}
    _run("hover", spec, flags, record, as_json, connect, arms, companion_link, live, live_port, live_save)


@trial_app.command("grasp")
def trial_grasp(
    spec: SpecArg = None,
    vehicle: VehicleOpt = None,
    solver: SolverOpt = None,
    firmware: FirmwareOpt = None,
    payload_mass: MassOpt = None,
    payload_at: AtOpt = None,
    seed: SeedOpt = None,
    mission: MissionOpt = False,
    record: RecordOpt = None,
    as_json: JsonOpt = False,
    connect: ConnectOpt = None,
    arms: ArmsOpt = None,
    companion_link: CompanionLinkOpt = None,
    live: LiveOpt = None,
    live_port: LivePortOpt = DEFAULT_LIVE_PORT,
    live_save: LiveSaveOpt = None,
) -> None:
    """Hover, grab the object with the gripper (DO_GRIPPER), carry it, release it, land."""
    flags: dict[str, Any] = {"vehicle": vehicle, "solver": solver, "firmware": firmware, "seed": seed}
    flags |= {"payload.mass_kg": payload_mass, "payload.at_m": payload_at, "flown_as": "mission" if mission else None}
    _run("grasp", spec, flags, record, as_json, connect, arms, companion_link, live, live_port, live_save)


def register(app: typer.Typer) -> None:
    """Add ``trial`` to the app."""
    app.add_typer(trial_app, name="trial")
