"""The .proto contract, the generated modules and docs/topics.md agree and follow the rules."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from google.protobuf.descriptor import Descriptor, FieldDescriptor

from bench.telemetry import build_protos, topics_doc
from bench.telemetry.topics import FAMILIES, TOPICS

OUR_TYPES = sorted(
    {
        t.message_type
        for t in (*TOPICS.values(), *FAMILIES.values())
        if t.message_type.DESCRIPTOR.full_name.startswith("bench.")
    },
    key=lambda c: c.DESCRIPTOR.full_name,
)

#: a float field's name must end in a unit (or be dimensionless and listed below)
UNIT = re.compile(
    r"_(n|n_m|rad|rad_s|deg|m|m_s|kg|kg_m2|a|v|w|c|s|us|n_per_w|rad_s2_per_n)(_mean|_std)?$|^rpm(_mean|_std)?$"
)
#: (VehicleCommand.args carries each command's own arguments; their units are listed per command in
#: vehicle_command.proto)
#: (Px4Message.fields: a map whose values are in each PX4 field's own unit, listed in docs/ulog.md)
DIMENSIONLESS = {"efficiency_rel", "actuator_output", "x", "y", "z", "w", "args", "value"}


def _float_fields(desc: Descriptor) -> list[FieldDescriptor]:
    out = []
    for field in desc.fields:
        if field.type in (FieldDescriptor.TYPE_DOUBLE, FieldDescriptor.TYPE_FLOAT):
            out.append(field)
        elif field.message_type is not None and field.message_type.full_name.startswith("bench."):
            out += _float_fields(field.message_type)
    return out


@pytest.mark.parametrize("cls", OUR_TYPES, ids=lambda c: c.DESCRIPTOR.name)
def test_every_message_starts_with_a_timestamp(cls: type) -> None:
    field = cls.DESCRIPTOR.fields_by_number[1]
    assert field.name == "timestamp"
    assert field.message_type.full_name == "google.protobuf.Timestamp"
    assert cls.DESCRIPTOR.file.package == "bench"


@pytest.mark.parametrize("cls", OUR_TYPES, ids=lambda c: c.DESCRIPTOR.name)
def test_float_fields_carry_units(cls: type) -> None:
    unitless = [
        f.full_name for f in _float_fields(cls.DESCRIPTOR) if not UNIT.search(f.name) and f.name not in DIMENSIONLESS
    ]
    assert unitless == []


def test_descriptor_file_names_are_unique_paths() -> None:
    for cls in OUR_TYPES:
        assert cls.DESCRIPTOR.file.name.startswith("bench/telemetry/proto/")


def test_one_message_type_per_topic_and_the_catalogue_is_well_formed() -> None:
    for name, topic in TOPICS.items():
        assert name.startswith("/")
        assert topic.rate_hz >= 0 and topic.producer and topic.description
    assert TOPICS["/companion/estimate"].message_type is TOPICS["/sim/truth"].message_type


def test_generated_modules_are_current(tmp_path: Path) -> None:
    pytest.importorskip("grpc_tools")
    fresh = build_protos.build(tmp_path)
    assert fresh, "protoc produced nothing"
    for path in fresh:
        committed = build_protos.GEN_DIR / path.name
        assert committed.exists(), f"{path.name} missing: run `make protos`"
        assert committed.read_text() == path.read_text(), f"{path.name} is stale: run `make protos`"
    assert {p.name for p in fresh} == {p.name for p in build_protos.GEN_DIR.glob("*_pb2.py*")}


def test_generated_imports_are_package_relative() -> None:
    for path in build_protos.GEN_DIR.glob("*_pb2.py"):
        text = path.read_text()
        assert "from bench.telemetry.proto" not in text
        assert not re.search(r"^import \w+_pb2", text, re.M)


def test_topics_md_is_current() -> None:
    checkout = Path(__file__).resolve().parents[2]
    page = (checkout / topics_doc.TOPICS_MD).read_text()
    assert page == topics_doc.render(), "run `python -m bench.telemetry.topics_doc`"
    for name in TOPICS:
        assert f"`{name}`" in topics_doc.render()


def test_topics_md_writer_takes_its_path_and_refuses_a_missing_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "topics.md"
    topics_doc.main(["--out", str(out)])
    assert out.read_text() == topics_doc.render()
    monkeypatch.chdir(tmp_path)  # not a checkout: no docs/ here, and nothing is written
    with pytest.raises(SystemExit) as exit_:
        topics_doc.main([])
    assert exit_.value.code == 2
    assert "docs/ is not there (run from the checkout's root" in capsys.readouterr().err
    assert not (tmp_path / "docs").exists()
