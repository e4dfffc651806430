"""The reader: summaries, footer-less files, and damaged bytes only ever raise RecordingError."""

from __future__ import annotations

import random
from pathlib import Path

import pytest
from google.protobuf.message import Message
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.writer import IndexType, Writer

from bench.errors import CorruptRecording, RecordingError, TruncatedRecording
from bench.telemetry import messages as m
from bench.telemetry.reader import open_recording
from bench.telemetry.recorder import Recorder
from bench.telemetry.schemas import ENCODING, schema_data

from .conftest import T0_NS, sample_message, write_every_topic

Written = list[tuple[str, int, Message]]


@pytest.fixture(scope="module")
def chunked(tmp_path_factory: pytest.TempPathFactory) -> tuple[bytes, Written]:
    """A small recording with several chunks, metadata and an attachment, as bytes."""
    path = tmp_path_factory.mktemp("reader") / "chunked.mcap"
    written = []
    with Recorder(path, {"bench": {"k": "v"}}, {"a.txt": ("text/plain", b"hello")}) as rec:
        for i in range(60):
            for topic in ("/vehicle/rotors", "/arms/state", "/log"):
                t = T0_NS + i * 10_000_000
                msg = sample_message(topic, i)
                rec.write(topic, msg, log_time_ns=t)
                written.append((topic, t, msg))
            if i % 15 == 14:
                rec.flush()
    return path.read_bytes(), written


def _read_all(path: Path) -> list[tuple[str, int, Message]]:
    rec = open_recording(path)
    rec.summary()
    _ = rec.metadata, rec.attachments, rec.topics()
    return list(rec.messages())


def test_summary_counts_rates_and_times(every_topic: tuple[Path, Written]) -> None:
    path, written = every_topic
    summary = open_recording(path).summary()
    assert summary.message_count == len(written)
    assert summary.start_ns == written[0][1] and summary.end_ns == written[-1][1]
    assert summary.duration_s == pytest.approx((written[-1][1] - written[0][1]) * 1e-9)
    rotors = summary.topics["/vehicle/rotors"]
    assert (rotors.count, rotors.message_type) == (3, "bench.RotorState")
    times = [t for topic, t, _ in written if topic == "/vehicle/rotors"]
    assert (rotors.first_ns, rotors.last_ns) == (times[0], times[-1])
    assert rotors.rate_hz == pytest.approx(1000.0)  # 1 ms apart


def test_topic_filter(every_topic: tuple[Path, Written]) -> None:
    path, _ = every_topic
    got = {t for t, _, _ in open_recording(path).messages(["/tf", "/log"])}
    assert got == {"/tf", "/log"}


def test_footer_less_file_is_read_by_scanning(tmp_path: Path, chunked: tuple[bytes, Written]) -> None:
    data, written = chunked
    path = tmp_path / "cut.mcap"
    path.write_bytes(data[: len(data) * 2 // 3])
    rec = open_recording(path)
    assert rec.truncated
    got = list(rec.messages())
    assert 0 < len(got) < len(written)
    assert [(t, ts) for t, ts, _ in got] == [(t, ts) for t, ts, _ in written[: len(got)]]
    assert all(a[2] == b[2] for a, b in zip(got, written[: len(got)], strict=True))
    assert rec.summary().message_count == len(got)
    assert rec.metadata == {"bench": {"k": "v"}}
    assert rec.attachments == {"a.txt": ("text/plain", b"hello")}


@pytest.mark.parametrize(
    ("content", "error"),
    [
        (b"", "is empty"),
        (b"hello, not an mcap file at all", "not an MCAP recording"),
        (b"\x89MCAP0\r\n", "ends early"),
    ],
)
def test_not_mcap_empty_or_header_only(tmp_path: Path, content: bytes, error: str) -> None:
    path = tmp_path / "bad.mcap"
    path.write_bytes(content)
    with pytest.raises(RecordingError, match=error) as info:
        open_recording(path)
    assert "\n" not in str(info.value)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="No such file"):
        open_recording(tmp_path / "nope.mcap")


def test_damaged_chunk_in_an_indexed_file_is_corrupt(tmp_path: Path, chunked: tuple[bytes, Written]) -> None:
    data, _ = chunked
    bad = bytearray(data)
    middle = len(bad) // 2
    bad[middle : middle + 64] = bytes(64)  # inside a chunk, the footer and summary intact
    path = tmp_path / "bad.mcap"
    path.write_bytes(bytes(bad))
    rec = open_recording(path)
    assert not rec.truncated
    with pytest.raises(CorruptRecording, match="recover"):
        list(rec.messages())


def test_a_damaged_summary_falls_back_to_scanning(tmp_path: Path, chunked: tuple[bytes, Written]) -> None:
    data, written = chunked
    bad = bytearray(data)
    bad[-60] ^= 0x01  # inside the summary section: its CRC no longer matches
    path = tmp_path / "badsummary.mcap"
    path.write_bytes(bytes(bad))
    rec = open_recording(path)
    assert rec.truncated
    assert [x[:2] for x in rec.messages()] == [x[:2] for x in written]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.integers(min_value=0, max_value=10**9))
