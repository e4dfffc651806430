import datetime

from google.protobuf import timestamp_pb2 as _timestamp_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class MorphologyDecision(_message.Message):
    __slots__ = ("timestamp", "theta_deg", "thrust_n", "efficiency_n_per_w", "controllability_rad_s2_per_n", "power_w", "method", "solve_time_s", "equal_thrust_reachable", "efficiency_rel", "move", "reason", "theta_measured_deg", "saving_w")
    TIMESTAMP_FIELD_NUMBER: _ClassVar[int]
    THETA_DEG_FIELD_NUMBER: _ClassVar[int]
    THRUST_N_FIELD_NUMBER: _ClassVar[int]
    EFFICIENCY_N_PER_W_FIELD_NUMBER: _ClassVar[int]
    CONTROLLABILITY_RAD_S2_PER_N_FIELD_NUMBER: _ClassVar[int]
    POWER_W_FIELD_NUMBER: _ClassVar[int]
    METHOD_FIELD_NUMBER: _ClassVar[int]
    SOLVE_TIME_S_FIELD_NUMBER: _ClassVar[int]
    EQUAL_THRUST_REACHABLE_FIELD_NUMBER: _ClassVar[int]
    EFFICIENCY_REL_FIELD_NUMBER: _ClassVar[int]
    MOVE_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    THETA_MEASURED_DEG_FIELD_NUMBER: _ClassVar[int]
    SAVING_W_FIELD_NUMBER: _ClassVar[int]
    timestamp: _timestamp_pb2.Timestamp
    theta_deg: _containers.RepeatedScalarFieldContainer[float]
    thrust_n: _containers.RepeatedScalarFieldContainer[float]
    efficiency_n_per_w: float
    controllability_rad_s2_per_n: float
    power_w: float
    method: str
    solve_time_s: float
    equal_thrust_reachable: bool
    efficiency_rel: float
    move: bool
    reason: str
    theta_measured_deg: _containers.RepeatedScalarFieldContainer[float]
    saving_w: float
    def __init__(self, timestamp: _Optional[_Union[datetime.datetime, _timestamp_pb2.Timestamp, _Mapping]] = ..., theta_deg: _Optional[_Iterable[float]] = ..., thrust_n: _Optional[_Iterable[float]] = ..., efficiency_n_per_w: _Optional[float] = ..., controllability_rad_s2_per_n: _Optional[float] = ..., power_w: _Optional[float] = ..., method: _Optional[str] = ..., solve_time_s: _Optional[float] = ..., equal_thrust_reachable: _Optional[bool] = ..., efficiency_rel: _Optional[float] = ..., move: _Optional[bool] = ..., reason: _Optional[str] = ..., theta_measured_deg: _Optional[_Iterable[float]] = ..., saving_w: _Optional[float] = ...) -> None: ...
