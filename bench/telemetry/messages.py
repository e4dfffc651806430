"""Every message type of the telemetry contract, importable from one place.

The bench's own types are generated from ``bench/telemetry/proto/*.proto`` (``make protos``);
the Foxglove well-known types come from ``foxglove-schemas-protobuf``. Each message carries
``google.protobuf.Timestamp timestamp = 1``: when the measurement was taken (set it with
``msg.timestamp.FromNanoseconds(t_ns)``; ``foxglove.SceneUpdate`` has it per entity); the
recorder's log time is when it was written. ``SceneEntity`` and the primitives build the
``/vehicle/scene`` model.
"""

from __future__ import annotations

from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
from foxglove_schemas_protobuf.CylinderPrimitive_pb2 import CylinderPrimitive
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

from bench.telemetry.gen.arm_state_pb2 import ArmState
from bench.telemetry.gen.common_pb2 import Quaternion, Vector3
from bench.telemetry.gen.controller_state_pb2 import ControllerState
from bench.telemetry.gen.flight_mode_pb2 import FlightMode
from bench.telemetry.gen.mass_estimate_pb2 import MassEstimate
from bench.telemetry.gen.mavlink_frame_pb2 import MavlinkFrame
from bench.telemetry.gen.morphology_decision_pb2 import MorphologyDecision
from bench.telemetry.gen.position_setpoint_pb2 import PositionSetpoint
from bench.telemetry.gen.px4_message_pb2 import Px4Message
from bench.telemetry.gen.rotor_state_pb2 import RotorState
from bench.telemetry.gen.servo_command_pb2 import ServoCommand
from bench.telemetry.gen.servo_status_pb2 import ServoEntry, ServoStatus
from bench.telemetry.gen.stand_command_pb2 import StandCommand
from bench.telemetry.gen.stand_plateau_pb2 import StandPlateau
from bench.telemetry.gen.stand_sample_pb2 import StandSample
from bench.telemetry.gen.vehicle_command_pb2 import VehicleCommand
from bench.telemetry.gen.vehicle_state_pb2 import VehicleState

__all__ = [
    "ArmState",
    "ControllerState",
    "CubePrimitive",
    "CylinderPrimitive",
    "FlightMode",
    "FrameTransform",
    "Log",
    "MassEstimate",
    "MavlinkFrame",
    "MorphologyDecision",
    "PoseInFrame",
    "PositionSetpoint",
    "Px4Message",
    "Quaternion",
    "RotorState",
    "SceneEntity",
    "SceneUpdate",
    "ServoCommand",
    "ServoEntry",
    "ServoStatus",
    "StandCommand",
    "StandPlateau",
    "StandSample",
    "Vector3",
    "VehicleCommand",
    "VehicleState",
]
