"""The backend the service drives: where each device is, what state it is in, and the idle e-stop.

========  ==========================================  ======================================  ==================
backend   stand (calibrations)                         vehicle and arms (trials, parameters)   e-stop when idle
========  ==========================================  ======================================  ==================
sim       ``sim://`` twin on a pty, per calibration    the simulated bench per trial; a twin   nothing is running
                                                       per parameter request, its parameters
                                                       kept in ``DATA/sim-vehicle.params``
hw        ``--stand`` (``serial://``)                  ``--vehicle`` (MAVLink), ``--arms``     ``THR,1000`` +
                                                       (the companion runs here with them)     ``ESTOP`` to the stand
replay    ``--recording`` (a stand sweep MCAP)         none: trials are refused                nothing to stop
========  ==========================================  ======================================  ==================
"""

from __future__ import annotations

import contextlib
import math
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bench import project
from bench.devices.stand.base import Sample, Stand
from bench.devices.uri import parse
from bench.errors import UserError
from bench.service.config import ServiceConfig

#: the simulated stand of the ``sim`` backend: 5x faster than real time (``bench calibrate`` runs it at 20x;
#: the service shares its cores with a simulated flight, and a starved 20x stand trips its own timeouts)
SIM_STAND = "sim://?seed=1&time_scale=5"


def default_stand_recording() -> Path:
    """The replay backend's stand sweep without ``--recording``: ``recordings/stand_sweep.mcap`` in the
    project folder (:mod:`bench.project`)."""
    return project.current().recordings / "stand_sweep.mcap"


class NoDevice(UserError):
    """The backend has no such device (a trial on the replay backend, a stand not configured)."""


@dataclass
class _Open:
    stand: Stand | None = None
    stand_job: int | None = None


