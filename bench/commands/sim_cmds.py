"""``bench sim``: the simulated vehicle behind MAVLink (or a lockstep batch hover)."""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from bench.errors import ParamError, UserError

if TYPE_CHECKING:
    from bench.sim.build import SimSpec
    from bench.sim.mavlink.server import FrameRecorder
    from bench.sim.sitl import SimDevice

#: the option of :func:`bench.sim.build.sim_spec` -> this command's flag (for the error messages)
FLAGS = {"links": "--mavlink", "params": "--params"}


def _flag(option: str) -> str:
    return FLAGS.get(option, "--" + option.replace("_", "-"))


def sim(
    mavlink: Annotated[
        list[str] | None,
        typer.Option(
            "--mavlink",
            help="MAVLink endpoint udpout://HOST:PORT or udpin://HOST:PORT; repeat for several "
            "(default: udpout://127.0.0.1:14540 and udpout://127.0.0.1:14550)",
        ),
    ] = None,
    vehicle: Annotated[str, typer.Option(help="morphing (moving arms) or fixed (an X quadrotor)")] = "morphing",
    controller: Annotated[
        str | None, typer.Option(help="adaptive or conventional (default: as MQ_CTRL_MODE says)")
    ] = None,
    firmware: Annotated[
        str,
        typer.Option(
            help="modified (PX4 with the MQ_* model contract) or stock (PX4 as it ships: no MQ_*, CA_ROTOR* "
            "taken only while disarmed)"
        ),
    ] = "modified",
    payload_mass: Annotated[float, typer.Option(help="payload carried from the start, kg")] = 0.0,
    payload_at: Annotated[tuple[float, float], typer.Option(help="payload position x y in the body frame, m")] = (
        0.0,
        0.0,
    ),
    pickup_mass: Annotated[float, typer.Option(help="an object the gripper can grab (DO_GRIPPER), kg")] = 0.0,
    pickup_at: Annotated[tuple[float, float], typer.Option(help="where it attaches, x y in the body frame, m")] = (
        0.0,
        0.0,
    ),
    speed: Annotated[float, typer.Option(help="simulated seconds per wall second")] = 1.0,
    seed: Annotated[int, typer.Option(help="seed of the noise, gusts and rotor spread")] = 0,
    params: Annotated[
        Path | None, typer.Option("--params", help="a .params file over firmware_params/morphing_quad.params")
    ] = None,
    noise: Annotated[bool, typer.Option(help="sensor noise and gusts")] = True,
    gains: Annotated[
        str,
        typer.Option(
            help="rate-loop gain set written into the MC_* parameters: bench (the firmware's defaults) or "
            "px4 (PX4's published defaults); --params wins for the names it sets"
        ),
    ] = "bench",
    plant: Annotated[
        Path | None,
        typer.Option(
            help="the vehicle file the physics is built from (or a shipped plant_* name); the firmware, "
            "the companion and the optimiser keep the paper's model (default: the paper's vehicle)"
        ),
    ] = None,
    record: Annotated[
        Path | None, typer.Option(help="record MAVLink commands, acks, parameters and text to this MCAP file")
    ] = None,
    dxl_link: Annotated[
        Path | None,
        typer.Option(help="serve the arm servos (Dynamixel bus) on a pty and symlink it here; the arms follow the bus"),
    ] = None,
    stand_link: Annotated[
        Path | None, typer.Option(help="serve the simulated thrust stand on a pty and symlink it here")
    ] = None,
    lockstep: Annotated[
        float | None,
        typer.Option(
            help="batch run without the wall clock or MAVLink: the hover trial (take off, SECONDS at the "
            "hover point, land) as fast as possible, then print the hold's error over the last half"
        ),
    ] = None,
) -> None:
    """Run the simulated vehicle in real time behind MAVLink until Ctrl-C or SIGTERM."""
    from bench.sim.build import DEFAULT_LINKS, build_sim, sim_spec

    spec = sim_spec(
        vehicle=vehicle,
        controller=controller,
        firmware=firmware,
        payload_mass=payload_mass,
        payload_at=payload_at,
        pickup_mass=pickup_mass,
        pickup_at=pickup_at,
        speed=speed,
        seed=seed,
        params=params,
        noise=noise,
        gains=gains,
        links=() if lockstep is not None else (mavlink or DEFAULT_LINKS),
        plant=plant,
        label=_flag,
    )
    if lockstep is not None:
        if mavlink or dxl_link or stand_link:
            raise UserError(
                "--lockstep runs without the wall clock: it takes no --mavlink, --dxl-link or --stand-link",
                field="lockstep",
            )
        _run_lockstep(spec, lockstep, record)
        return

    served = _devices(dxl_link, stand_link, vehicle, seed)
    with _recorder(record, params) as frames:
        sim = build_sim(spec, devices=served, recorder=frames)
        sitl, added = sim.sitl, sim.unused_params
        assert sitl is not None  # the spec has links
        if added:
            typer.echo(
                f"warning: {len(added)} parameters of {params} are not in the {firmware} firmware; "
                + ("skipped, as PX4's param load skips them: " if firmware == "stock" else "served but unused: ")
                + f"{', '.join(added[:8])}{' ...' if len(added) > 8 else ''}",
                err=True,
            )
        previous = {s: signal.signal(s, lambda *_: sitl.stop()) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            sitl.start_devices()
            links = ", ".join(str(ep.address) for ep in sitl.server.endpoints)
            devices = "".join(f" {link}" for link in sitl.device_links)
            typer.echo(
                f"sim ready: mavlink {links}{devices} vehicle={vehicle} firmware={firmware} "
                f"controller={sitl.vehicle.state.controller if firmware == 'stock' else controller or 'MQ_CTRL_MODE'} "
                f"gains={gains} speed={speed:g} seed={seed}"
            )
            stats = sitl.run()
        finally:
            sitl.close()
            for s, handler in previous.items():
                signal.signal(s, handler)
    typer.echo(
        f"sim stopped at t={stats.sim_time_s(sitl.vehicle.dt_s):.1f} s; largest lag "
        f"{stats.max_lag_s * 1000:.0f} ms; {sitl.server.stats.commands} commands",
        err=True,
    )


def _run_lockstep(sim: SimSpec, hover_s: float, record: Path | None) -> None:
    """``bench sim --lockstep``: the hover trial in lockstep (recorded), as fast as the machine goes."""
    from bench.trials.lockstep import fly_lockstep
    from bench.trials.spec import lockstep_hover_spec

    flown = fly_lockstep(
        lockstep_hover_spec(sim, hover_s), record=record, params=sim.params_file, noise=sim.noise, plant=sim.plant_file
    )
    run, summary = flown.run, flown.summary
    rms = summary.get("position_error_rms_3d_m")
    held = f"hold error {100.0 * rms:.2f} cm RMS over the last half" if rms is not None else "no hold"
    typer.echo(
        f"lockstep: {run.sim_time_s:.1f} s simulated in {run.wall_time_s:.2f} s "
        f"({run.real_time_factor:.1f}x real time); {held}; crash: {run.crashed or 'none'}"
        + (f"; aborted: {flown.flight.aborted}" if flown.flight.aborted and not run.crashed else "")
        + (f"; recorded to {record}" if record else "")
    )
    if run.crashed or flown.flight.aborted:
        raise typer.Exit(1)


def _devices(dxl_link: Path | None, stand_link: Path | None, vehicle: str, seed: int) -> list[SimDevice]:
    """The simulated devices to serve beside the autopilot (``--dxl-link``, ``--stand-link``)."""
    from bench.sim.attached import DxlBusDevice, StandDevice

    for option, link in (("dxl-link", dxl_link), ("stand-link", stand_link)):
        if link is not None and link.exists() and not link.is_symlink():
            raise UserError(f"--{option} {link}: exists and is not a symlink; refusing to replace it", field=option)
    if dxl_link is not None and vehicle == "fixed":
        raise UserError("--dxl-link needs --vehicle morphing: a fixed vehicle's arms never move", field="dxl-link")
    devices: list[SimDevice] = []
    if dxl_link is not None:
        devices.append(DxlBusDevice(dxl_link))
    if stand_link is not None:
        devices.append(StandDevice(stand_link, seed=seed))
    return devices


@contextmanager
def _recorder(path: Path | None, params_file: Path | None) -> Iterator[FrameRecorder | None]:
    """A recorder for ``--record`` with the parameter file attached, or None."""
    if path is None:
        yield None
        return
    from bench.sim.mavlink.param_table import FIRMWARE_PARAMS
    from bench.telemetry.recorder import Recorder

    source = params_file or FIRMWARE_PARAMS
    try:
        blob = source.read_bytes()
    except OSError as exc:
        raise ParamError(f"{source}: cannot read parameter file ({exc.strerror or exc})") from None
    with Recorder(
        path, metadata={"sim": {"params_file": str(source)}}, attachments={source.name: ("text/plain", blob)}
    ) as rec:
        yield rec


def register(app: typer.Typer) -> None:
    """Add ``sim`` to the app."""
    app.command("sim")(sim)
