"""`bench info` and `bench recover` through the real console entry point, in subprocesses."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from google.protobuf.message import Message
from mcap.reader import make_reader

from bench.telemetry import messages as m
from bench.telemetry.reader import open_recording
from bench.telemetry.recorder import Recorder

from .conftest import T0_NS, sample_message

Written = list[tuple[str, int, Message]]


def bench(*args: str | Path, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    """Run ``python -m bench.cli ARGS``."""
    return subprocess.run(
        [sys.executable, "-m", "bench.cli", *map(str, args)], capture_output=True, text=True, timeout=timeout
    )


def assert_one_line_error(result: subprocess.CompletedProcess[str], *fragments: str) -> None:
    assert result.returncode == 2, result
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    for fragment in fragments:
        assert fragment in lines[0]


def test_info_json(every_topic: tuple[Path, Written]) -> None:
    path, written = every_topic
    result = bench("info", path, "--json")
    assert result.returncode == 0, result.stderr
    doc = json.loads(result.stdout)
    assert set(doc) == {
        "path",
        "truncated",
        "message_count",
        "start_ns",
        "end_ns",
        "duration_s",
        "topics",
        "metadata",
        "attachments",
        "verified",
    }
    assert doc["message_count"] == len(written) and doc["truncated"] is False and doc["verified"] is True
    assert doc["start_ns"] == written[0][1] and doc["end_ns"] == written[-1][1]
    rotors = doc["topics"]["/vehicle/rotors"]
    assert set(rotors) == {"message_type", "count", "rate_hz", "first_ns", "last_ns"}
    assert (rotors["message_type"], rotors["count"]) == ("bench.RotorState", 3)
    assert rotors["rate_hz"] == pytest.approx(1000.0)


def test_info_text_shows_topics_and_metadata(tmp_path: Path) -> None:
    path = tmp_path / "r.mcap"
    with Recorder(path, {"spec": {"trial": "hover"}}, {"a.params": ("text/x-px4-params", b"x")}) as rec:
        for i in range(5):
            rec.write("/stand/sample", sample_message("/stand/sample", i), log_time_ns=T0_NS + i * 10**7)
    result = bench("info", path)
    assert result.returncode == 0, result.stderr
    for fragment in (
        "/stand/sample",
        "bench.StandSample",
        "5 messages",
        "0.040 s",
        "100.0",
        "trial = hover",
        "a.params",
    ):
        assert fragment in result.stdout


@pytest.mark.parametrize(("content", "fragment"), [(b"", "empty"), (b"PK\x03\x04 a zip file", "not an MCAP")])
def test_info_on_a_file_that_is_not_mcap(tmp_path: Path, content: bytes, fragment: str) -> None:
    path = tmp_path / "x.mcap"
    path.write_bytes(content)
    assert_one_line_error(bench("info", path), fragment)


def test_info_on_a_missing_file(tmp_path: Path) -> None:
    assert_one_line_error(bench("info", tmp_path / "nope.mcap"), "No such file")


def test_info_on_a_truncated_file_says_recover(tmp_path: Path, every_topic: tuple[Path, Written]) -> None:
    path, _ = every_topic
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 3 // 4])
    assert_one_line_error(bench("info", cut), "truncated", "bench recover")


def test_info_on_a_corrupted_file(tmp_path: Path, every_topic: tuple[Path, Written]) -> None:
    path, _ = every_topic
    rng = random.Random(7)
    data = bytearray(path.read_bytes())
    for _ in range(30):
        data[rng.randrange(8, len(data))] ^= 0xFF
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data[: len(data) // 2]))
    assert_one_line_error(bench("info", bad))


def test_recover_refuses_to_overwrite_its_source(every_topic: tuple[Path, Written]) -> None:
    path, _ = every_topic
    assert_one_line_error(bench("recover", path, "-o", path), "refusing")


def _four_chunks(tmp_path: Path) -> tuple[bytearray, list[int]]:
    """A recording of 40 samples in 4 chunks of 10: its bytes and the chunks' offsets."""
    path = tmp_path / "r.mcap"
    with Recorder(path) as rec:
        for i in range(40):
            rec.write("/stand/sample", sample_message("/stand/sample", i), log_time_ns=T0_NS + i)
            if i % 10 == 9:
                rec.flush()
    offsets = _chunk_offsets(path)
    assert len(offsets) == 4
    return bytearray(path.read_bytes()), offsets


def test_recover_skips_a_damaged_chunk_and_keeps_the_rest(tmp_path: Path) -> None:
    data, offsets = _four_chunks(tmp_path)
    start = offsets[1]
    data[start + 60 : start + 70] = b"\xaa" * 10  # inside the compressed data of chunk 2
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(bytes(data[: offsets[3] + 20]))  # and cut inside chunk 4
    fixed = tmp_path / "fixed.mcap"
    result = bench("recover", broken, "-o", fixed)
    assert result.returncode == 0, result.stderr
    assert "recovered 20 messages" in result.stdout and "1 damaged chunks skipped" in result.stdout
    seqs = [msg.seq for _, _, msg in open_recording(fixed).messages()]
    assert seqs == list(range(10)) + list(range(20, 30))
    assert not open_recording(fixed).truncated


