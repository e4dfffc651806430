"""Batch runs of the simulated vehicle without the wall clock, optionally recorded to MCAP.

::

    veh = SimVehicle(payload=Payload(1.0, (0.0, 0.15)))
    with Recorder("hover.mcap") as rec:
        result = run_lockstep(veh, 30.0, recorder=rec, record_every=10, script=my_trial)
    print(result.real_time_factor)

``script(t_s, vehicle)`` is called before every tick, or every ``script_every`` ticks (it may
command the vehicle). With a recorder, every ``record_every`` ticks a :class:`SnapshotRecorder`
writes ``/vehicle/state``,
``/sim/truth_state``, ``/vehicle/rotors``, ``/arms/state``, ``/sim/truth``, ``/vehicle/controller``
and ``/vehicle/setpoint``, plus ``/vehicle/mode`` when the mode, arming or landed state change.
Log times are ``start_time_ns`` (default: the wall clock at the start) plus the simulated time.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass
from typing import Protocol

from google.protobuf.timestamp_pb2 import Timestamp

from bench.sim.vehicle.snapshot import VehicleSnapshot
from bench.sim.vehicle.vehicle import SimVehicle
from bench.telemetry import messages as m
from bench.telemetry.recorder import Recorder

Script = Callable[[float, SimVehicle], None]
#: PWM the ESCs see: 1000 + 1000 u us when armed, 900 us disarmed (as the MAVLink face reports)
PWM_MIN_US, PWM_DISARMED_US = 1000.0, 900.0


@dataclass(frozen=True)
class LockstepResult:
    """What a run did and how fast."""

    ticks: int
    sim_time_s: float
    wall_time_s: float
    records: int
    crashed: str | None

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else math.inf


def _state_message(
    s: VehicleSnapshot,
    log_time_ns: int,
    pos_ned_m: Sequence[float],
    vel_ned_m_s: Sequence[float],
    q_wxyz: Sequence[float],
    rates_body_rad_s: Sequence[float],
) -> m.VehicleState:
    """A VehicleState of the snapshot's flags with the given (estimated or true) kinematics."""
    state = m.VehicleState(armed=s.armed, landed=s.landed)
    _stamp(state, log_time_ns)
    _vec(state.pos_ned_m, pos_ned_m)
    _vec(state.vel_ned_m_s, vel_ned_m_s)
    _quat(state.q_wxyz, q_wxyz)
    _vec(state.rates_body_rad_s, rates_body_rad_s)
    return state


class _Stamped(Protocol):
    """A catalogue message: every one has a ``timestamp``."""

    @property
    def timestamp(self) -> Timestamp: ...


def _stamp(msg: _Stamped, t_ns: int) -> None:
    """Set ``msg.timestamp`` (cheaper than Timestamp.FromNanoseconds on this hot path)."""
    msg.timestamp.seconds, msg.timestamp.nanos = divmod(t_ns, 1_000_000_000)


def _vec(msg: m.Vector3, v: Sequence[float]) -> None:
    msg.x, msg.y, msg.z = v


def _quat(msg: m.Quaternion, q: Sequence[float]) -> None:
    msg.w, msg.x, msg.y, msg.z = q


#: every topic a :class:`SnapshotRecorder` can write
SNAPSHOT_TOPICS = frozenset(
    {
        "/vehicle/state",
        "/sim/truth_state",
        "/vehicle/rotors",
        "/arms/state",
        "/sim/truth",
        "/vehicle/controller",
        "/vehicle/setpoint",
        "/vehicle/mode",
    }
)


