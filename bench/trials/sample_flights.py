"""The sample hover and grasp-and-drop flights: flown on the simulated bench, recorded to MCAP.

::

    bench trial hover -o recordings/hover.mcap [--seed 1]
    bench trial grasp -o recordings/grasp_drop.mcap [--seed 1]

The simulated autopilot runs in this process (:func:`bench.connect.sim_link`) and a
:class:`~bench.devices.vehicle.hw.VehicleLink` flies it through MAVSDK. One :class:`Recorder`
takes both sides of the flight:

- the vehicle link: ``/vehicle/command`` (every command and its outcome), ``/vehicle/state``,
  ``/vehicle/rotors`` and ``/vehicle/mode`` (MAVSDK telemetry);
- the simulator: ``/sim/truth_state``, ``/sim/truth``, ``/arms/state``, ``/vehicle/controller``,
  ``/vehicle/setpoint`` (:class:`SnapshotDevice`, 50 Hz of sim time) and ``/mavlink`` (commands,
  acks, parameters, text);
- the script: ``/arms/command`` (arm goals).

with :func:`~bench.telemetry.metadata.standard_metadata`: the vehicle TOML, the plan
(:meth:`FlightPlan.spec`) and the firmware ``.params`` file attached.

The flights themselves (:func:`fly_hover`, :func:`fly_grasp`) are written against
:class:`~bench.devices.vehicle.base.Vehicle`, so they fly a replay of their own recording too.
In the grasp flight the script plays the companion with what it knows rather than estimates:
the mass properties it pushes (``MQ_MASS``, ``MQ_COG_X/Y``, ``MQ_J**``, eq (13)) are the model's
for the known object (``spec.payload.grasp_*``) at the optimal morphology (eq (10), exact
solver), and it turns the arms with the simulator's ``command_arms`` in this process: no
Dynamixel link is used.
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from bench.connect import sim_link
from bench.devices.arms.base import clamp_goals
from bench.devices.arms.records import command_message as arms_command_message
from bench.devices.vehicle.base import Vehicle
from bench.errors import UserError
from bench.model.geometry import X_CONFIG_RAD
from bench.model.mass import mass_properties
from bench.model.morphology import optimal_morphology
from bench.model.vehicle import Payload, VehicleSpec
from bench.sim.lockstep import SnapshotRecorder
from bench.sim.mavlink.params import FIRMWARE_PARAMS
from bench.sim.sitl import SitlConfig, check_config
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
SIM_TOPICS = ("/sim/truth_state", "/sim/truth", "/arms/state", "/vehicle/controller", "/vehicle/setpoint")
ARMS_COMMAND_TOPIC = "/arms/command"
#: moves the arms to four angles (rad, arms 1..4)
MoveArms = Callable[[Sequence[float]], object]


@dataclass(frozen=True)
class FlightPlan:
    """One sample flight (m NED from home, s). ``pickup_*`` is the object within the gripper's reach."""

    kind: Literal["hover", "grasp"]
    seed: int = 1
    hover_ned_m: tuple[float, float, float] = (0.0, 0.0, -2.0)
    position_tolerance_m: float = 0.15
    #: hover: the offboard hold
    hold_s: float = 10.0
    #: grasp: hover before the grab; with the object at the optimal morphology; after the restore
    settle_s: float = 3.0
    carry_s: float = 6.0
    after_s: float = 4.0
    #: grasp: from the grab (release) to the new parameters, as a companion's estimator would take
    react_s: float = 1.0
    pickup_mass_kg: float = 0.0
    pickup_at_m: tuple[float, float] = (0.0, 0.0)
    #: sim-side snapshot rate (sim time)
    snapshot_rate_hz: float = 50.0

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


