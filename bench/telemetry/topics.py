"""The topic catalogue: every topic the bench records, its message type, rate and producer.

The recorder refuses topics that are not here, and messages of the wrong type. A nominal
rate of 0 means the topic is event-driven (written when something happens).
Topics under :data:`PX4_PREFIX` form one family (:data:`FAMILIES`): ``bench import`` keeps each
uORB topic of a PX4 ULog that has no bench counterpart as ``/px4/<topic>`` (``/px4/<topic>/<i>``
for instance i > 0), all carrying ``bench.Px4Message``. :func:`catalogue_entry` looks a topic up in
both. ``docs/topics.md`` is generated from this table (``python -m bench.telemetry.topics_doc``).
"""

from __future__ import annotations

from typing import NamedTuple

from google.protobuf.message import Message

from bench.telemetry import messages as m


class Topic(NamedTuple):
    """One catalogue entry."""

    #: protobuf message class carried on the topic
    message_type: type[Message]
    #: nominal publication rate, Hz (0 = event-driven)
    rate_hz: float
    #: who writes it
    producer: str
    description: str


TOPICS: dict[str, Topic] = {
    "/vehicle/state": Topic(
        m.VehicleState,
        100.0,
        "vehicle link (devices/vehicle) or sim",
        "Position, velocity (NED), attitude, body rates, armed and landed flags.",
    ),
    "/vehicle/pose": Topic(
        m.PoseInFrame,
        50.0,
        "vehicle link or sim",
        "Vehicle pose in frame `world` (NED) for Foxglove / Rerun 3-D views.",
    ),
    "/tf": Topic(
        m.FrameTransform,
        50.0,
        "vehicle link or sim",
        "Transforms world -> body and body -> arm_i (arm angles).",
    ),
    "/vehicle/scene": Topic(
        m.SceneUpdate,
        10.0,
        "vehicle link or sim",
        "3-D vehicle model in frame `body`: body box, four arms, four rotor discs.",
    ),
    "/vehicle/rotors": Topic(
        m.RotorState,
        250.0,
        "vehicle link or sim",
        "Per-rotor thrust command and estimate, rpm, actuator output and PWM, per control tick.",
    ),
    "/vehicle/controller": Topic(
        m.ControllerState,
        250.0,
        "sim (flight controller)",
        "Controller internals: desired force, attitude and torque, collective thrust, position error.",
    ),
    "/vehicle/setpoint": Topic(
        m.PositionSetpoint,
        20.0,
        "trials (offboard) or sim",
        "Position / velocity / yaw setpoint sent to the autopilot.",
    ),
    "/vehicle/mode": Topic(
        m.FlightMode,
        1.0,
        "vehicle link or sim",
        "PX4 main and sub mode, armed, landed state; on change and about 1 Hz.",
    ),
    "/vehicle/command": Topic(
        m.VehicleCommand,
        0.0,
        "vehicle link (devices/vehicle)",
        "Each command the vehicle link sent (arm, takeoff, setpoint, land, gripper, set_param, kill ...), "
        "its arguments and its outcome; replays compare against it.",
    ),
    "/mavlink": Topic(
        m.MavlinkFrame,
        0.0,
        "vehicle link",
        "Every MAVLink frame received or sent, raw bytes plus id, name, sysid, compid.",
    ),
    "/arms/state": Topic(
        m.ArmState,
        50.0,
        "arms device (devices/arms)",
        "Commanded and measured arm angles, moving and faulted flags.",
    ),
    "/arms/servos": Topic(
        m.ServoStatus,
        20.0,
        "arms device",
        "Per-servo position, velocity, current, temperature, voltage, error bits, comm counters.",
    ),
    "/arms/command": Topic(
        m.ServoCommand,
        0.0,
        "companion or trials",
        "Arm angle goals sent to the servos, with per-arm clamp flags.",
    ),
    "/companion/estimate": Topic(
        m.MassEstimate,
        10.0,
        "companion",
        "Estimated mass, CoG and inertia of vehicle + payload (source `estimate`).",
    ),
    "/sim/truth": Topic(
        m.MassEstimate,
        10.0,
        "sim",
        "True mass properties in the simulator (source `truth`), to score the estimate.",
    ),
    "/sim/truth_state": Topic(
        m.VehicleState,
        100.0,
        "sim",
        "The simulator's true position, velocity, attitude and rates (the estimate is /vehicle/state).",
    ),
    "/companion/morphology": Topic(
        m.MorphologyDecision,
        0.0,
        "companion",
        "Chosen arm angles and thrusts, efficiency, controllability, power, solver and time.",
    ),
    "/companion/params": Topic(
        m.VehicleCommand,
        0.0,
        "companion",
        "Each parameter the companion set on the flight controller (result `sent`) and its echo "
        "(`ok`, or `failed: ...`): name in `text`, value in `args`.",
    ),
    "/stand/sample": Topic(
        m.StandSample,
        135.0,
        "stand device (devices/stand)",
        "Raw stand reading: throttle, thrust, torque, voltage, current, rpm, temperature, power.",
    ),
    "/stand/plateau": Topic(
        m.StandPlateau,
        0.0,
        "calibration (trials)",
        "Mean and spread of one settled throttle step of a sweep.",
    ),
    "/stand/command": Topic(
        m.StandCommand,
        0.0,
        "calibration (trials)",
        "Throttle command sent to the stand, with the reason.",
    ),
    "/log": Topic(
        m.Log,
        0.0,
        "everyone",
        "Events and text (foxglove.Log: level, message, name of the part that wrote it).",
    ),
}

#: the prefix of the PX4 family: ``/px4/<uorb_topic>`` (``/px4/<uorb_topic>/<multi_id>`` for id > 0)
PX4_PREFIX = "/px4/"

#: topic families: every topic that starts with the key carries the entry's message type
FAMILIES: dict[str, Topic] = {
    PX4_PREFIX: Topic(
        m.Px4Message,
        0.0,
        "bench import (a PX4 ULog)",
        "A uORB topic of a PX4 log that the bench has no topic for, under its PX4 name: every field "
        "as pyulog flattens it, in PX4's units (docs/ulog.md).",
    ),
}


def catalogue_entry(topic: str) -> Topic | None:
    """The catalogue entry of ``topic``: its own, or its family's (None if neither)."""
    entry = TOPICS.get(topic)
    if entry is not None:
        return entry
    for prefix, family in FAMILIES.items():
        if topic.startswith(prefix) and len(topic) > len(prefix):
            return family
    return None
