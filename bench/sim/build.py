"""The simulated bench from one spec: the one place a simulated vehicle is assembled.

::

    spec = sim_spec(vehicle="morphing", payload_mass=1.0, payload_at=(0.0, 0.15), seed=3)
    sim = build_sim(spec)                      # links given (default): sim.sitl runs it in real time
    sim = build_sim(sim_spec(links=()))        # no links: sim.vehicle, for a lockstep flight

:func:`sim_spec` is the only way to a :class:`SimSpec`, and it checks everything once: its keyword
names are the options' names everywhere (``bench sim --payload-mass``, ``sim://?payload_mass=``,
the trials), the payload bounds are :data:`bench.bounds.FLIGHT_PAYLOAD`, and an error names the
option as the caller spells it (``label``). :func:`build_sim` turns a spec into the vehicle with its
firmware parameters and, when the spec has MAVLink links, the real-time runner behind them
(:class:`bench.sim.sitl.Sitl`). Everything that wants a simulated vehicle calls these two: the CLI's
``bench sim``, the rig's ``sim://``, the trials (MAVSDK, lockstep and the sweep alike) and the service.

Rate-loop gains: ``gains`` names a set of :mod:`bench.sim.vehicle.gain_sets` (``bench``, the
firmware's defaults, or ``px4``, PX4's published defaults) written into the firmware's ``MC_*``
parameters at boot. A ``params`` file wins for the names it sets: it is the vehicle's parameter
memory, applied over the set as a .params file loaded into a Pixhawk would be.

The vehicle's physics may differ from the model the firmware, the companion and the optimiser use:
``plant`` names a vehicle file (``bench sim --plant FILE``, ``sim://?plant=FILE``; the shipped
``plant_*`` files by name) whose masses, payload height, rotor law and spread the simulated vehicle
has, while the firmware's parameters and nominal model stay the paper's (``paper.toml``): a
configured vehicle meeting the real one.

Firmware personalities (``firmware``): ``modified`` (the default), the PX4 with the ``MQ_*``
parameters of ``firmware_params/README.md`` (mass, CoG, inertia and arm angles taken in flight);
``stock``, PX4 as it ships: the same parameter file without any ``MQ_*`` row, the allocation of the
``CA_ROTOR*`` geometry taken only while disarmed, the hover-thrust estimator for the mass
(:mod:`bench.sim.vehicle.vehicle`). The stock firmware has one controller; ``controller=adaptive``
with it is refused, ``conventional`` is its own.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal, get_args

from bench.bounds import FLIGHT_PAYLOAD
from bench.checks import MAX_SEED, check_int, check_number
from bench.devices.vehicle.firmware import FIRMWARES, Firmware
from bench.errors import UserError
from bench.model.vehicle import Payload, VehicleSpec
from bench.sim.mavlink.endpoint import EndpointAddress, UdpEndpoint
from bench.sim.mavlink.param_table import FIRMWARE_PARAMS, ParamTable
from bench.sim.mavlink.server import FrameRecorder, MavlinkServer
from bench.sim.sitl import MAX_SPEED, MIN_SPEED, SimDevice, Sitl
from bench.sim.vehicle.gain_sets import GAIN_SETS, GainSet

if TYPE_CHECKING:
    from bench.sim.vehicle.vehicle import SimVehicle

Airframe = Literal["morphing", "fixed"]
Controller = Literal["adaptive", "conventional"]
#: PX4 SITL's default links: offboard API (MAVSDK) on 14540, ground station on 14550
DEFAULT_LINKS = ("udpout://127.0.0.1:14540", "udpout://127.0.0.1:14550")
#: the options :func:`sim_spec` takes (``bench sim`` flags and ``sim://`` keys use these names)
OPTIONS = (
    "vehicle",
    "controller",
    "firmware",
    "payload_mass",
    "payload_at",
    "pickup_mass",
    "pickup_at",
    "seed",
    "speed",
    "noise",
    "gains",
    "params",
    "links",
    "plant",
)
#: the MAVLink server's system id base (the seed is added, so two sims tell apart)
UID_BASE = 0x4D510000


@dataclass(frozen=True)
class SimSpec:
    """A checked simulated bench (build it with :func:`sim_spec`); payloads in kg and body m."""

    airframe: Airframe
    #: None: as the firmware's ``MQ_CTRL_MODE`` says
    controller: Controller | None
    firmware: Firmware
    #: carried from the start, unknown to the firmware
    payload: Payload | None
    #: within the gripper's reach (grabbed by DO_GRIPPER)
    pickup: Payload | None
    seed: int
    #: simulated seconds per wall second (real time only)
    speed: float
    noise: bool
    #: the rate-loop gain set written into the MC_* parameters (a ``params_file`` wins over it)
    gains: GainSet
    #: a ``.params`` file over the firmware's defaults (its parameter memory)
    params_file: Path | None
    #: MAVLink endpoints (``udpout://`` / ``udpin://``); none: no real-time runner (lockstep)
    links: tuple[str, ...]
    #: the vehicle file the physics is built from (None: the model's, the paper's) and its spec
    plant_file: Path | None = None
    plant: VehicleSpec | None = None

    def with_links(self, links: Sequence[str]) -> SimSpec:
        """This bench served on ``links`` instead (each checked)."""
        return dataclasses.replace(self, links=_links(links))


def _choice(label: str, value: object, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise UserError(f"{label} must be one of {', '.join(choices)}, got {value!r}", field=label)
    return str(value)


def _links(links: Sequence[str]) -> tuple[str, ...]:
    addresses = tuple(str(text) for text in links)
    for text in addresses:
        EndpointAddress.parse(text)  # one line naming the endpoint if it does not parse
    return addresses


def _payload(label: Callable[[str], str], what: str, mass_kg: object, at_m: object) -> Payload | None:
    mass = FLIGHT_PAYLOAD.check_mass(label(f"{what}_mass"), mass_kg, error=UserError)
    x, y = FLIGHT_PAYLOAD.check_at(label(f"{what}_at"), at_m, error=UserError)
    return Payload(mass, (x, y)) if mass > 0 else None


def _plant(label: str, path: str | Path | None) -> tuple[Path | None, VehicleSpec | None]:
    """The plant file ``path`` names (a path, or a shipped vehicle's name) and its checked spec."""
    from bench import shipped
    from bench.vehicles import load_vehicle

    if path is None or str(path) == "":
        return None, None
    p = Path(path)
    if not p.exists() and p.parent == Path():
        named = shipped.VEHICLES / p.with_suffix(".toml").name
        p = named if named.exists() else p
    try:
        return p, load_vehicle(p)
    except UserError as exc:
        raise UserError(f"{label}: {exc}", field=label) from None


def sim_spec(
    *,
    vehicle: str = "morphing",
    controller: str | None = None,
    firmware: str = "modified",
    payload_mass: float = 0.0,
    payload_at: Sequence[float] = (0.0, 0.0),
    pickup_mass: float = 0.0,
    pickup_at: Sequence[float] = (0.0, 0.0),
    seed: int = 0,
    speed: float = 1.0,
    noise: bool = True,
    gains: str = "bench",
    params: Path | None = None,
    links: Sequence[str] = DEFAULT_LINKS,
    plant: str | Path | None = None,
    label: Callable[[str], str] = lambda name: name,
) -> SimSpec:
    """The checked spec (UserError naming ``label(option)`` for the first value that is wrong).

    Every option is checked here and nowhere else on the way to the simulator.
    """
    airframe = _choice(label("vehicle"), vehicle, get_args(Airframe))
    ctl = None if controller is None else _choice(label("controller"), controller, get_args(Controller))
    fw = _choice(label("firmware"), firmware, FIRMWARES)
    if fw == "stock" and ctl == "adaptive":
        raise UserError(
            f"{label('controller')} adaptive needs the modified firmware (MQ_*): stock PX4 has only its own "
            f"controller (leave {label('controller')} out, or give {label('firmware')} modified)",
            field=label("controller"),
        )
    payload = _payload(label, "payload", payload_mass, payload_at)
    pickup = _payload(label, "pickup", pickup_mass, pickup_at)
    check_int(label("seed"), seed, ge=0, le=MAX_SEED)
    check_number(label("speed"), speed, ge=MIN_SPEED, le=MAX_SPEED)
    gain_set = _choice(label("gains"), gains, GAIN_SETS)
    addresses = _links(links)
    plant_file, plant_spec = _plant(label("plant"), plant)
    return SimSpec(
        airframe=airframe,  # type: ignore[arg-type]  # checked against the Literal above
        controller=ctl,  # type: ignore[arg-type]
        firmware=fw,  # type: ignore[arg-type]
        payload=payload,
        pickup=pickup,
        seed=int(seed),
        speed=float(speed),
        noise=bool(noise),
        gains=gain_set,  # type: ignore[arg-type]
        params_file=params,
        links=addresses,
        plant_file=plant_file,
        plant=plant_spec,
    )


@dataclass
class SimBench:
    """What :func:`build_sim` made."""

    spec: SimSpec
    vehicle: SimVehicle
    params: ParamTable
    #: names the spec's ``params_file`` holds that the firmware lacks (the modified firmware serves
    #: them over MAVLink, unused; the stock one skips them, as PX4's ``param load`` does)
    unused_params: list[str]
    #: the real-time runner behind the spec's links (None without links: step ``vehicle`` yourself)
    sitl: Sitl | None


def build_sim(spec: SimSpec, *, devices: Sequence[SimDevice] = (), recorder: FrameRecorder | None = None) -> SimBench:
    """The vehicle of ``spec`` with its firmware parameters and, if it has links, its MAVLink runner.

    ``devices`` (a Dynamixel bus, a stand, a snapshot recorder) are served beside the autopilot and
    ``recorder`` gets its MAVLink frames; both need links. Raises UserError (a bad parameter file).
    """
    from bench.sim.vehicle.gain_sets import gain_set
    from bench.sim.vehicle.param_defs import param_table
    from bench.sim.vehicle.vehicle import SimVehicle
    from bench.vehicles import load_vehicle

    if (devices or recorder is not None) and not spec.links:
        raise UserError("simulated devices and the MAVLink recorder need at least one MAVLink link", field="links")
    names = param_table(load_vehicle(), spec.firmware)
    only = names if spec.firmware == "stock" else None
    table, unused = ParamTable.load(
        FIRMWARE_PARAMS, spec.params_file, under=gain_set(spec.gains, load_vehicle()), only=only
    )
    vehicle = SimVehicle(
        spec.plant,  # None: the paper's; the firmware's model is the paper's either way
        params={k: v for k, v in table.values().items() if k in names},
        vehicle=spec.airframe,
        controller=spec.controller,
        firmware=spec.firmware,
        payload=spec.payload,
        seed=spec.seed,
        noise=spec.noise,
    )
    if spec.pickup is not None:
        vehicle.set_pickup(spec.pickup)
    sitl = None
    if spec.links:
        endpoints: list[UdpEndpoint] = []
        try:
            for text in spec.links:
                endpoints.append(UdpEndpoint(EndpointAddress.parse(text)))
        except BaseException:
            for ep in endpoints:
                ep.close()
            raise
        server = MavlinkServer(vehicle, endpoints, table, recorder=recorder, uid=UID_BASE + spec.seed)
        sitl = Sitl(vehicle, server, speed=spec.speed, devices=devices)
    return SimBench(spec, vehicle, table, unused, sitl)
