"""The companion's decision object inside the lockstep simulation: no MAVLink, no Dynamixel.

:class:`LockstepCompanion` reads what the real links would carry from the simulated vehicle's
snapshot (its *estimates* and the normalised motor outputs, never the truth), converts the outputs
to thrust with ``CA_ROTORn_CT`` exactly as the shell does, and applies the decisions directly
(:meth:`SimVehicle.command_arms`, :meth:`SimVehicle.set_param`). Poll it from a lockstep script
every tick; it samples at :attr:`rate_hz` of sim time.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from bench.companion.decision import Companion, Step
from bench.companion.messages import LOG_TOPIC, log_message, step_messages
from bench.companion.samples import ArmsSample
from bench.devices.vehicle.flight_sample import FlightSample, thrust_from_outputs
from bench.telemetry.recorder import Recorder

if TYPE_CHECKING:
    from bench.sim.vehicle.snapshot import VehicleSnapshot
    from bench.sim.vehicle.vehicle import SimVehicle


def flight_sample(state: VehicleSnapshot, ct_n: tuple[float, ...]) -> FlightSample:
    """What MAVLink would carry of ``state``: estimates and outputs only."""
    roll, pitch, _yaw = state.euler_rad
    return FlightSample(
        time_s=state.time_s,
        rotor_thrust_n=thrust_from_outputs(state.actuator_output, ct_n),
        roll_rad=roll,
        pitch_rad=pitch,
        rates_body_rad_s=state.rates_body_rad_s,
        vel_ned_m_s=state.vel_ned_m_s,
        airborne=state.armed and state.in_air,
        armed=state.armed,
    )


class LockstepCompanion:
    """Runs a :class:`Companion` against a :class:`SimVehicle` stepped in lockstep.

    With a ``recorder`` its estimates, decisions and parameter pushes are recorded as the shell
    records them, at log time ``t0_ns`` + sim time (``run_lockstep``'s ``start_time_ns``).
    """

    def __init__(
        self,
        companion: Companion,
        rate_hz: float = 50.0,
        on_step: Callable[[Step], None] | None = None,
        *,
        recorder: Recorder | None = None,
        t0_ns: int = 0,
    ) -> None:
        self.companion = companion
        self.rate_hz = rate_hz
        self.on_step = on_step
        self.recorder = recorder
        self.t0_ns = t0_ns
        self._next_s = 0.0

    def poll(self, vehicle: SimVehicle) -> Step | None:
        t = vehicle.time_s
        if t + 1e-9 < self._next_s:
            return None
        self._next_s = t + 1.0 / self.rate_hz
        state = vehicle.state
        ct = tuple(float(vehicle.params[f"CA_ROTOR{n}_CT"]) for n in range(4))
        c = self.companion
        c.on_flight(flight_sample(state, ct))
        if c.mode != "fixed":
            goal = state.theta_goal_rad
            moving = any(abs(a - b) > 1e-4 for a, b in zip(goal, state.theta_meas_rad, strict=True))
            th = state.theta_meas_rad
            c.on_arms(ArmsSample(t, (th[0], th[1], th[2], th[3]), moving))
        step = c.step(t)
        if step.move_rad is not None:
            vehicle.command_arms(step.move_rad)
        if step.hold:
            vehicle.command_arms(state.theta_meas_rad)
        if step.push:
            listed = {k: v for k, v in step.push.items() if k in vehicle.params}  # as the link: no unlisted name
            for name, value in listed.items():
                vehicle.set_param(name, value)
            c.confirmed(listed)
        if self.recorder is not None:
            self._record(step, self.t0_ns + round(t * 1e9))
        if self.on_step is not None:
            self.on_step(step)
        return step

    def _record(self, step: Step, t_ns: int) -> None:
        rec = self.recorder
        assert rec is not None
        for topic, msg in step_messages(step, t_ns, "ok"):  # applied at once: no echo to wait for
            rec.write(topic, msg, t_ns)
        for text in step.log:
            rec.write(LOG_TOPIC, log_message(text, t_ns), t_ns)
