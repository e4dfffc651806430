"""The sample hover and grasp-and-drop flights: flown on the simulated bench, recorded to MCAP.

::

    bench trial hover -o recordings/hover.mcap [--seed 1]
    bench trial grasp -o recordings/grasp_drop.mcap [--seed 1]

The simulated autopilot runs in this process (:func:`bench.connect.sim_link`) and a
:class:`~bench.devices.vehicle.hw.VehicleLink` flies it through MAVSDK. One :class:`Recorder`
takes both sides of the flight:

- the vehicle link: ``/vehicle/command`` (every command and its outcome), ``/vehicle/state``,
  ``/vehicle/rotors`` and ``/vehicle/mode`` (MAVSDK telemetry);
- the simulator: ``/sim/truth_state``, ``/sim/truth``, ``/vehicle/controller``,
  ``/vehicle/setpoint`` (:class:`SnapshotDevice`, 50 Hz of sim time) and ``/mavlink`` (commands,
  acks, parameters, text);
- the companion (:mod:`bench.companion`, on its own MAVLink endpoint and on the Dynamixel twin's
  pty, as on the vehicle): ``/companion/estimate``, ``/companion/morphology``,
  ``/companion/params``, ``/arms/command``, ``/arms/state``, ``/arms/servos``, ``/log``.

with :func:`~bench.telemetry.metadata.standard_metadata`: the vehicle TOML, the plan
(:meth:`FlightPlan.spec`) and the firmware ``.params`` file attached.

The flights themselves (:func:`fly_hover`, :func:`fly_grasp`) are written against
:class:`~bench.devices.vehicle.base.Vehicle`, so they fly a replay of their own recording too.
They only fly: the companion estimates the payload, chooses the morphology, moves the arms and
updates the flight controller on its own (``docs/companion.md``).
"""

from __future__ import annotations

import asyncio
import logging
import tempfile
import threading
import time
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from bench.companion.run import open_companion
from bench.connect import sim_link
from bench.devices.uri import free_udp_port
from bench.devices.vehicle.base import Vehicle
from bench.errors import UserError
from bench.model.vehicle import VehicleSpec
from bench.sim.attached import DxlBusDevice
from bench.sim.lockstep import SnapshotRecorder
from bench.sim.mavlink.params import FIRMWARE_PARAMS
from bench.sim.sitl import SitlConfig
from bench.telemetry.metadata import standard_metadata
from bench.telemetry.reader import RecordingSummary, open_recording
from bench.telemetry.recorder import Recorder
from bench.trials.calibration.store import calibration_metadata
from bench.vehicles import load_vehicle, vehicle_toml_text

if TYPE_CHECKING:
    from bench.sim.vehicle.vehicle import SimVehicle

log = logging.getLogger(__name__)

KINDS = ("hover", "grasp")
#: what the simulator side records; the vehicle link records /vehicle/state, /vehicle/rotors, /vehicle/mode
#: (``/arms/state`` comes from the companion's Dynamixel driver: what the servos report)
SIM_TOPICS = ("/sim/truth_state", "/sim/truth", "/vehicle/controller", "/vehicle/setpoint")


@dataclass(frozen=True)
class FlightPlan:
    """One sample flight (m NED from home, s). ``pickup_*`` is the object within the gripper's reach."""

    kind: Literal["hover", "grasp"]
    seed: int = 1
    hover_ned_m: tuple[float, float, float] = (0.0, 0.0, -2.0)
    position_tolerance_m: float = 0.15
    #: hover: the offboard hold
    hold_s: float = 10.0
    #: grasp: hover before the grab, carrying, after the release (long enough for the companion:
    #: an estimate, a move, a settled estimate; docs/companion.md)
    settle_s: float = 12.0
    carry_s: float = 14.0
    after_s: float = 12.0
    pickup_mass_kg: float = 0.0
    pickup_at_m: tuple[float, float] = (0.0, 0.0)
    #: sim-side snapshot rate (sim time)
    snapshot_rate_hz: float = 50.0
    #: the companion's mode (bench.companion.decision.MODES)
    companion: str = "adaptive"

    @classmethod
    def sample(cls, kind: str, seed: int = 1, spec: VehicleSpec | None = None) -> FlightPlan:
        """The shipped sample plan of ``kind`` (``UserError`` if unknown); grasp takes ``spec.payload``."""
        if kind not in KINDS:
            raise UserError(f"flight must be one of {', '.join(KINDS)}, got {kind!r}", field="kind")
        if kind == "hover":
            return cls("hover", seed=seed)
        spec = spec or load_vehicle()
        return cls(
            "grasp", seed=seed, pickup_mass_kg=spec.payload.grasp_mass_kg, pickup_at_m=spec.payload.grasp_at_body_m
        )

    def spec(self) -> dict[str, Any]:
        """The plan as the recording's ``spec`` metadata."""
        return {"trial": f"sample_{self.kind}", **asdict(self)}


