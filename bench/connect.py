"""The rig: one connection string in, one open device driver out, the simulated twin started first.

    open_stand("sim://?seed=1&gamma=8.9&time_scale=20")   # simulated stand on a pty + the pyserial driver
    open_arms("serial:///dev/ttyUSB0?baud=1000000")      # the XM430 bus through dynamixel-sdk
    async with open_vehicle("udpin://0.0.0.0:14540") as vehicle: ...   # MAVSDK to a Pixhawk or SITL

This is the only place that knows both the drivers (``bench.devices``, layer 3) and the twins
(``bench.sim``, layer 4). ``sim://`` starts the twin and then opens the *same* driver a real
device gets, on the twin's pty or UDP port; every other scheme goes straight to the device's
own opener. The grammar is :mod:`bench.devices.uri`'s; the ``sim://`` options of each device:

* stand: ``seed``, ``gamma`` (W/N^1.5), ``idle_w``, ``time_scale``, ``link`` (a symlink to the pty),
  ``firmware=python|avr`` (``avr``: the stand's own firmware image, ``make firmware``'s ``stand.hex``,
  on an emulated ATmega2560 fed by the same physics; :mod:`bench.sim.stand.avr`) and one fault:
  ``fault=<kind>`` with ``fault_at_s``, ``fault_at_throttle_us``, ``fault_duration_s``, ``fault_magnitude``,
  ``fault_channel`` (:class:`bench.sim.stand.SimFault`);
* arms: ``baud``, ``retries``, ``latency_ms``, ``calibration``, ``seed``, ``link`` and the line faults
  ``drop``, ``corrupt``, ``garbage`` (probabilities);
* vehicle: the options of :func:`bench.sim.build.sim_spec`: ``seed``, ``speed``, ``vehicle=morphing|fixed``,
  ``controller=adaptive|conventional``, ``firmware=modified``, ``payload_mass``, ``payload_at=X,Y``,
  ``pickup_mass``, ``pickup_at=X,Y``, ``noise=0|1``, ``plant=FILE`` (the physics' vehicle file, or a
  shipped ``plant_*`` name).
"""

from __future__ import annotations

import functools
import math
from collections.abc import AsyncIterator, Sequence
from contextlib import asynccontextmanager
from pathlib import Path

from bench.checks import MAX_SEED, check_int, check_number, short
from bench.devices.arms import open as arms_open
from bench.devices.arms.base import ArmSet, FaultCallback
from bench.devices.arms.calibration import ArmsCalibration
from bench.devices.arms.hw import DxlArms
from bench.devices.stand import open as stand_open
from bench.devices.stand.base import SafetyLimits, Stand
from bench.devices.stand.hw import SerialStand
from bench.devices.uri import ConnectionString, free_udp_port, parse
from bench.devices.vehicle import open as vehicle_open
from bench.devices.vehicle.base import FlightLimits, Vehicle
from bench.devices.vehicle.hw import VehicleLink
from bench.errors import BadConnectionString, UserError
from bench.model.vehicle import VehicleSpec
from bench.sim.build import OPTIONS as SIM_OPTIONS
from bench.sim.build import SimSpec, build_sim, sim_spec
from bench.sim.dxl.bus import DxlBusSim, start_dxl_bus
from bench.sim.mavlink.server import FrameRecorder
from bench.sim.sitl import SimDevice, Sitl
from bench.sim.stand.avr import AvrStand, start_avr_stand
from bench.sim.stand.faults import SimFault
from bench.sim.stand.server import IDLE_W_DEFAULT, SimStand, start_sim_stand
from bench.telemetry.recorder import Recorder

STAND_SIM_OPTIONS = (
    "seed",
    "gamma",
    "idle_w",
    "time_scale",
    "link",
    "fault",
    "fault_at_s",
    "fault_at_throttle_us",
    "fault_duration_s",
    "fault_magnitude",
    "fault_channel",
    "firmware",
)
#: what ``sim://?firmware=`` takes: the Python twin (the default) or the stand's AVR image in simavr
STAND_FIRMWARES = ("python", "avr")
ARMS_SIM_OPTIONS = (*arms_open.BUS_OPTIONS, "seed", "drop", "corrupt", "garbage", "link")
#: the simulated bench's options (bench.sim.build), but its parameter file and links: the rig's own
VEHICLE_SIM_OPTIONS = tuple(o for o in SIM_OPTIONS if o not in ("params", "links"))


