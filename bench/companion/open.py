"""Open the companion's devices from connection strings and run the loop (``bench companion``)."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from pathlib import Path

from bench.companion.decision import MODES, SOLVERS, Companion, Mode, Solver, resolve_mode
from bench.companion.shell import CompanionShell
from bench.connect import open_arms
from bench.devices.arms.base import ArmSet
from bench.devices.uri import MAVLINK_SCHEMES, parse
from bench.devices.vehicle.companion_link import CompanionLink
from bench.errors import UserError
from bench.telemetry.recorder import Recorder
from bench.vehicles import load_vehicle


def check_mode(mode: str) -> Mode:
    if mode not in MODES:
        raise UserError(f"--mode must be one of {', '.join(MODES)}, got {mode!r}", field="mode")
    return mode


def check_solver(solver: str) -> Solver:
    if solver not in SOLVERS:
        raise UserError(f"--solver must be one of {', '.join(SOLVERS)}, got {solver!r}", field="solver")
    return solver


@contextlib.contextmanager
def open_companion(
    vehicle_url: str,
    arms_url: str | None,
    mode: str = "adaptive",
    *,
    solver: str = "exact",
    recorder: Recorder | None = None,
    timeout_s: float = 15.0,
    echo: Callable[[str], None] | None = None,
    push_geometry_on_land: bool = False,
) -> Iterator[CompanionShell]:
    """``with open_companion(...) as shell: shell.run()``: the link and the arms are closed after.

    The firmware is what the flight controller's parameter list says (:attr:`CompanionLink.firmware`);
    against stock PX4 ``adaptive`` runs as ``morph`` (:func:`resolve_mode`), said in one line when the
    loop starts. ``push_geometry_on_land`` (stock PX4 only) hands the allocator the geometry after
    each landing; against the modified firmware it is said to do nothing.
    """
    checked = check_mode(mode)
    solver_checked = check_solver(solver)
    parse(vehicle_url, allowed=MAVLINK_SCHEMES)  # one-line error for a bad URL before anything opens
    if checked == "fixed" and arms_url is not None:
        raise UserError("--mode fixed has no arm servos: leave out --arms", field="arms")
    if checked != "fixed" and arms_url is None:
        raise UserError(f"--mode {checked} needs the arm servos: give --arms URL", field="arms")
    spec = load_vehicle()
    with contextlib.ExitStack() as stack:
        arms: ArmSet | None = None
        if arms_url is not None:
            arms = stack.enter_context(open_arms(arms_url, spec=spec, recorder=recorder))
        link = CompanionLink.connect(vehicle_url, timeout_s=timeout_s)
        stack.callback(link.close)
        firmware = link.firmware
        running, note = resolve_mode(checked, firmware)
        notes = [note] if note else []
        if push_geometry_on_land and firmware == "modified":
            notes.append(
                "--push-geometry-on-land does nothing here: the modified firmware takes the geometry in flight "
                "(MQ_ARMn_DEG, MQ_COG_X/Y in mode adaptive)"
            )
        companion = Companion(
            spec, running, solver=solver_checked, firmware=firmware, push_geometry_on_land=push_geometry_on_land
        )
        yield CompanionShell(companion, link, arms, recorder=recorder, echo=echo, notes=notes)


def companion_recorder(
    path: Path, mode: str, vehicle_url: str, arms_url: str | None, solver: str = "exact"
) -> Recorder:
    """A recorder for the companion's own log: the vehicle TOML and its settings as metadata."""
    from bench.telemetry.metadata import standard_metadata
    from bench.vehicles import vehicle_toml_text

    spec = {"companion": {"mode": mode, "solver": solver, "vehicle": vehicle_url, "arms": arms_url or ""}}
    metadata, attachments = standard_metadata(vehicle_toml_text(), spec=spec)
    return Recorder(path, metadata, attachments)
