"""CLI commands of the model area: ``bench morphology`` and ``bench paper-grid`` (parse, call, present).

The model (numpy, the solvers) is imported inside the commands, the solvers once the payload is
checked: no other ``bench`` command pays for them at start-up, nor does a bad ``--payload-mass``.
"""

from __future__ import annotations

import json
import time
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from bench.bounds import FLIGHT_PAYLOAD
from bench.errors import InfeasiblePayload

if TYPE_CHECKING:
    import numpy as np
    from rich.console import Console

    from bench.model.metrics import MorphologyFigures
    from bench.model.morphology import MorphologyResult
    from bench.model.morphology.result import ThrustViolation
    from bench.model.vehicle import Payload, VehicleSpec


class Method(StrEnum):
    exact = "exact"
    paper = "paper"


VehicleOpt = Annotated[Path | None, typer.Option("--vehicle", help="Vehicle TOML (default: the paper's).")]
NoSpacingOpt = Annotated[bool, typer.Option("--no-spacing", help="Drop the rotor-spacing constraint.")]


def register(app: typer.Typer) -> None:
    """Add ``paper-grid`` and ``morphology`` to the app."""
    app.command("paper-grid")(paper_grid)
    app.command("morphology")(morphology)


def _spec(vehicle: Path | None, no_spacing: bool) -> VehicleSpec:
    """The vehicle, with gamma from the calibration in use (``bench stand use``; 8.9 by default)."""
    from bench.trials.calibration.store import load_vehicle_calibrated

    spec = load_vehicle_calibrated(vehicle)
    return spec.without_spacing() if no_spacing else spec


def _console() -> Console:
    """Rich console; when not a terminal (a pipe, a file) wide enough for the tables."""
    from rich.console import Console

    console = Console()
    return console if console.is_terminal else Console(width=110)


def _figure_json(fig: MorphologyFigures) -> dict[str, Any]:
    return {
        "theta_deg": [round(float(v), 6) for v in fig.theta_deg],
        "thrust_n": [round(float(v), 6) for v in fig.thrust_n],
        "efficiency": float(fig.efficiency),  # N/W, eq (7)
        "efficiency_rel": float(fig.efficiency_rel),
        "controllability": float(fig.controllability),
        "power_w": float(fig.power_w),
        "flight_time_min": float(fig.flight_time_min),
    }


def _x_json(x_fig: MorphologyFigures, violation: ThrustViolation | None) -> dict[str, Any]:
    """The X configuration's figures; when it cannot hover, its thrusts and why, the rest null."""
    doc = _figure_json(x_fig)
    if violation is not None:
        doc.update(dict.fromkeys(("efficiency", "efficiency_rel", "controllability", "power_w", "flight_time_min")))
    doc.update(feasible=violation is None, infeasible=None if violation is None else str(violation))
    return doc


def _fmt4(values: np.ndarray, digits: int) -> str:
    """Four values as one compact cell, e.g. ``12.9/83.1/83.1/12.9``."""
    return "/".join(f"{v + 0.0:.{digits}f}" for v in values)


def _flight_payload(mass_kg: float, at_m: tuple[float, float]) -> Payload:
    """The payload of ``--payload-mass`` / ``--payload-at`` inside what the bench flies (bench.bounds)."""
    from bench.model.vehicle import Payload

    return Payload(FLIGHT_PAYLOAD.check_mass("--payload-mass", mass_kg), FLIGHT_PAYLOAD.check_at("--payload-at", at_m))


def morphology(
    payload_mass: Annotated[float, typer.Option("--payload-mass", help="Payload mass, kg.")] = 0.0,
    payload_at: Annotated[
        tuple[float, float], typer.Option("--payload-at", help="Payload centre x y in the body frame (FRD), m.")
    ] = (0.0, 0.0),
    method: Annotated[Method, typer.Option("--method", help="exact (default) or the paper's eq (10).")] = Method.exact,
    no_spacing: NoSpacingOpt = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the figures as JSON.")] = False,
    vehicle: VehicleOpt = None,
    theta_deg: Annotated[
        tuple[float, float, float, float] | None,
        typer.Option(
            "--theta-deg",
            help="Evaluate these four arm angles (deg, eq (1) of the paper: each arm turned from its "
            "quarter's first axis, all the same way about z) instead of solving.",
        ),
    ] = None,
) -> None:
    """The optimal arm angles for a payload (max efficiency, then controllability), beside the X configuration."""
    spec = _spec(vehicle, no_spacing)
    payload = _flight_payload(payload_mass, payload_at)
    import numpy as np

    from bench.model.geometry import X_CONFIG_RAD
    from bench.model.metrics import evaluate
    from bench.model.morphology import evaluate_morphology, optimal_morphology
    from bench.model.morphology.result import thrust_violation

    t0 = time.perf_counter()  # a method whose answer cannot fly raises (exit 2): it is never printed
    if theta_deg is not None:
        result = evaluate_morphology(spec, np.radians(np.asarray(theta_deg, dtype=float)), payload)
    else:
        result = optimal_morphology(spec, payload, method=method.value)
    solve_time_s = time.perf_counter() - t0
    x_fig = evaluate(spec, X_CONFIG_RAD, payload)
    x_bad = thrust_violation(x_fig.thrust_n, spec.rotor.max_thrust_n)
    if as_json:
        doc = _figure_json(result.figures)
        doc.update(
            solve_time_s=solve_time_s,
            method=result.method,
            equal_thrust_reachable=result.equal_thrust_reachable,
            x_config=_x_json(x_fig, x_bad),
        )
        typer.echo(json.dumps(doc, indent=2))
        return
    _print_result(result, x_fig, x_bad, solve_time_s)