def test_truncation_anywhere_gives_a_prefix_or_a_recording_error(
    tmp_path: Path, chunked: tuple[bytes, Written], cut: int
) -> None:
    data, written = chunked
    cut %= len(data) + 1
    path = tmp_path / "cut.mcap"
    path.write_bytes(data[:cut])
    try:
        got = _read_all(path)
    except RecordingError as exc:
        assert "\n" not in str(exc)
        return
    assert [(t, ts) for t, ts, _ in got] == [(t, ts) for t, ts, _ in written[: len(got)]]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    seed=st.integers(min_value=0, max_value=2**32 - 1),
    n_flips=st.integers(min_value=1, max_value=40),
    cut=st.none() | st.floats(min_value=0.0, max_value=1.0),
)
def test_random_damage_only_raises_recording_errors(
    tmp_path: Path, chunked: tuple[bytes, Written], seed: int, n_flips: int, cut: float | None
) -> None:
    """Bits flipped anywhere, then the file kept whole (cut None) or cut."""
    data, _ = chunked
    rng = random.Random(seed)
    bad = bytearray(data)
    for _ in range(n_flips):
        bad[rng.randrange(len(bad))] ^= 1 << rng.randrange(8)
    path = tmp_path / "flipped.mcap"
    path.write_bytes(bytes(bad) if cut is None else bytes(bad[: int(len(bad) * cut)]))
    try:
        _read_all(path)
    except RecordingError as exc:
        assert "\n" not in str(exc)
        assert isinstance(exc, (TruncatedRecording, CorruptRecording)) or type(exc) is RecordingError


def test_an_older_contract_still_decodes_with_the_embedded_schema(tmp_path: Path) -> None:
    """A schema that differs from today's contract decodes through a class built from it."""
    from mcap.writer import Writer

    from bench.telemetry.schemas import schema_data

    old = bytearray(schema_data(m.StandCommand))
    old_data = bytes(old).replace(b"reason", b"motive")  # a renamed field: same wire format
    path = tmp_path / "old.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("bench.StandCommand", "protobuf", old_data)
        cid = w.register_channel("/stand/command", "protobuf", sid)
        w.add_message(cid, T0_NS, m.StandCommand(throttle_us=1200.0, reason="step").SerializeToString(), T0_NS)
        w.finish()
    [(_, _, msg)] = list(open_recording(path).messages())
    assert type(msg) is not m.StandCommand
    assert (msg.throttle_us, msg.motive) == (1200.0, "step")


def test_every_topic_file_reads_after_a_cut_in_each_chunk(tmp_path: Path) -> None:
    path = tmp_path / "all.mcap"
    written = write_every_topic(path, n=5)
    data = path.read_bytes()
    for frac in (0.3, 0.6, 0.9):
        cut = tmp_path / f"cut{frac}.mcap"
        cut.write_bytes(data[: int(len(data) * frac)])
        try:
            got = list(open_recording(cut).messages())
        except TruncatedRecording:
            continue
        assert [x[:2] for x in got] == [x[:2] for x in written[: len(got)]]


