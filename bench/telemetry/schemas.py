"""Protobuf schemas as MCAP stores them: a FileDescriptorSet per message type.

The writer embeds :func:`schema_data` of each type it records; the reader turns a stored
schema back into a message class with :func:`message_class`: our generated class when the
stored schema is byte-identical to the current contract (so ``isinstance`` works), otherwise a
class built from the stored schema alone (a recording made with an older contract still decodes).
"""

from __future__ import annotations

from functools import cache

from google.protobuf.descriptor_pb2 import FileDescriptorSet
from google.protobuf.descriptor_pool import DescriptorPool
from google.protobuf.message import Message
from google.protobuf.message_factory import GetMessageClass
from mcap.records import Schema
from mcap_protobuf.schema import build_file_descriptor_set

from bench.telemetry.topics import FAMILIES, TOPICS

#: encoding strings of a protobuf channel and its schema (MCAP well-known values)
ENCODING = "protobuf"

_KNOWN: dict[str, type[Message]] = {
    t.message_type.DESCRIPTOR.full_name: t.message_type for t in (*TOPICS.values(), *FAMILIES.values())
}


#: message class -> its schema_data (classes, not names: a class built from an old schema shares the name)
_SCHEMA_DATA: dict[type[Message], bytes] = {}


def schema_data(message_type: type[Message]) -> bytes:
    """The serialized FileDescriptorSet of ``message_type`` and all its dependencies (computed once)."""
    data = _SCHEMA_DATA.get(message_type)
    if data is None:
        data = _SCHEMA_DATA[message_type] = build_file_descriptor_set(message_type).SerializeToString()
    return data


def message_class(schema: Schema) -> type[Message]:
    """The class that decodes messages of a stored protobuf ``schema``.

    Raises ``ValueError`` when the schema is not protobuf or does not define its type.
    """
    if schema.encoding != ENCODING:
        raise ValueError(f"schema {schema.name!r} has encoding {schema.encoding!r}, not protobuf")
    known = _KNOWN.get(schema.name)
    if known is not None and schema_data(known) == schema.data:
        return known
    return _class_from_schema(schema.name, schema.data)


@cache
def _class_from_schema(name: str, data: bytes) -> type[Message]:
    try:
        files = {f.name: f for f in FileDescriptorSet.FromString(data).file}
        pool = DescriptorPool()
        while files:  # add each file after the files it imports
            ready = [f for f in files.values() if not any(d in files for d in f.dependency)]
            if not ready:
                raise ValueError("circular or duplicate imports")
            for f in ready:
                pool.Add(f)
                del files[f.name]
        return GetMessageClass(pool.FindMessageTypeByName(name))
    except Exception as exc:  # malformed descriptor bytes, missing type or dependency
        why = " ".join(str(exc).split())  # protobuf's messages span lines; errors here are one line
        raise ValueError(f"schema {name!r} cannot be loaded: {why}") from exc