class SnapshotRecorder:
    """Writes vehicle snapshots to the catalogue topics of a :class:`Recorder`.

    :param topics: write only these of :data:`SNAPSHOT_TOPICS` (default: all), e.g. to leave
        ``/vehicle/state``, ``/vehicle/rotors`` and ``/vehicle/mode`` to a vehicle link recording
        the same flight into the same file
    """

    def __init__(self, recorder: Recorder, topics: Collection[str] | None = None) -> None:
        self._rec = recorder
        self._topics = SNAPSHOT_TOPICS if topics is None else frozenset(topics)
        unknown = self._topics - SNAPSHOT_TOPICS
        if unknown:
            raise ValueError(f"SnapshotRecorder cannot write {sorted(unknown)}")
        self._mode_key: tuple[int, int, bool, int] | None = None
        self.records = 0

    def write(self, s: VehicleSnapshot, log_time_ns: int) -> None:
        """Record one snapshot at ``log_time_ns``."""
        rec, topics = self._rec, self._topics
        if "/vehicle/state" in topics:  # what the firmware estimates (and MAVLink reports)
            rec.write(
                "/vehicle/state",
                _state_message(s, log_time_ns, s.pos_ned_m, s.vel_ned_m_s, s.q_wxyz, s.rates_body_rad_s),
                log_time_ns,
            )
        if "/sim/truth_state" in topics:
            rec.write(
                "/sim/truth_state",
                _state_message(
                    s, log_time_ns, s.true_pos_ned_m, s.true_vel_ned_m_s, s.true_q_wxyz, s.true_rates_body_rad_s
                ),
                log_time_ns,
            )
        if "/vehicle/rotors" in topics:
            self._write_rotors(s, log_time_ns)
        if "/arms/state" in topics:
            self._write_arms(s, log_time_ns)
        if "/sim/truth" in topics:
            self._write_truth(s, log_time_ns)
        if "/vehicle/controller" in topics:
            self._write_controller(s, log_time_ns)
        if "/vehicle/setpoint" in topics:
            self._write_setpoint(s, log_time_ns)
        self.records += 1
        if "/vehicle/mode" in topics:
            self._write_mode(s, log_time_ns)

    def _write_rotors(self, s: VehicleSnapshot, log_time_ns: int) -> None:
        pwm = [PWM_MIN_US + 1000.0 * u if s.armed else PWM_DISARMED_US for u in s.actuator_output]
        rotors = m.RotorState(
            command_n=s.rotor_cmd_n,
            thrust_n=s.rotor_thrust_n,
            rpm=s.rotor_rpm,
            actuator_output=s.actuator_output,
            pwm_us=pwm,
            thrust_measured=True,
        )
        _stamp(rotors, log_time_ns)
        self._rec.write("/vehicle/rotors", rotors, log_time_ns)

    def _write_arms(self, s: VehicleSnapshot, log_time_ns: int) -> None:
        moving = any(abs(g - t) > 1e-4 for g, t in zip(s.theta_goal_rad, s.theta_meas_rad, strict=True))
        arms = m.ArmState(theta_cmd_rad=s.theta_goal_rad, theta_meas_rad=s.theta_meas_rad, moving=moving)
        _stamp(arms, log_time_ns)
        self._rec.write("/arms/state", arms, log_time_ns)

    def _write_truth(self, s: VehicleSnapshot, log_time_ns: int) -> None:
        truth = m.MassEstimate(
            mass_kg=s.mass_kg,
            inertia_body_kg_m2=[v for row in s.inertia_body_kg_m2 for v in row],
            payload_mass_kg=s.payload_mass_kg,
            source="truth",
        )
        _stamp(truth, log_time_ns)
        _vec(truth.cog_body_m, s.cog_body_m)
        if s.payload_pos_body_m is not None:
            truth.payload_pos_body_m.x, truth.payload_pos_body_m.y = s.payload_pos_body_m
        self._rec.write("/sim/truth", truth, log_time_ns)

    def _write_controller(self, s: VehicleSnapshot, log_time_ns: int) -> None:
        ctl = m.ControllerState(collective_thrust_n=s.collective_thrust_n)
        _stamp(ctl, log_time_ns)
        _vec(ctl.f_des_ned_n, s.f_des_ned_n)
        _quat(ctl.q_des_wxyz, s.q_des_wxyz)
        _vec(ctl.torque_des_body_n_m, s.torque_des_body_n_m)
        _vec(ctl.pos_err_ned_m, s.pos_err_ned_m)
        self._rec.write("/vehicle/controller", ctl, log_time_ns)

    def _write_setpoint(self, s: VehicleSnapshot, log_time_ns: int) -> None:
        sp = m.PositionSetpoint(yaw_rad=s.setpoint_yaw_rad, source=s.mode_name)
        _stamp(sp, log_time_ns)
        _vec(sp.pos_ned_m, s.setpoint_pos_ned_m)
        _vec(sp.vel_ned_m_s, s.setpoint_vel_ned_m_s)
        self._rec.write("/vehicle/setpoint", sp, log_time_ns)

    def _write_mode(self, s: VehicleSnapshot, log_time_ns: int) -> None:
        key = (s.main_mode, s.sub_mode, s.armed, s.landed_state)
        if key != self._mode_key:
            self._mode_key = key
            mode = m.FlightMode(
                px4_main_mode=s.main_mode,
                px4_sub_mode=s.sub_mode,
                name=s.mode_name,
                armed=s.armed,
                landed_state=s.landed_state,
            )
            _stamp(mode, log_time_ns)
            self._rec.write("/vehicle/mode", mode, log_time_ns)