class Devices:
    def __init__(self, config: ServiceConfig) -> None:
        self.config = config
        self._lock = threading.Lock()
        self._open = _Open()
        for name in ("stand_url", "vehicle_url", "arms_url"):
            url = getattr(config, name)
            if url is not None:
                parse(url)  # a bad connection string is refused at start, not at the first job

    # --- where the devices are --------------------------------------------------------------
    @property
    def backend(self) -> str:
        return self.config.backend

    def stand_url(self) -> str:
        c = self.config
        if c.backend == "sim":
            return SIM_STAND
        if c.backend == "replay":
            return f"replay://{c.replay_recording or default_stand_recording()}"
        if c.stand_url is None:
            raise NoDevice("the hw backend has no stand: start the service with --stand serial://DEVICE", field="stand")
        return c.stand_url

    def trial_links(self) -> tuple[str | None, str | None]:
        """(vehicle, arms) for :func:`~bench.trials.trial.run_trial`: (None, None) is the simulated bench."""
        c = self.config
        if c.backend == "sim":
            return None, None
        if c.backend == "replay":
            raise NoDevice("the replay backend has no vehicle to fly: use --backend sim or hw", field="backend")
        if c.vehicle_url is None:
            raise NoDevice("the hw backend has no vehicle: start the service with --vehicle URL", field="vehicle")
        return c.vehicle_url, c.arms_url

    def params_url(self) -> str | None:
        """The vehicle's MAVLink for parameters (None on the sim backend: a twin per request)."""
        c = self.config
        if c.backend == "replay":
            raise NoDevice("the replay backend has no vehicle parameters", field="backend")
        if c.backend == "hw" and c.vehicle_url is None:
            raise NoDevice("the hw backend has no vehicle: start the service with --vehicle URL", field="vehicle")
        return c.vehicle_url

    @property
    def sim_params(self) -> Path:
        """The simulated vehicle's parameter memory: what a push left, what the next trial flies with."""
        return self.config.data / "sim-vehicle.params"

    # --- the stand while a calibration holds it -----------------------------------------------
    def stand_opened(self, stand: Stand, job_id: int) -> None:
        with self._lock:
            self._open = _Open(stand, job_id)

    def stand_closed(self) -> None:
        with self._lock:
            self._open = _Open()

    def stand_estop(self, reason: str) -> str:
        """The stand's e-stop, now: on the open driver if a job holds it, else straight to the port."""
        with self._lock:
            stand = self._open.stand
        if stand is not None:
            stand.estop(reason)  # never blocks, never raises
            return "throttle to minimum and ESTOP sent"
        c = self.config
        if c.backend == "hw" and c.stand_url is not None and parse(c.stand_url).scheme == "serial":
            threading.Thread(target=_send_estop, args=(c.stand_url,), daemon=True, name="stand-estop").start()
            return "throttle to minimum and ESTOP sent to the port"
        return "no stand motor is running"

    # --- probing the idle devices ----------------------------------------------------------------
    def arms_url(self) -> str | None:
        """The arm servos a probe opens: ``--arms`` on hw, a simulated bus on sim, none on replay."""
        c = self.config
        return c.arms_url if c.backend == "hw" else ("sim://" if c.backend == "sim" else None)

    def probe(self, running: dict[str, int]) -> dict[str, Any]:
        """Open each idle device and ask it how it is (a device a job holds is left alone)."""
        from bench.connect import open_arms, open_stand

        out: dict[str, Any] = {}
        if "stand" in running:
            out["stand"] = {"ok": None, "skipped": f"in use by job {running['stand']}"}
        else:
            try:
                with open_stand(self.stand_url()) as stand:
                    info = stand.info
                    out["stand"] = {
                        "ok": True,
                        "id": info.stand_id,
                        "firmware": info.firmware,
                        "protocol": info.protocol_version,
                    }
            except UserError as exc:
                out["stand"] = {"ok": False, "error": str(exc)}
        url = self.arms_url()
        if url is None:
            out["arms"] = {"ok": None, "skipped": f"the {self.backend} backend has no servos"}
        elif "vehicle" in running:
            out["arms"] = {"ok": None, "skipped": f"in use by job {running['vehicle']}"}
        else:
            try:
                with open_arms(url) as arms:
                    st = arms.state()
                out["arms"] = {"ok": not st.faulted, "servos": [_servo(r) for r in st.servos]}
                if st.faults:
                    out["arms"]["faults"] = [str(f) for f in st.faults]
            except UserError as exc:
                out["arms"] = {"ok": False, "error": str(exc)}
        return out

    # --- status --------------------------------------------------------------------------------
    def status(
        self, vehicle_live: dict[str, Any] | None, running: dict[str, int], *, probe: bool = False
    ) -> dict[str, Any]:
        """The backend, each device's state and the job holding it (``running``: device -> job id);
        ``vehicle_live``: the live stream's vehicle section; ``probe``: also :meth:`probe` the idle ones."""
        c = self.config
        with self._lock:
            stand = self._open.stand
        stand_state: dict[str, Any] = {"url": _safe(self.stand_url), "in_use_by": running.get("stand")}
        if stand is not None:
            sample = getattr(stand, "last_sample", None)
            stand_state.update(
                connected=True,
                id=stand.info.stand_id,
                link=stand.stats.as_dict(),
                last_sample=stand_sample(sample) if sample is not None else None,
            )
        else:
            stand_state["connected"] = False
        vehicle: dict[str, Any] = {
            "url": c.vehicle_url if c.backend == "hw" else ("simulated, per trial" if c.backend == "sim" else None),
            "in_use_by": running.get("vehicle"),
            "flying": vehicle_live is not None and running.get("vehicle") is not None,
        }
        arms: dict[str, Any] = {"url": c.arms_url if c.backend == "hw" else None}
        if vehicle_live is not None and running.get("vehicle") is not None:
            vehicle.update(phase=vehicle_live.get("phase"), landed=vehicle_live.get("landed"))
            arms.update(theta_deg=vehicle_live.get("theta_deg"), faulted=vehicle_live.get("faulted_arms", []))
        out = {"backend": c.backend, "stand": stand_state, "vehicle": vehicle, "arms": arms}
        if probe:
            out["probe"] = self.probe(running)
        return out


def stand_sample(s: Sample) -> dict[str, Any]:
    """A stand :class:`~bench.devices.stand.base.Sample` as the device status and the live stream show it."""
    return {
        "t_s": s.t_s,
        "throttle_us": s.throttle_us,
        "thrust_n": s.thrust_n,
        "electrical_power_w": s.electrical_power_w,
        "rpm": s.rpm,
    }


def _servo(r: Any) -> dict[str, Any]:
    return {
        "servo_id": r.servo_id,
        "arm": r.arm,
        "responding": r.responding,
        "theta_deg": round(math.degrees(r.theta_rad), 2),
        "temperature_c": r.temperature_c,
        "input_voltage_v": r.input_voltage_v,
        "hardware_error": r.hardware_error,
        "torque_enabled": r.torque_enabled,
    }


def _safe(fn: Any) -> str | None:
    try:
        return str(fn())
    except UserError:
        return None


def _send_estop(url: str) -> None:
    from bench.devices.stand.hw import DEFAULT_BAUD, send_estop

    cs = parse(url)
    with contextlib.suppress(UserError):
        send_estop(cs.target, cs.baud(DEFAULT_BAUD))