# --- the flights (any Vehicle) -------------------------------------------------------------
async def fly_hover(vehicle: Vehicle, plan: FlightPlan) -> None:
    """Arm, take off, hold ``plan.hover_ned_m`` in offboard for ``plan.hold_s``, land."""
    await vehicle.wait_healthy()
    async with vehicle.flight_guard():
        await _climb_to_hover(vehicle, plan)
        await vehicle.sleep(plan.hold_s)
        await vehicle.stop_offboard()
        await vehicle.land()


async def fly_grasp(vehicle: Vehicle, plan: FlightPlan) -> None:
    """Hover, grab the object, carry it, release it, hover on, land (the companion morphs meanwhile)."""
    await vehicle.wait_healthy()
    async with vehicle.flight_guard():
        await _climb_to_hover(vehicle, plan)
        await vehicle.sleep(plan.settle_s)
        await vehicle.gripper(True)
        await vehicle.sleep(plan.carry_s)
        await vehicle.gripper(False)
        await vehicle.sleep(plan.after_s)
        await vehicle.stop_offboard()
        await vehicle.land()


async def _climb_to_hover(vehicle: Vehicle, plan: FlightPlan) -> None:
    await vehicle.arm()
    await vehicle.takeoff(-plan.hover_ned_m[2])
    await vehicle.start_offboard(plan.hover_ned_m)
    await vehicle.wait_position(plan.hover_ned_m, tolerance_m=plan.position_tolerance_m)


# --- recording on the simulated bench ------------------------------------------------------
@dataclass
class SnapshotDevice:
    """A :class:`bench.sim.sitl.SimDevice` that records the simulator's own topics (:data:`SIM_TOPICS`).

    Polled in the sim thread; writes one snapshot every ``1 / rate_hz`` s of sim time, logged at
    the wall clock (as the vehicle link's messages are). A failing recorder never stops the sim.
    """

    recorder: Recorder
    rate_hz: float = 50.0
    name: str = "snapshots"
    errors: int = field(default=0, init=False)
    _writer: SnapshotRecorder | None = field(default=None, init=False, repr=False)
    _next_s: float = field(default=0.0, init=False, repr=False)

    def start(self, vehicle: SimVehicle) -> str:
        self._writer = SnapshotRecorder(self.recorder, SIM_TOPICS)
        self._next_s = vehicle.time_s
        return f"snapshots {self.rate_hz:g} Hz"

    def poll(self, vehicle: SimVehicle) -> None:
        if self._writer is None or vehicle.time_s < self._next_s:
            return
        self._next_s += 1.0 / self.rate_hz
        try:
            self._writer.write(vehicle.state, time.time_ns())
        except Exception:
            self.errors += 1
            if self.errors == 1:
                log.exception("recording the simulator's snapshots failed")

    def stop(self) -> None:
        self._writer = None


def flight_recorder(path: Path, trial_spec: dict[str, Any]) -> Recorder:
    """A Recorder for a flight on the simulated bench, with the standard metadata: the vehicle
    TOML, the calibration in use, the trial's spec and the firmware ``.params`` attached."""
    metadata, attachments = standard_metadata(
        vehicle_toml_text(), calibration_metadata(), params_file=FIRMWARE_PARAMS, spec=trial_spec
    )
    return Recorder(path, metadata, attachments)


def record_flight(plan: FlightPlan, out: Path) -> RecordingSummary:
    """Fly ``plan`` on the simulated bench, with the companion, and record it to ``out``; the summary."""
    with flight_recorder(out, plan.spec()) as rec, tempfile.TemporaryDirectory(prefix="bench-dxl-") as tmp:
        dxl = DxlBusDevice(Path(tmp) / "dxl")
        config = SitlConfig(
            seed=plan.seed,
            pickup_mass_kg=plan.pickup_mass_kg,
            pickup_at_m=plan.pickup_at_m,
            recorder=rec,
            devices=(dxl, SnapshotDevice(rec, plan.snapshot_rate_hz)),
        )
        asyncio.run(_fly(plan, config, rec, dxl.link_path))
    return open_recording(out).summary()


async def _fly(plan: FlightPlan, config: SitlConfig, rec: Recorder, dxl_path: Path) -> None:
    companion_port = free_udp_port()
    async with (
        asyncio.timeout(240.0),
        sim_link(config, recorder=rec, extra_mavlink=(f"udpout://127.0.0.1:{companion_port}",)) as (link, _sitl),
        running_companion(f"udpin://127.0.0.1:{companion_port}", f"serial://{dxl_path}", plan.companion, rec),
    ):
        if plan.kind == "hover":
            await fly_hover(link, plan)
        else:
            await fly_grasp(link, plan)


@asynccontextmanager
async def running_companion(vehicle_url: str, arms_url: str, mode: str, rec: Recorder) -> AsyncIterator[None]:
    """The companion's loop on a thread of this process while the block runs (it records into ``rec``)."""
    with open_companion(vehicle_url, arms_url, mode, recorder=rec) as shell:
        thread = threading.Thread(target=shell.run, name="companion", daemon=True)
        thread.start()
        try:
            yield
        finally:
            shell.stop()
            await asyncio.to_thread(thread.join, 5.0)