def run_lockstep(
    vehicle: SimVehicle,
    duration_s: float,
    *,
    recorder: Recorder | None = None,
    record_every: int = 1,
    script: Script | None = None,
    script_every: int = 1,
    start_time_ns: int | None = None,
    stop_on_crash: bool = True,
) -> LockstepResult:
    """Step ``vehicle`` for ``duration_s`` simulated seconds as fast as possible.

    :param recorder: where to write the snapshots (None: no recording)
    :param record_every: record every this many 1 ms ticks (10 -> 100 Hz per topic)
    :param script: called as ``script(t_s, vehicle)`` before every tick
    :param script_every: ... or before every this many ticks (a 50 Hz companion: 20), the vehicle
        stepped that many at a time in between
    :param start_time_ns: log time of simulated t = 0 (default: now)
    :param stop_on_crash: return as soon as the vehicle crashes
    """
    if not (math.isfinite(duration_s) and duration_s >= 0):
        raise ValueError(f"duration_s must be finite and >= 0, got {duration_s}")
    if int(record_every) != record_every or record_every < 1:
        raise ValueError(f"record_every must be a positive integer, got {record_every}")
    record_every = int(record_every)
    if int(script_every) != script_every or script_every < 1:
        raise ValueError(f"script_every must be a positive integer, got {script_every}")
    script_every = int(script_every)
    ticks = round(duration_s / vehicle.dt_s)
    t0_ns = time.time_ns() if start_time_ns is None else int(start_time_ns)
    writer = SnapshotRecorder(recorder) if recorder is not None else None
    sim_t0_ns = round(vehicle.time_s * 1e9)
    # step in chunks between the points where something outside the vehicle happens
    if script is not None and writer is not None:
        chunk = math.gcd(script_every, record_every)
    elif script is not None:
        chunk = script_every
    else:
        chunk = record_every if writer is not None else max(ticks, 1)
    wall0 = time.perf_counter()
    done = 0
    while done < ticks:
        n = min(chunk, ticks - done)
        if script is not None and done % script_every == 0:
            script(vehicle.time_s, vehicle)
        if writer is not None and done % record_every == 0:
            snap = vehicle.state
            writer.write(snap, t0_ns + round(snap.time_s * 1e9) - sim_t0_ns)
        vehicle.step(n)
        done += n
        if stop_on_crash and vehicle.crashed is not None:
            break
    wall = time.perf_counter() - wall0
    return LockstepResult(
        ticks=done,
        sim_time_s=done * vehicle.dt_s,
        wall_time_s=wall,
        records=writer.records if writer is not None else 0,
        crashed=vehicle.crashed,
    )
