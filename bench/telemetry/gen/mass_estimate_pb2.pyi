import datetime

from google.protobuf import timestamp_pb2 as _timestamp_pb2
from bench.telemetry.gen import common_pb2 as _common_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class MassEstimate(_message.Message):
    __slots__ = ("timestamp", "mass_kg", "cog_body_m", "inertia_body_kg_m2", "payload_mass_kg", "payload_pos_body_m", "source", "samples", "confident", "valid", "note", "mass_sigma_kg", "cog_sigma_m")
    TIMESTAMP_FIELD_NUMBER: _ClassVar[int]
    MASS_KG_FIELD_NUMBER: _ClassVar[int]
    COG_BODY_M_FIELD_NUMBER: _ClassVar[int]
    INERTIA_BODY_KG_M2_FIELD_NUMBER: _ClassVar[int]
    PAYLOAD_MASS_KG_FIELD_NUMBER: _ClassVar[int]
    PAYLOAD_POS_BODY_M_FIELD_NUMBER: _ClassVar[int]
    SOURCE_FIELD_NUMBER: _ClassVar[int]
    SAMPLES_FIELD_NUMBER: _ClassVar[int]
    CONFIDENT_FIELD_NUMBER: _ClassVar[int]
    VALID_FIELD_NUMBER: _ClassVar[int]
    NOTE_FIELD_NUMBER: _ClassVar[int]
    MASS_SIGMA_KG_FIELD_NUMBER: _ClassVar[int]
    COG_SIGMA_M_FIELD_NUMBER: _ClassVar[int]
    timestamp: _timestamp_pb2.Timestamp
    mass_kg: float
    cog_body_m: _common_pb2.Vector3
    inertia_body_kg_m2: _containers.RepeatedScalarFieldContainer[float]
    payload_mass_kg: float
    payload_pos_body_m: _common_pb2.Vector3
    source: str
    samples: int
    confident: bool
    valid: bool
    note: str
    mass_sigma_kg: float
    cog_sigma_m: float
    def __init__(self, timestamp: _Optional[_Union[datetime.datetime, _timestamp_pb2.Timestamp, _Mapping]] = ..., mass_kg: _Optional[float] = ..., cog_body_m: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., inertia_body_kg_m2: _Optional[_Iterable[float]] = ..., payload_mass_kg: _Optional[float] = ..., payload_pos_body_m: _Optional[_Union[_common_pb2.Vector3, _Mapping]] = ..., source: _Optional[str] = ..., samples: _Optional[int] = ..., confident: _Optional[bool] = ..., valid: _Optional[bool] = ..., note: _Optional[str] = ..., mass_sigma_kg: _Optional[float] = ..., cog_sigma_m: _Optional[float] = ...) -> None: ...
