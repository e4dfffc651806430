"""Shared fixtures: one fully populated message for every catalogue topic, and small recordings."""

from __future__ import annotations

from pathlib import Path

import pytest
from google.protobuf.message import Message

from bench.telemetry import messages as m
from bench.telemetry.recorder import Recorder
from bench.telemetry.topics import TOPICS

T0_NS = 1_700_000_000_000_000_000


def sample_message(topic: str, i: int = 0) -> Message:
    """A message for ``topic`` with every field set; ``i`` varies the values."""
    v3 = {"x": 0.1 + i, "y": -0.2, "z": -1.5}
    q = {"w": 0.999, "x": 0.01, "y": -0.02, "z": 0.03 * i}
    four = [1.0 + i, 2.0, 3.0, 4.0]
    msgs: dict[str, Message] = {
        "/vehicle/state": m.VehicleState(
            pos_ned_m=v3, vel_ned_m_s=v3, q_wxyz=q, rates_body_rad_s=v3, armed=True, landed=bool(i % 2)
        ),
        "/vehicle/pose": m.PoseInFrame(frame_id="world", pose={"position": v3, "orientation": q}),
        "/tf": m.FrameTransform(parent_frame_id="world", child_frame_id="body", translation=v3, rotation=q),
        "/vehicle/scene": m.SceneUpdate(
            entities=[
                m.SceneEntity(
                    frame_id="body",
                    id="vehicle",
                    cubes=[m.CubePrimitive(size={"x": 0.2, "y": 0.2, "z": 0.05 * i})],
                    cylinders=[m.CylinderPrimitive(size={"x": 0.1, "y": 0.1, "z": 0.01})],
                )
            ]
        ),
        "/vehicle/rotors": m.RotorState(
            command_n=four,
            thrust_n=four,
            rpm=[8000.0 + i] * 4,
            actuator_output=[0.5] * 4,
            pwm_us=[1500.0] * 4,
            thrust_measured=True,
        ),
        "/vehicle/controller": m.ControllerState(
            f_des_ned_n=v3, q_des_wxyz=q, torque_des_body_n_m=v3, collective_thrust_n=16.0 + i, pos_err_ned_m=v3
        ),
        "/vehicle/setpoint": m.PositionSetpoint(
            pos_ned_m=v3, yaw_rad=0.5, vel_ned_m_s=v3, type_mask=7, source="trial:hover"
        ),
        "/vehicle/mode": m.FlightMode(px4_main_mode=4, px4_sub_mode=3, name="AUTO.LOITER", armed=True, landed_state=2),
        "/vehicle/command": m.VehicleCommand(name="setpoint", args=[1.0 + i, 0.0, -2.0, 0.0], result="ok"),
        "/mavlink": m.MavlinkFrame(
            direction=m.MavlinkFrame.DIRECTION_RX,
            msg_id=0,
            msg_name="HEARTBEAT",
            sysid=1,
            compid=1,
            raw=bytes([0xFD, 9, 0, 0, i % 256, 1, 1]) + b"\x00" * 14,
        ),
        "/arms/state": m.ArmState(theta_cmd_rad=four, theta_meas_rad=four, moving=True, faulted=False),
        "/arms/servos": m.ServoStatus(
            servos=[
                m.ServoEntry(
                    id=k,
                    position_rad=0.1 * k,
                    velocity_rad_s=0.0,
                    current_a=0.2,
                    hardware_error=0,
                    temperature_c=35.0,
                    input_voltage_v=12.1,
                    comm_errors=i,
                    comm_retries=1,
                    torque_enabled=True,
                )
                for k in range(1, 5)
            ]
        ),
        "/arms/command": m.ServoCommand(goal_theta_rad=four, clamped=[False, True, False, False]),
        "/companion/estimate": m.MassEstimate(
            mass_kg=1.6 + i,
            cog_body_m=v3,
            inertia_body_kg_m2=[0.02] * 9,
            payload_mass_kg=0.3,
            payload_pos_body_m=v3,
            source="estimate",
        ),
        "/sim/truth": m.MassEstimate(
            mass_kg=1.6,
            cog_body_m=v3,
            inertia_body_kg_m2=[0.02] * 9,
            payload_mass_kg=0.3,
            payload_pos_body_m=v3,
            source="truth",
        ),
        "/sim/truth_state": m.VehicleState(
            pos_ned_m=v3, vel_ned_m_s=v3, q_wxyz=q, rates_body_rad_s=v3, armed=True, landed=bool(i % 2)
        ),
        "/companion/morphology": m.MorphologyDecision(
            theta_deg=[45.0, 135.0, -135.0, -45.0 + i],
            thrust_n=four,
            efficiency_n_per_w=0.07,
            controllability_rad_s2_per_n=17.1,
            efficiency_rel=0.99,
            power_w=210.0,
            method="exact",
            solve_time_s=0.003,
            equal_thrust_reachable=True,
        ),
        "/companion/params": m.VehicleCommand(name="set_param", args=[2.5 + i], text="MQ_MASS", result="ok"),
        "/stand/sample": m.StandSample(
            seq=i,
            throttle_us=1500.0,
            thrust_n=5.0 + i,
            torque_n_m=0.08,
            voltage_v=16.2,
            current_a=6.0,
            rpm=8000.0,
            motor_temp_c=40.0,
            electrical_power_w=97.2,
        ),
        "/stand/plateau": m.StandPlateau(
            throttle_us=1500.0,
            thrust_n_mean=5.0,
            thrust_n_std=0.02,
            electrical_power_w_mean=97.0,
            electrical_power_w_std=0.5,
            voltage_v_mean=16.2,
            voltage_v_std=0.01,
            current_a_mean=6.0,
            current_a_std=0.05,
            rpm_mean=8000.0,
            rpm_std=10.0,
            n_samples=270,
            step_index=i,
            repeat_index=1,
            direction=m.StandPlateau.DIRECTION_DOWN,
        ),
        "/stand/command": m.StandCommand(throttle_us=1500.0 + i, reason="step"),
        "/log": m.Log(level=m.Log.INFO, message=f"event {i}", name="tests"),
    }
    msg = msgs[topic]
    stamped = msg.entities[0] if isinstance(msg, m.SceneUpdate) else msg
    stamped.timestamp.FromNanoseconds(T0_NS + i)
    return msg


def write_every_topic(path: Path, n: int = 3, **recorder_kwargs: object) -> list[tuple[str, int, Message]]:
    """Record ``n`` messages on every catalogue topic, 1 ms apart; return what was written."""
    written = []
    with Recorder(path, **recorder_kwargs) as rec:  # type: ignore[arg-type]
        for i in range(n):
            for k, topic in enumerate(TOPICS):
                t = T0_NS + i * 1_000_000 + k
                msg = sample_message(topic, i)
                rec.write(topic, msg, log_time_ns=t)
                written.append((topic, t, msg))
    return written


@pytest.fixture
def every_topic(tmp_path: Path) -> tuple[Path, list[tuple[str, int, Message]]]:
    """A complete recording with 3 messages on every topic."""
    path = tmp_path / "every.mcap"
    return path, write_every_topic(path)