# --- by_topic: whole topics, for column-wise use ----------------------------------------------
RECORDINGS = Path(__file__).resolve().parents[2] / "recordings"


def _grouped(entries: list[tuple[str, int, Message]]) -> dict[str, list[tuple[int, Message]]]:
    out: dict[str, list[tuple[int, Message]]] = {}
    for topic, t, msg in entries:
        out.setdefault(topic, []).append((t, msg))
    return out


def _as_pairs(rec: object, topics: list[str] | None = None) -> dict[str, list[tuple[int, Message]]]:
    by_topic = rec.by_topic(topics)  # type: ignore[attr-defined]
    return {topic: list(zip(tm.log_time_ns, tm.messages, strict=True)) for topic, tm in by_topic.items()}


@pytest.mark.parametrize("name", ["hover.mcap", "grasp_drop.mcap", "stand_sweep.mcap"])
def test_by_topic_holds_what_messages_yields(name: str) -> None:
    rec = open_recording(RECORDINGS / name)
    assert _as_pairs(rec) == _grouped(list(rec.messages()))


def test_by_topic_of_written_messages_and_a_filter(chunked: tuple[bytes, Written], tmp_path: Path) -> None:
    data, written = chunked
    path = tmp_path / "chunked.mcap"
    path.write_bytes(data)
    rec = open_recording(path)
    assert _as_pairs(rec) == _grouped(written)
    assert set(rec.by_topic(["/log", "/tf"])) == {"/log"}  # a topic without messages is left out


def test_by_topic_sorts_each_topic_by_log_time(tmp_path: Path) -> None:
    path = tmp_path / "unsorted.mcap"
    stamps = [T0_NS + k * 1000 for k in (5, 1, 4, 1, 2)]
    with Recorder(path) as rec:
        for i, t in enumerate(stamps):
            rec.write("/log", m.Log(message=f"m{i}"), log_time_ns=t)
    got = open_recording(path).by_topic()["/log"]
    assert got.log_time_ns == sorted(stamps)
    assert [msg.message for msg in got.messages] == ["m1", "m3", "m4", "m2", "m0"]  # equal times keep file order


def test_by_topic_of_a_footer_less_file(tmp_path: Path, chunked: tuple[bytes, Written]) -> None:
    data, _ = chunked
    path = tmp_path / "cut.mcap"
    path.write_bytes(data[: len(data) * 2 // 3])
    rec = open_recording(path)
    assert rec.truncated
    assert _as_pairs(rec) == _grouped(list(rec.messages()))


def test_by_topic_of_a_damaged_chunk_is_corrupt(tmp_path: Path, chunked: tuple[bytes, Written]) -> None:
    data, _ = chunked
    bad = bytearray(data)
    middle = len(bad) // 2
    bad[middle : middle + 64] = bytes(64)
    path = tmp_path / "bad.mcap"
    path.write_bytes(bytes(bad))
    with pytest.raises(CorruptRecording, match="recover"):
        open_recording(path).by_topic()


@pytest.mark.parametrize(
    ("name", "options"),
    [
        ("unchunked", {"use_chunking": False}),  # messages outside chunks: read through messages()
        ("no_message_index", {"index_types": IndexType.CHUNK}),  # chunks without message indexes: walked
    ],
)
def test_by_topic_of_files_other_writers_make(tmp_path: Path, name: str, options: dict[str, object]) -> None:
    path = tmp_path / f"{name}.mcap"
    with open(path, "wb") as f:
        writer = Writer(f, **options)  # type: ignore[arg-type]
        writer.start()
        schema = writer.register_schema("foxglove.Log", ENCODING, schema_data(m.Log))
        channel = writer.register_channel("/log", ENCODING, schema)
        for i in range(5):
            writer.add_message(channel, T0_NS + i, m.Log(message=f"m{i}").SerializeToString(), T0_NS + i)
        writer.finish()
    got = open_recording(path).by_topic()["/log"]
    assert [msg.message for msg in got.messages] == [f"m{i}" for i in range(5)]
