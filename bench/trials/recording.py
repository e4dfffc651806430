"""What a flight on the simulated bench records besides the links: the simulator's own topics, and the recorder.

* :class:`SnapshotDevice`: a :class:`bench.sim.sitl.SimDevice` that records :data:`SIM_TOPICS`
  (the truth) from the simulator's thread;
* :func:`flight_recorder`: a :class:`Recorder` with the standard metadata (the vehicle TOML, the
  calibration in use, the trial's spec, the firmware ``.params`` attached);
* :func:`record_moments`: the trial's moments (:func:`bench.trials.phases.moments`: take-off, morph,
  hold, crash) on ``/log`` as the part ``trial.phases``, each ``NAME: detail`` at its own time, for the
  dashboards to mark.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bench.sim.lockstep import SnapshotRecorder
from bench.sim.mavlink.param_table import FIRMWARE_PARAMS
from bench.telemetry import messages as m
from bench.telemetry.metadata import standard_metadata
from bench.telemetry.recorder import Recorder
from bench.trials.calibration.store import calibration_metadata
from bench.trials.phases import MOMENTS_LOG_NAME
from bench.vehicles import vehicle_toml_text

if TYPE_CHECKING:
    from bench.sim.vehicle.vehicle import SimVehicle

log = logging.getLogger(__name__)

#: the topic the trial's moments go on
MOMENTS_TOPIC = "/log"
#: what the simulator side records; the vehicle link records /vehicle/state, /vehicle/rotors, /vehicle/mode
#: (``/arms/state`` comes from the companion's Dynamixel driver: what the servos report)
SIM_TOPICS = ("/sim/truth_state", "/sim/truth", "/vehicle/controller", "/vehicle/setpoint")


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


def record_moments(recorder: Recorder, moments: list[dict[str, Any]], t0_ns: int) -> None:
    """Each of ``moments`` ({"moment", "t_s", "detail"}, the flight's clock) on :data:`MOMENTS_TOPIC`,
    stamped and logged at ``t0_ns`` (the recording's time of the flight's t = 0) plus its ``t_s``."""
    for moment in moments:
        t_ns = t0_ns + round(moment["t_s"] * 1e9)
        msg = m.Log(level=m.Log.INFO, message=f"{moment['moment']}: {moment['detail']}", name=MOMENTS_LOG_NAME)
        msg.timestamp.FromNanoseconds(t_ns)
        recorder.write(MOMENTS_TOPIC, msg, t_ns)