def test_recover_keeps_the_chunks_after_a_damaged_first_chunk(tmp_path: Path) -> None:
    """Schemas and channels live outside the chunks: losing the first chunk loses only its messages.

    (mcap.writer.Writer puts them in the chunk being built when they are registered, so there the
    damaged first chunk would take the channel, and every later message, with it.)
    """
    data, offsets = _four_chunks(tmp_path)
    data[offsets[0] + 60 : offsets[0] + 70] = b"\xaa" * 10  # inside the compressed data of chunk 1
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(bytes(data[: offsets[3] + 20]))  # and cut inside chunk 4: no summary to fall back on
    fixed = tmp_path / "fixed.mcap"
    result = bench("recover", broken, "-o", fixed)
    assert result.returncode == 0, result.stderr
    assert "recovered 20 messages" in result.stdout and "1 damaged chunks skipped" in result.stdout
    assert "without a channel" not in result.stdout
    with open(fixed, "rb") as f:  # read back by mcap's own reader
        seqs = [m.StandSample.FromString(msg.data).seq for _, _, msg in make_reader(f).iter_messages()]
    assert seqs == list(range(10, 30))


def _chunk_offsets(path: Path) -> list[int]:
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    return [c.chunk_start_offset for c in summary.chunk_indexes]


KILLED_WRITER = textwrap.dedent("""
    import os, sys, time
    from bench.telemetry import messages as m
    from bench.telemetry.recorder import Recorder

    path, side = sys.argv[1], sys.argv[2]
    fd = os.open(side, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    rec = Recorder(path)
    os.write(fd, b"ready\\n")
    seq, next_t = 0, time.monotonic()
    while True:  # ~1 kHz until killed
        t = time.time_ns()
        msg = m.StandSample(seq=seq, throttle_us=1500.0, thrust_n=5.0)
        msg.timestamp.FromNanoseconds(t)
        rec.write("/stand/sample", msg, log_time_ns=t)
        rec.write("/vehicle/rotors", m.RotorState(thrust_n=[1.0, 2.0, 3.0, 4.0]), log_time_ns=t)
        os.write(fd, b"%d %d\\n" % (seq, t))
        seq += 1
        next_t += 0.001
        delay = next_t - time.monotonic()
        if delay > 0:
            time.sleep(delay)
""")


def test_sigkilled_recorder_is_recovered(tmp_path: Path) -> None:
    path, side = tmp_path / "killed.mcap", tmp_path / "written.txt"
    child = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(path), str(side)])
    try:
        deadline = time.monotonic() + 30
        while not (side.exists() and side.read_bytes().startswith(b"ready")):
            assert time.monotonic() < deadline and child.poll() is None, "writer did not start"
            time.sleep(0.02)
        time.sleep(2.0)
    finally:
        kill_ns = time.time_ns()
        os.kill(child.pid, signal.SIGKILL)
        child.wait(timeout=10)
    assert child.returncode == -signal.SIGKILL
    written = [tuple(map(int, line.split())) for line in side.read_text().splitlines()[1:] if " " in line]
    old_enough = {seq for seq, t in written if t < kill_ns - 500_000_000}
    assert len(old_enough) > 500  # the writer really ran at ~1 kHz

    fixed = tmp_path / "fixed.mcap"
    result = bench("recover", path, "-o", fixed)
    assert result.returncode == 0, result.stderr
    recovered = {msg.seq for topic, _, msg in open_recording(fixed).messages(["/stand/sample"])}
    assert len(old_enough & recovered) >= 0.99 * len(old_enough), (len(old_enough), len(old_enough & recovered))
    n = int(result.stdout.split("recovered ")[1].split()[0])
    assert n == open_recording(fixed).summary().message_count >= 2 * len(old_enough)
    info = bench("info", fixed, "--json")
    assert info.returncode == 0 and json.loads(info.stdout)["message_count"] == n


def test_info_finds_a_damaged_chunk_the_summary_does_not_show(tmp_path: Path) -> None:
    """The summary stays valid when bytes inside a chunk flip: info must check the chunks' CRCs."""
    data, offsets = _four_chunks(tmp_path)
    data[offsets[1] + 60 : offsets[1] + 70] = b"\xaa" * 10  # inside chunk 2; the footer and summary intact
    flipped = tmp_path / "flipped.mcap"
    flipped.write_bytes(bytes(data))
    assert not open_recording(flipped).truncated  # opens as a whole file
    assert_one_line_error(bench("info", flipped), f"damaged chunk(s) at byte {offsets[1]}", "10 of 40", "recover")
    unchecked = bench("info", flipped, "--no-verify")
    assert unchecked.returncode == 0 and "chunks not verified" in unchecked.stdout
    fixed = tmp_path / "fixed.mcap"
    assert bench("recover", flipped, "-o", fixed).returncode == 0
    again = bench("info", fixed, "--json")
    assert again.returncode == 0 and json.loads(again.stdout)["message_count"] == 30


def test_info_gives_a_burst_its_count_and_span_not_a_rate(tmp_path: Path) -> None:
    """80 messages in 0.4 s of a 30 s recording are not an 188 Hz stream (issue 27)."""
    path = tmp_path / "burst.mcap"
    with Recorder(path) as rec:
        for i in range(301):  # 10 Hz for 30 s
            rec.write("/stand/sample", sample_message("/stand/sample", i), log_time_ns=T0_NS + i * 100_000_000)
        for i in range(80):  # a parameter list read at connect: 80 in 0.4 s
            rec.write("/mavlink", sample_message("/mavlink", i), log_time_ns=T0_NS + 10**9 + i * 5_000_000)
    out = bench("info", path).stdout
    rows = {line.split()[0]: line for line in out.splitlines() if line.startswith("/")}
    assert rows["/stand/sample"].split()[-1] == "10.0"
    assert "(80 within 0.4 s)" in rows["/mavlink"] and "Hz" not in rows["/mavlink"], out