async def fly_grasp(vehicle: Vehicle, plan: FlightPlan, spec: VehicleSpec, move_arms: MoveArms) -> None:
    """Hover, grab the object, morph for it, carry it, release it, morph back, land.

    After the grab (and after the release) the companion's part: ``move_arms`` to the optimal
    morphology (X after the release) and push the model's mass properties (eq (13)) there.
    """
    payload = Payload(plan.pickup_mass_kg, plan.pickup_at_m)
    carry_rad = optimal_morphology(spec, payload).theta_rad  # eq (10)
    await vehicle.wait_healthy()
    async with vehicle.flight_guard():
        await _climb_to_hover(vehicle, plan)
        await vehicle.sleep(plan.settle_s)
        await vehicle.gripper(True)
        await vehicle.sleep(plan.react_s)
        await morph(vehicle, spec, carry_rad, payload, move_arms)
        await vehicle.sleep(plan.carry_s)
        await vehicle.gripper(False)
        await vehicle.sleep(plan.react_s)
        await morph(vehicle, spec, X_CONFIG_RAD, None, move_arms)
        await vehicle.sleep(plan.after_s)
        await vehicle.stop_offboard()
        await vehicle.land()


async def _climb_to_hover(vehicle: Vehicle, plan: FlightPlan) -> None:
    await vehicle.arm()
    await vehicle.takeoff(-plan.hover_ned_m[2])
    await vehicle.start_offboard(plan.hover_ned_m)
    await vehicle.wait_position(plan.hover_ned_m, tolerance_m=plan.position_tolerance_m)


async def morph(
    vehicle: Vehicle,
    spec: VehicleSpec,
    theta_rad: Sequence[float] | np.ndarray,
    payload: Payload | None,
    move_arms: MoveArms,
) -> None:
    """Turn the arms to ``theta_rad`` and tell the autopilot the new geometry and mass properties."""
    theta = [float(t) for t in theta_rad]
    move_arms(theta)
    for name, value in companion_params(spec, theta, payload).items():
        await vehicle.set_param(name, value)


def companion_params(spec: VehicleSpec, theta_rad: Sequence[float], payload: Payload | None) -> dict[str, float]:
    """``MQ_*`` parameters for arms at ``theta_rad`` carrying ``payload``: mass, CoG, inertia (eq (13)), arms."""
    theta = np.asarray(theta_rad, dtype=float)
    mp = mass_properties(spec, theta, payload)
    j = np.asarray(mp.inertia_body_kg_m2)
    params = {
        "MQ_MASS": float(mp.mass_kg),
        "MQ_COG_X": float(mp.cog_body_m[0]),
        "MQ_COG_Y": float(mp.cog_body_m[1]),
        "MQ_JXX": float(j[0, 0]),
        "MQ_JYY": float(j[1, 1]),
        "MQ_JZZ": float(j[2, 2]),
        "MQ_JXY": float(j[0, 1]),
        "MQ_JXZ": float(j[0, 2]),
        "MQ_JYZ": float(j[1, 2]),
    }
    params.update({f"MQ_ARM{n + 1}_DEG": math.degrees(float(t)) for n, t in enumerate(theta)})
    return params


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


def record_flight(plan: FlightPlan, out: Path, spec: VehicleSpec | None = None) -> RecordingSummary:
    """Fly ``plan`` on the simulated bench and record it to ``out``; the recording's summary."""
    spec = spec or load_vehicle()
    config = SitlConfig(seed=plan.seed, pickup_mass_kg=plan.pickup_mass_kg, pickup_at_m=plan.pickup_at_m)
    check_config(config)  # before the recording exists: bad input leaves no file behind
    with flight_recorder(out, plan.spec()) as rec:
        config = dataclasses.replace(config, recorder=rec, devices=(SnapshotDevice(rec, plan.snapshot_rate_hz),))
        asyncio.run(_fly(plan, spec, config, rec))
    return open_recording(out).summary()


async def _fly(plan: FlightPlan, spec: VehicleSpec, config: SitlConfig, rec: Recorder) -> None:
    async with asyncio.timeout(180.0), sim_link(config, recorder=rec) as (link, sitl):
        if plan.kind == "hover":
            await fly_hover(link, plan)
            return

        def move_arms(theta_rad: Sequence[float]) -> None:
            result = clamp_goals(theta_rad, *spec.theta_bounds_rad)
            sitl.vehicle.command_arms(result.goal_rad)
            rec.write(ARMS_COMMAND_TOPIC, arms_command_message(result, time.time_ns()))

        await fly_grasp(link, plan, spec, move_arms)