def _print_result(
    result: MorphologyResult, x_fig: MorphologyFigures, x_bad: ThrustViolation | None, solve_time_s: float
) -> None:
    import numpy as np
    from rich import box
    from rich.table import Table

    fig = result.figures
    p = result.payload
    title = f"morphology ({result.method}) for {p.mass_kg:g} kg at ({p.pos_body_m[0]:g}, {p.pos_body_m[1]:g}) m" + (
        "" if result.spec.min_rotor_spacing_m is None else f", rotors >= {result.spec.min_rotor_spacing_m:g} m apart"
    )
    table = Table(title=title, header_style="bold", box=box.SIMPLE_HEAD)
    table.add_column("")
    table.add_column(result.method, justify="right")
    table.add_column("X configuration", justify="right")

    def x(text: str) -> str:  # the X configuration's figure, unless it cannot hover this payload
        return text if x_bad is None else "-"

    table.add_row("theta (deg)", _fmt4(fig.theta_deg, 2), _fmt4(x_fig.theta_deg, 2))
    table.add_row(
        "thrust (N)",
        _fmt4(fig.thrust_n, 3),
        _fmt4(x_fig.thrust_n, 3) if x_bad is None else f"cannot hover: {x_bad.brief()}",
    )
    table.add_row("efficiency eta (N/W)", f"{fig.efficiency:.6f}", x(f"{x_fig.efficiency:.6f}"))
    table.add_row("eta / eta of equal thrusts", f"{fig.efficiency_rel:.6f}", x(f"{x_fig.efficiency_rel:.6f}"))
    table.add_row("controllability C (rad/s^2/N)", f"{fig.controllability:.4f}", x(f"{x_fig.controllability:.4f}"))
    table.add_row("hover power (W)", f"{fig.power_w:.2f}", x(f"{x_fig.power_w:.2f}"))
    table.add_row("flight time (min)", f"{fig.flight_time_min:.2f}", x(f"{x_fig.flight_time_min:.2f}"))
    if result.method != "given":
        table.add_row("solve time (ms)", f"{solve_time_s * 1e3:.2f}", "")
    console = _console()
    console.print(table)
    notes = [f"equal thrusts reachable: {'yes' if result.equal_thrust_reachable else 'no'}"]
    for twin in result.mirror_twins_rad:
        notes.append(f"equally good mirror twin: {_fmt4(np.degrees(twin), 2)} deg")
    console.print("; ".join(notes))


def paper_grid(
    payload_mass: Annotated[float, typer.Option("--payload-mass", help="Payload mass, kg.")] = 1.0,
    no_spacing: NoSpacingOpt = False,
    vehicle: VehicleOpt = None,
) -> None:
    """Optimal morphologies for the paper's payload grid (+x, +y, diagonal; 0-20 cm) against the X configuration."""
    spec = _spec(vehicle, no_spacing)
    _flight_payload(payload_mass, (0.0, 0.0))
    from rich import box
    from rich.table import Table

    from bench.model.geometry import X_CONFIG_RAD
    from bench.model.metrics import evaluate
    from bench.model.morphology import optimal_morphology, paper_payload_cases
    from bench.model.morphology.result import thrust_violation

    table = Table(
        title=f"optimal morphology vs X configuration, {payload_mass:g} kg payload "
        f"(gamma {spec.rotor.gamma_w_per_n1_5:g} W/N^1.5)",
        header_style="bold",
        box=box.SIMPLE_HEAD,
    )
    for col in ("dir", "cm", "theta (deg)", "eta (N/W)", "C", "power (W)", "saved %", "flight (min)", "gained (min)"):
        table.add_column(col, justify="right", no_wrap=True)
    rows, uncarried = [], []
    for case in paper_payload_cases(payload_mass):
        try:
            fig = optimal_morphology(spec, case.payload).figures
        except InfeasiblePayload as exc:
            uncarried.append((case, exc))
            continue
        x_fig = evaluate(spec, X_CONFIG_RAD, case.payload)
        x_flies = thrust_violation(x_fig.thrust_n, spec.rotor.max_thrust_n) is None
        rows.append(
            (
                case.direction,
                f"{case.distance_m * 100:g}",
                _fmt4(fig.theta_deg, 1),
                f"{fig.efficiency:.5f}",
                f"{fig.controllability:.2f}",
                f"{fig.power_w:.1f}",
                f"{100.0 * (1.0 - fig.power_w / x_fig.power_w):.2f}" if x_flies else "X cannot hover",
                f"{fig.flight_time_min:.2f}",
                f"{fig.flight_time_min - x_fig.flight_time_min:+.2f}" if x_flies else "",
            )
        )
    if uncarried:  # a grid the vehicle cannot carry is no table: one line, exit status 2
        where = ", ".join(f"{c.direction} {c.distance_m * 100:g} cm" for c, _ in uncarried)
        raise InfeasiblePayload(
            f"{len(uncarried)} of {len(rows) + len(uncarried)} cases of the grid cannot be carried ({where}): "
            f"{uncarried[0][1]}",
            field="payload_mass",
        )
    for row in rows:
        table.add_row(*row)
    console = _console()
    console.print(table)
    console.print(
        "theta as in the paper's eq (1) (each arm from its quarter's first axis, all turning the same way); "
        "eta = thrust / power (eq 7); C in (rad/s^2)/N; power is the hover power; 'saved' and 'gained' are "
        "against the X configuration (all arms at 45 deg)."
    )
