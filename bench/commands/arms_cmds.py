"""`bench arms ...`: scan the bus, show status, move, torque on/off, reboot (thin: parse, call, present)."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from enum import StrEnum
from typing import TYPE_CHECKING

import typer

from bench.checks import check_int, check_number
from bench.commands.connect_opt import accept, connect_option
from bench.errors import DeviceError, ServoFault

if TYPE_CHECKING:
    from rich.table import Table

    from bench.devices.arms import ArmSet, ArmsState

arms_app = typer.Typer(
    help="The arm servos (Dynamixel XM430 bus): scan, status, move, torque, reboot.", no_args_is_help=True
)

EXAMPLES = {
    "serial": "serial:///dev/ttyUSB0?baud=57600",
    "sim": "sim:// (a simulated bus)",
    "replay": "replay://run.mcap (a recording)",
}
#: a recording can be read (status) but not scanned, moved, switched or rebooted
READ_SCHEMES = ("serial", "sim", "replay")
DRIVE_SCHEMES = ("serial", "sim")
ReadConnect = connect_option(EXAMPLES, READ_SCHEMES, "sim://", envvar="BENCH_ARMS")
DriveConnect = connect_option(EXAMPLES, DRIVE_SCHEMES, "sim://", envvar="BENCH_ARMS")


class TorqueSwitch(StrEnum):
    on = "on"
    off = "off"


@contextlib.contextmanager
def _arms(connect: str, schemes: tuple[str, ...] = DRIVE_SCHEMES) -> Iterator[ArmSet]:
    """Open the arms (refusing schemes the command does not take); a servo fault becomes a
    one-line DeviceError (exit status 2)."""
    accept(connect, schemes)  # a bad string is one line before the rig (and its twins) is imported
    from bench.connect import open_arms

    try:
        with open_arms(connect) as arms:
            yield arms
    except ServoFault as fault:
        raise DeviceError(str(fault)) from None


def _status_table(state: ArmsState) -> Table:
    from rich.table import Table

    from bench.devices.arms.xm430 import hardware_error_text

    table = Table(
        title="arms" + ("  [red]FAULTED[/red]" if state.faulted else ""), box=None, header_style="bold underline"
    )
    for col in ("arm", "id", "deg", "goal", "ticks", "amps", "volts", "degC", "torque", "hw error", "retry", "err"):
        table.add_column(col, justify="right")
    for s, goal in zip(state.servos, state.theta_cmd_rad, strict=True):
        table.add_row(
            str(s.arm),
            str(s.servo_id),
            f"{math.degrees(s.theta_rad):.1f}",
            f"{math.degrees(goal):.1f}",
            str(s.position_ticks),
            f"{s.current_a:.2f}",
            f"{s.input_voltage_v:.1f}",
            f"{s.temperature_c:.0f}",
            "on" if s.torque_enabled else "off",
            hardware_error_text(s.hardware_error) if s.hardware_error else "-",
            str(s.comm.retries),
            str(s.comm.errors) + ("" if s.responding else " silent"),
        )
    return table


def _show(state: ArmsState) -> None:
    from rich.console import Console

    Console().print(_status_table(state))


@arms_app.command("scan")
def scan(connect: str = DriveConnect) -> None:
    """Broadcast-ping the bus and list the servos that answer."""
    cs = accept(connect, DRIVE_SCHEMES)
    from rich.console import Console
    from rich.table import Table

    from bench.connect import start_arms_twin
    from bench.devices.arms import load_calibration
    from bench.devices.arms.hw import scan_bus
    from bench.devices.arms.open import BUS_OPTIONS
    from bench.devices.arms.xm430 import MODEL_XM430_W350

    if cs.scheme == "serial":
        cs.check_options(BUS_OPTIONS)
    cal = load_calibration(cs.option("calibration"))
    baud = cs.baud()
    if cs.scheme == "sim":
        with start_arms_twin(cs, cal) as bus:
            found = scan_bus(bus.port_path, baud)
    else:
        found = scan_bus(cs.target, baud)
    arm_of = {c.servo_id: c.arm for c in cal.arms}
    table = Table(title=f"servos on {connect}")
    for col in ("id", "model", "firmware", "arm"):
        table.add_column(col, justify="right")
    for e in found:
        model = f"{e.model_number}" + (" XM430-W350" if e.is_xm430_w350 else " [red]not XM430-W350[/red]")
        table.add_row(str(e.servo_id), model, str(e.firmware_version), str(arm_of.get(e.servo_id, "-")))
    Console().print(table)
    missing = [c.servo_id for c in cal.arms if c.servo_id not in {e.servo_id for e in found}]
    wrong = [e.servo_id for e in found if e.servo_id in arm_of and e.model_number != MODEL_XM430_W350]
    if missing or wrong:
        raise DeviceError(f"arm servos missing: {missing or 'none'}; wrong model: {wrong or 'none'}")


@arms_app.command("status")
def status(connect: str = ReadConnect) -> None:
    """Read every servo once and show angles, currents, temperatures, errors and counters."""
    with _arms(connect, READ_SCHEMES) as arms:
        _show(arms.poll())


@arms_app.command("move")
def move(
    theta_deg: list[float] = typer.Argument(..., help="four arm angles, deg (arms 1..4)"),
    connect: str = DriveConnect,
    wait: bool = typer.Option(True, help="wait until the arms reach their goals"),
    torque_on: bool = typer.Option(False, "--torque-on", help="turn the torque on first"),
    timeout_s: float = typer.Option(5.0, help="how long to wait, s (0..600)"),
) -> None:
    """Move the arms (clamped to their travel); Ctrl-C holds them where they are."""
    if len(theta_deg) != 4:
        raise DeviceError(f"need four angles (arms 1..4), got {len(theta_deg)}", field="theta_deg")
    check_number("--timeout-s", timeout_s, gt=0, le=600.0, unit="s")
    with _arms(connect) as arms:
        try:
            if torque_on:
                arms.torque_on()
            result = arms.move([math.radians(t) for t in theta_deg])
            rows = zip(result.requested_rad, result.goal_rad, result.clamped, strict=True)
            for arm, (req, goal, clamped) in enumerate(rows, 1):
                if clamped:
                    typer.echo(
                        f"arm {arm}: {math.degrees(req):.2f} deg is outside the travel, "
                        f"clamped to {math.degrees(goal):.2f} deg"
                    )
            state = arms.poll()
            off = [s.servo_id for s in state.servos if not s.torque_enabled]
            if off:
                typer.echo(
                    f"torque is off on servo {', '.join(map(str, off))}: goals set, those arms will not "
                    "move (`bench arms torque on`)"
                )
            elif wait:
                state = arms.wait_until_reached(timeout_s=timeout_s)
        except BaseException:
            arms.hold()
            raise
        _show(state)


@arms_app.command("torque")
def torque(switch: TorqueSwitch = typer.Argument(..., help="on or off"), connect: str = DriveConnect) -> None:
    """Torque on (each arm holds where it is) or off (the arms go limp)."""
    with _arms(connect) as arms:
        if switch is TorqueSwitch.on:
            arms.torque_on()
            typer.echo("torque on")
        else:
            unconfirmed = arms.torque_off()
            typer.echo(
                "torque off" + (f" (not confirmed by servo {', '.join(map(str, unconfirmed))})" if unconfirmed else "")
            )


@arms_app.command("reboot")
def reboot(servo_id: int = typer.Argument(..., help="Dynamixel id (0..252)"), connect: str = DriveConnect) -> None:
    """Reboot one servo: clears its hardware error; settings and torque are restored."""
    check_int("servo id", servo_id, ge=0, le=252)
    with _arms(connect) as arms:
        arms.reboot(servo_id)
        _show(arms.poll())


def register(app: typer.Typer) -> None:
    """Add `bench arms ...` to the app."""
    app.add_typer(arms_app, name="arms")