# --- the stand ----------------------------------------------------------------------------------
class SimSerialStand(SerialStand):
    """The hardware driver on a simulated stand it owns (``.sim``); closing the driver stops the sim."""

    def __init__(self, sim: SimStand | AvrStand, **kwargs: object) -> None:
        self.sim = sim
        super().__init__(sim.port_path, on_close=sim.close, **kwargs)  # type: ignore[arg-type]


def open_stand(
    connection: str,
    *,
    limits: SafetyLimits | None = None,
    slew_us_per_s: float | None = 500.0,
    watchdog_s: float = 1.0,
) -> Stand:
    """The stand named by ``connection`` (``BadConnectionString`` / ``DeviceError`` if it cannot be opened)."""
    cs = parse(connection, allowed=("serial", "sim", "replay"))
    if cs.scheme != "sim":
        return stand_open.open_stand(connection, limits=limits, slew_us_per_s=slew_us_per_s, watchdog_s=watchdog_s)
    cs.check_options(STAND_SIM_OPTIONS)
    sim = _start_stand_twin(cs)
    try:
        return SimSerialStand(sim, limits=limits, slew_us_per_s=slew_us_per_s, watchdog_s=watchdog_s)
    except BaseException:
        sim.close()
        raise


def check_stand_twin(gamma: float, idle_w: float, time_scale: float, seed: int = 0) -> None:
    """The simulated stand's settings, checked (UserError naming the one that is wrong)."""
    check_int("seed", seed, ge=0, le=MAX_SEED)
    check_number("gamma", gamma, gt=0, le=1000.0, unit="W/N^1.5")
    check_number("time_scale", time_scale, gt=0, le=1000.0)
    check_number("idle_w", idle_w, ge=0, le=1000.0, unit="W")


def _start_stand_twin(cs: ConnectionString) -> SimStand | AvrStand:
    gamma, time_scale = cs.float_option("gamma", 8.9), cs.float_option("time_scale", 1.0)
    idle_w = cs.float_option("idle_w", IDLE_W_DEFAULT)
    firmware = cs.option("firmware", "python") or "python"
    try:
        check_stand_twin(gamma, idle_w, time_scale)
        if firmware not in STAND_FIRMWARES:
            raise UserError(
                f"firmware={short(firmware)}: expected one of {', '.join(STAND_FIRMWARES)}", field="firmware"
            )
    except UserError as exc:
        raise BadConnectionString(f"{cs.shown}: {exc}", field=exc.field) from None
    # the Python twin and the AVR board take the same physics and faults
    start = functools.partial(
        start_avr_stand if firmware == "avr" else start_sim_stand,
        cs.option("link"),
        seed=cs.int_option("seed", 0, ge=0, le=MAX_SEED),
        gamma=gamma,
        idle_w=idle_w,
        time_scale=time_scale,
        faults=_stand_fault(cs),
    )
    if firmware != "avr":
        return start()
    try:
        return start()
    except BadConnectionString:
        raise
    except UserError as exc:  # not built, or a fault the board does not take
        raise BadConnectionString(f"{cs.shown}: {exc}", field=exc.field or "firmware") from None


def _stand_fault(cs: ConnectionString) -> tuple[SimFault, ...]:
    kind = cs.option("fault")
    if kind is None:
        return ()
    at_throttle = cs.option("fault_at_throttle_us")
    try:
        return (
            SimFault(
                kind,
                at_s=cs.float_option("fault_at_s", 0.0),
                at_throttle_us=None if at_throttle is None else cs.float_option("fault_at_throttle_us", 0),
                duration_s=cs.float_option("fault_duration_s", math.inf),  # absent: for ever
                magnitude=cs.float_option("fault_magnitude", 0.0),
                channel=cs.option("fault_channel", "thrust_n") or "thrust_n",
            ),
        )
    except BadConnectionString:
        raise
    except (ValueError, UserError) as exc:  # SimFault's own checks
        raise BadConnectionString(f"{cs.shown}: {exc}", field=getattr(exc, "field", None) or "fault") from None


# --- the arms -----------------------------------------------------------------------------------
def open_arms(
    connection: str,
    *,
    spec: VehicleSpec | None = None,
    calibration: ArmsCalibration | str | Path | None = None,
    recorder: Recorder | None = None,
    on_fault: FaultCallback | None = None,
) -> ArmSet:
    """The arm set named by ``connection`` (``BadConnectionString`` / ``DeviceError`` if not)."""
    cs = parse(connection, allowed=("serial", "sim", "replay"))
    if cs.scheme != "sim":
        return arms_open.open_arms(connection, spec=spec, calibration=calibration, recorder=recorder, on_fault=on_fault)
    cal = arms_open.resolve_calibration(cs, calibration)
    bus = start_arms_twin(cs, cal)
    try:
        return DxlArms(bus.port_path, on_close=bus.close, **arms_open.bus_arguments(cs, cal, spec, recorder, on_fault))
    except BaseException:
        bus.close()
        raise


