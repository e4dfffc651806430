"""The arms' telemetry messages (/arms/command, /arms/state, /arms/servos) to and from the device types."""

from __future__ import annotations

from bench.devices.arms.base import ArmsState, MoveResult
from bench.telemetry.messages import ArmState, ServoCommand, ServoEntry, ServoStatus


def command_message(result: MoveResult, t_ns: int) -> ServoCommand:
    """``/arms/command``: the clamped goals and the per-arm clamp flags."""
    msg = ServoCommand(goal_theta_rad=result.goal_rad, clamped=result.clamped)
    msg.timestamp.FromNanoseconds(t_ns)
    return msg


def state_message(state: ArmsState) -> ArmState:
    """``/arms/state``: goal and measured angles, moving and faulted flags."""
    msg = ArmState(
        theta_cmd_rad=state.theta_cmd_rad,
        theta_meas_rad=state.theta_meas_rad,
        moving=state.moving,
        faulted=state.faulted,
    )
    msg.timestamp.FromNanoseconds(state.t_ns)
    return msg


def servos_message(state: ArmsState) -> ServoStatus:
    """``/arms/servos``: one entry per servo with its readings and communication counters."""
    msg = ServoStatus()
    msg.timestamp.FromNanoseconds(state.t_ns)
    for s in state.servos:
        msg.servos.append(
            ServoEntry(
                id=s.servo_id,
                position_rad=s.theta_rad,
                velocity_rad_s=s.velocity_rad_s,
                current_a=s.current_a,
                hardware_error=s.hardware_error,
                temperature_c=s.temperature_c,
                input_voltage_v=s.input_voltage_v,
                comm_errors=s.comm.errors,
                comm_retries=s.comm.retries,
                torque_enabled=s.torque_enabled,
                silent=not s.responding,
            )
        )
    return msg
