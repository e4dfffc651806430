"""Render ``docs/topics.md`` from the topic catalogue and the message descriptors.

``python -m bench.telemetry.topics_doc`` rewrites the page, run from the checkout's root (``--out FILE``
writes it elsewhere); a test checks it is current. The page is documentation, not package data.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from google.protobuf.descriptor import Descriptor, FieldDescriptor

from bench.telemetry.messages import Quaternion, Vector3
from bench.telemetry.topics import FAMILIES, TOPICS

if TYPE_CHECKING:  # the C (upb) descriptors protobuf hands out at run time, as types-protobuf names them
    from google._upb import _message as upb

#: where the page lives in a checkout, from its root
TOPICS_MD = Path("docs") / "topics.md"

_HEADER = """# Topics

The telemetry contract: every topic the bench records to MCAP, generated from
`bench/telemetry/topics.py` and the `.proto` files in `bench/telemetry/proto/` by
`python -m bench.telemetry.topics_doc` (a test fails when this page is stale).
Messages are protobuf with their schema embedded; `bench.*` types are ours, `foxglove.*` the
Foxglove well-known types. A rate of 0 means event-driven. Names carry units and frames
(`thrust_n`, `pos_ned_m`); per-rotor and per-arm arrays hold 4 entries, index i = rotor/arm i+1.
Every message's `timestamp` is when the measurement was taken; the MCAP log time is when it was
recorded. Arm angles are the paper's theta_i of eq (1): every arm turns the same way about +z over
its 0..90 deg travel, 45 deg on all four is the X configuration.
"""


def _type_name(field: FieldDescriptor | upb.FieldDescriptor) -> str:
    if field.message_type is not None:
        name = field.message_type.full_name
    elif field.enum_type is not None:
        name = field.enum_type.full_name
    else:
        name = {
            FieldDescriptor.TYPE_DOUBLE: "double",
            FieldDescriptor.TYPE_FLOAT: "float",
            FieldDescriptor.TYPE_INT64: "int64",
            FieldDescriptor.TYPE_UINT64: "uint64",
            FieldDescriptor.TYPE_INT32: "int32",
            FieldDescriptor.TYPE_UINT32: "uint32",
            FieldDescriptor.TYPE_FIXED64: "fixed64",
            FieldDescriptor.TYPE_FIXED32: "fixed32",
            FieldDescriptor.TYPE_BOOL: "bool",
            FieldDescriptor.TYPE_STRING: "string",
            FieldDescriptor.TYPE_BYTES: "bytes",
        }[field.type]
    return f"repeated {name}" if field.is_repeated else name


def _fields_table(desc: Descriptor | upb.Descriptor) -> list[str]:
    rows = [f"| {f.number} | `{f.name}` | {_type_name(f)} |" for f in desc.fields]
    return ["| # | field | type |", "|---|---|---|", *rows]


def render() -> str:
    """The whole markdown page."""
    out = [
        _HEADER,
        "## Catalogue",
        "",
        "| topic | message | rate (Hz) | producer | description |",
        "|---|---|---|---|---|",
    ]
    for name, topic in TOPICS.items():
        rate = f"{topic.rate_hz:g}" if topic.rate_hz else "event"
        out.append(
            f"| `{name}` | `{topic.message_type.DESCRIPTOR.full_name}` | {rate} | "
            f"{topic.producer} | {topic.description} |"
        )
    for prefix, topic in FAMILIES.items():
        out.append(
            f"| `{prefix}<topic>` | `{topic.message_type.DESCRIPTOR.full_name}` | as logged | "
            f"{topic.producer} | {topic.description} |"
        )
    out += ["", "## Messages", ""]
    seen: set[str] = set()
    for topic in (*TOPICS.values(), *FAMILIES.values()):
        desc = topic.message_type.DESCRIPTOR
        if desc.full_name in seen or desc.full_name.startswith("foxglove."):
            continue
        seen.add(desc.full_name)
        out += [f"### `{desc.full_name}`", "", f"Source: `{desc.file.name}`", "", *_fields_table(desc), ""]
        for nested in desc.nested_types:
            out += [f"`{nested.full_name}`:", "", *_fields_table(nested), ""]
    out += ["### Shared types", ""]
    for desc in (Vector3.DESCRIPTOR, Quaternion.DESCRIPTOR):
        out += [f"`{desc.full_name}`:", "", *_fields_table(desc), ""]
    out += [
        "Foxglove types (`foxglove.PoseInFrame`, `foxglove.FrameTransform`, "
        "`foxglove.SceneUpdate`, `foxglove.Log`) are documented at "
        "<https://docs.foxglove.dev/docs/visualization/message-schemas>.",
        "",
    ]
    return "\n".join(out)


def main(argv: Sequence[str] | None = None) -> None:
    """Rewrite docs/topics.md (or ``--out FILE``); exit status 2 if its folder is not there."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=TOPICS_MD, help="the page to write [default: %(default)s]")
    args = parser.parse_args(argv)
    if not args.out.parent.is_dir():
        where = "run from the checkout's root, or give --out FILE" if args.out == TOPICS_MD else "no such folder"
        parser.error(f"cannot write {args.out}: {args.out.parent}/ is not there ({where})")
    args.out.write_text(render())
    print(args.out)


if __name__ == "__main__":
    main()