def start_arms_twin(cs: ConnectionString, calibration: ArmsCalibration) -> DxlBusSim:
    """The simulated servo bus of a ``sim://`` arms connection string, started (options checked first)."""
    cs.check_options(ARMS_SIM_OPTIONS)
    drop, corrupt, garbage = (cs.float_option(name, 0.0, ge=0.0, le=1.0) for name in ("drop", "corrupt", "garbage"))
    bus = start_dxl_bus(cs.option("link"), calibration=calibration, seed=cs.int_option("seed", 0, ge=0, le=MAX_SEED))
    bus.set_line_faults(drop=drop, corrupt=corrupt, garbage=garbage)
    return bus


# --- the vehicle --------------------------------------------------------------------------------
@asynccontextmanager
async def open_vehicle(
    connection: str,
    *,
    recorder: Recorder | None = None,
    limits: FlightLimits = FlightLimits(),
    timeout_s: float = 15.0,
) -> AsyncIterator[Vehicle]:
    """``async with open_vehicle(connection) as vehicle``: leaving the block closes the link (and the sim)."""
    cs = parse(connection, allowed=(*vehicle_open.SCHEMES, "sim"))
    if cs.scheme != "sim":
        async with vehicle_open.open_vehicle(
            connection, recorder=recorder, limits=limits, timeout_s=timeout_s
        ) as vehicle:
            yield vehicle
        return
    cs.check_options(VEHICLE_SIM_OPTIONS)
    async with sim_link(_sim_spec(cs), recorder=recorder, limits=limits, timeout_s=timeout_s) as (link, _sitl):
        yield link


@asynccontextmanager
async def sim_link(
    spec: SimSpec,
    *,
    devices: Sequence[SimDevice] = (),
    frames: FrameRecorder | None = None,
    recorder: Recorder | None = None,
    limits: FlightLimits = FlightLimits(),
    timeout_s: float = 15.0,
    extra_links: Sequence[str] = (),
) -> AsyncIterator[tuple[VehicleLink, Sitl]]:
    """Run the simulated autopilot of ``spec`` in this process on a free UDP port, with a link to it.

    The spec's links are replaced by that endpoint and ``extra_links`` (e.g. a companion's
    ``udpout://`` endpoint); ``devices`` are served beside it, ``frames`` gets the sim's MAVLink
    frames and ``recorder`` the link's commands and telemetry (they may be the same recorder).
    The sim runs on its own thread; leaving the block closes the link, then stops the sim.
    """
    port = free_udp_port()
    own = f"udpout://127.0.0.1:{port}"
    sitl = build_sim(spec.with_links((own, *extra_links)), devices=devices, recorder=frames).sitl
    assert sitl is not None  # it has links
    try:
        with sitl:
            link = await VehicleLink.connect(
                f"udpin://127.0.0.1:{port}", timeout_s=timeout_s, limits=limits, recorder=recorder
            )
            async with link:
                yield link, sitl
    finally:
        sitl.close()  # idempotent; also when starting the sim thread failed


def _sim_spec(cs: ConnectionString) -> SimSpec:
    """The spec of a ``sim://`` vehicle's options (BadConnectionString naming the one that is wrong)."""
    try:
        return sim_spec(
            vehicle=cs.option("vehicle", "morphing") or "morphing",
            controller=cs.option("controller"),
            firmware=cs.option("firmware", "modified") or "modified",
            payload_mass=cs.float_option("payload_mass", 0.0),
            payload_at=_xy(cs, "payload_at"),
            pickup_mass=cs.float_option("pickup_mass", 0.0),
            pickup_at=_xy(cs, "pickup_at"),
            speed=cs.float_option("speed", 1.0),
            seed=cs.int_option("seed", 0, ge=0, le=MAX_SEED),
            noise=cs.int_option("noise", 1, ge=0, le=1) == 1,
            gains=cs.option("gains", "bench") or "bench",
            links=(),
            plant=cs.option("plant"),
        )
    except BadConnectionString:
        raise
    except UserError as exc:
        raise BadConnectionString(f"{cs.shown}: {exc}", field=exc.field) from None


def _xy(cs: ConnectionString, name: str) -> tuple[float, float]:
    text = cs.option(name, "0,0") or ""
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise BadConnectionString(
            f"{cs.shown}: {name}={short(text)} must be X,Y in m (body frame)", field=name
        ) from None
    return x, y
