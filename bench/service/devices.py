"""The backend the service drives: where each device is, what state it is in, and the idle e-stop.

========  ==========================================  ======================================  ==================
backend   stand (calibrations)                         vehicle and arms (trials, parameters)   e-stop when idle
========  ==========================================  ======================================  ==================
sim       ``sim://`` twin on a pty, per calibration    the simulated bench per trial; a twin   nothing is running
                                                       per parameter request, its parameters
                                                       kept in ``DATA/sim-vehicle.params``
hw        ``--stand`` (``serial://``)                  ``--vehicle`` (MAVLink), ``--arms``     ``THR,1000`` +
                                                       (the companion runs here with them)     ``ESTOP`` to the
                                                                                               stand; LAND (asked
                                                                                               twice: flight
                                                                                               termination) to
                                                                                               the vehicle; the
                                                                                               arms held
replay    ``--recording`` (a stand sweep MCAP)         none: trials are refused                nothing to stop
========  ==========================================  ======================================  ==================

The idle e-stop of the vehicle and the arms reaches a device no job holds (flown by another client,
say): each has one worker thread of its own (:class:`DeviceStopper`) that opens the device, sends the
stop and closes it, so the e-stop's answer never waits on a link. What the worker last did is in
``GET /api/devices`` (``estop``).
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
from collections.abc import Callable
from contextlib import AbstractContextManager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bench import project
from bench.devices.stand.base import Sample, Stand
from bench.devices.uri import parse
from bench.errors import BenchError, UserError
from bench.service.config import ServiceConfig

log = logging.getLogger(__name__)

#: the simulated stand of the ``sim`` backend: 5x faster than real time (``bench calibrate`` runs it at 20x;
#: the service shares its cores with a simulated flight, and a starved 20x stand trips its own timeouts)
SIM_STAND = "sim://?seed=1&time_scale=5"
#: MAV_CMD_NAV_LAND and MAV_CMD_DO_FLIGHTTERMINATION (common.xml)
MAV_CMD_NAV_LAND, MAV_CMD_DO_FLIGHTTERMINATION = 21, 185
#: how long the idle vehicle e-stop waits for the vehicle's heartbeat on its link, s
VEHICLE_WAIT_S = 5.0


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


class DeviceStopper:
    """One device's idle e-stop on a thread of its own: :meth:`request` returns at once; the worker
    carries out the strongest stop asked (``"terminate"`` over ``"land"``), then any asked meanwhile.

    ``work(action)`` opens the device, stops it and returns what it did (one line); a
    :class:`~bench.errors.BenchError` it raises is what it could not do.
    """

    def __init__(self, name: str, work: Callable[[str], str]) -> None:
        self.name = name
        self._work = work
        self._lock = threading.Lock()
        self._wanted: str | None = None
        self._thread: threading.Thread | None = None
        #: what the worker did last (None: never asked)
        self.last: str | None = None

    def request(self, action: str) -> None:
        with self._lock:
            if self._wanted != "terminate":
                self._wanted = action
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name=f"{self.name}-estop", daemon=True)
                self._thread.start()

    def join(self, timeout_s: float) -> None:
        thread = self._thread
        if thread is not None:
            thread.join(timeout_s)

    def _run(self) -> None:
        while True:
            with self._lock:
                action, self._wanted = self._wanted, None
                if action is None:
                    self._thread = None
                    return
            try:
                self.last = self._work(action)
            except BenchError as exc:
                self.last = f"{action} not sent: {exc}"
            except Exception as exc:  # the e-stop's worker outlives a driver's bug, and says so
                log.exception("the %s e-stop failed", self.name)
                self.last = f"{action} not sent: internal error {type(exc).__name__}"


class Devices:
    def __init__(self, config: ServiceConfig) -> None:
        self.config = config
        self._lock = threading.Lock()
        self._open = _Open()
        self.vehicle_stopper = DeviceStopper("vehicle", self._stop_vehicle)
        self.arms_stopper = DeviceStopper("arms", self._hold_arms)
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

    # --- the vehicle and the arms when no trial holds them ---------------------------------------
    def vehicle_estop(self, *, terminate: bool) -> str:
        """The e-stop of a vehicle no trial flies: on hw, LAND (``terminate``: flight termination) sent
        on the vehicle's link by :attr:`vehicle_stopper`; otherwise there is no vehicle to reach."""
        c = self.config
        if c.backend != "hw" or c.vehicle_url is None:
            return "no trial is flying" if c.backend == "sim" else f"the {c.backend} backend has no vehicle"
        action = "terminate" if terminate else "land"
        self.vehicle_stopper.request(action)
        what = "flight termination (motors stopped)" if terminate else "LAND"
        return f"{what} being sent to {c.vehicle_url} (no trial is flying; GET /api/devices says how it went)"

    def arms_estop(self) -> str:
        """The e-stop of arms no trial moves: on hw with ``--arms``, each servo held where it is."""
        c = self.config
        if c.backend != "hw" or c.arms_url is None:
            return "not moving"
        self.arms_stopper.request("hold")
        return f"holding: being sent to {c.arms_url} (no trial is running)"

    def _stop_vehicle(self, action: str) -> str:
        from bench.devices.vehicle.mavlink_session import Identity, MavlinkSession

        url = self.config.vehicle_url
        assert url is not None
        # system 255, MAV_COMP_ID_MISSIONPLANNER, MAV_TYPE_GCS: a ground station commanding the vehicle
        session = MavlinkSession.open(url, Identity(255, 190, 6), timeout_s=VEHICLE_WAIT_S)
        try:
            if action == "terminate":
                result = session.command(MAV_CMD_DO_FLIGHTTERMINATION, (1.0,), retries=4)
            else:
                nan = math.nan
                result = session.command(MAV_CMD_NAV_LAND, (0.0, 0.0, 0.0, nan, nan, nan, nan), retries=4)
        finally:
            session.close()
        name = "flight termination" if action == "terminate" else "LAND"
        if result is None:
            return f"{name} sent to {url}: no COMMAND_ACK"
        return f"{name} sent to {url}: " + ("accepted" if result == 0 else f"refused (MAV_RESULT {result})")

    def _hold_arms(self, _action: str) -> str:
        from bench.connect import open_arms

        url = self.config.arms_url
        assert url is not None
        with open_arms(url) as arms:
            theta = arms.hold()
        return "held at " + ", ".join(f"{math.degrees(t):.1f}" for t in theta) + " deg"

    # --- probing the idle devices ----------------------------------------------------------------
    def arms_url(self) -> str | None:
        """The arm servos a probe opens: ``--arms`` on hw, a simulated bus on sim, none on replay."""
        c = self.config
        return c.arms_url if c.backend == "hw" else ("sim://" if c.backend == "sim" else None)

    def probe(
        self, running: dict[str, int], reserve: Callable[[str, str], AbstractContextManager[None]] | None = None
    ) -> dict[str, Any]:
        """Open each idle device and ask it how it is (a device a job holds is left alone).

        ``reserve(device, holder)`` (the job manager's :meth:`~bench.service.jobs.JobManager.reserve`)
        holds each device while it is open, so no job can start on it meanwhile and a device that
        became busy since ``running`` was read is skipped: the check and the hold are one step."""
        from bench.connect import open_arms, open_stand
        from bench.service.jobs import Busy

        def held(device: str) -> AbstractContextManager[None]:
            return reserve(device, "a device probe") if reserve is not None else contextlib.nullcontext()

        out: dict[str, Any] = {}
        if "stand" in running:
            out["stand"] = {"ok": None, "skipped": f"in use by job {running['stand']}"}
        else:
            try:
                with held("stand"), open_stand(self.stand_url()) as stand:
                    info = stand.info
                    out["stand"] = {
                        "ok": True,
                        "id": info.stand_id,
                        "firmware": info.firmware,
                        "protocol": info.protocol_version,
                    }
            except Busy as exc:
                out["stand"] = {"ok": None, "skipped": str(exc)}
            except UserError as exc:
                out["stand"] = {"ok": False, "error": str(exc)}
        url = self.arms_url()
        if url is None:
            out["arms"] = {"ok": None, "skipped": f"the {self.backend} backend has no servos"}
        elif "vehicle" in running:
            out["arms"] = {"ok": None, "skipped": f"in use by job {running['vehicle']}"}
        else:
            try:
                with held("vehicle"), open_arms(url) as arms:  # the arms fly with the vehicle's jobs
                    st = arms.state()
                out["arms"] = {"ok": not st.faulted, "servos": [_servo(r) for r in st.servos]}
                if st.faults:
                    out["arms"]["faults"] = [str(f) for f in st.faults]
            except Busy as exc:
                out["arms"] = {"ok": None, "skipped": str(exc)}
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
        estops = {"vehicle": self.vehicle_stopper.last, "arms": self.arms_stopper.last}
        if any(estops.values()):
            vehicle["estop"], arms["estop"] = estops["vehicle"], estops["arms"]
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
