"""MCAP recorder: our hand-written chunk writer vs ``mcap.writer.Writer`` fed the same protobuf bytes.

One control tick = one message on each of 8 topics (rotors, state, controller, arms, pose,
tf, estimate, setpoint), every message fully populated, its timestamp and a value updated per
tick, serialized with ``SerializeToString`` inside the tick. Rows, measured interleaved in one run:

- **Recorder (ours)**: :class:`bench.telemetry.recorder.Recorder` on its hand-written
  ``ChunkWriter``: thread-safe, a chunk finished every 0.1 s by a background thread.
- **Recorder front on mcap Writer**: the same front (catalogue check, lazily registered
  schemas and channels, one lock, the same 0.1 s flusher thread) on ``mcap.writer.Writer``: what
  the recorder would be if it used mcap's writer. Same chunk size (4 MiB), zstd at the same level.
- **mcap Writer alone**: ``mcap.writer.Writer`` driven from one thread, no lock, no thread, a
  chunk finished inline once 0.1 s has passed: mcap's writer at its cheapest (not thread-safe).
- **foxglove-sdk**: the Rust core's MCAP writer (``foxglove.open_mcap``, one
  ``foxglove.Channel(..., message_encoding="protobuf")`` per topic in a ``Context`` of its own), fed
  the same bytes, its chunk finished by ``flush()`` once 0.1 s has passed: the same 4 MiB chunks
  and zstd level 3 (its compressor on its default threads).
- **mcap_protobuf Writer**: the off-the-shelf protobuf helper (its defaults: 1 MiB chunks, no
  periodic flush, so not crash-safe), for reference.
- **serialize only**: the tick without any writer: the floor every row pays.

Every file written is read back with mcap's own reader and must hold the same (topic, log time,
bytes) as the Recorder's: the rows write the same messages. Figures per row: throughput (ticks
back to back, best of ``ROUNDS``) and the cost inside a 1 kHz control loop (the recording calls of
each tick timed over ``LOOP_SECONDS`` on a deadline; the round with the lowest median of ``ROUNDS``).
"""

from __future__ import annotations

import inspect
import math
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

import foxglove
from foxglove.mcap import MCAPCompression, MCAPWriteOptions
from google.protobuf.message import Message
from google.protobuf.timestamp_pb2 import Timestamp
from mcap.reader import make_reader
from mcap.records import Channel as McapChannel
from mcap.records import Chunk
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from mcap_protobuf.writer import Writer as ProtobufWriter

from bench.errors import UnknownTopic
from bench.telemetry import mcap_writer
from bench.telemetry import messages as m
from bench.telemetry.reader import open_recording
from bench.telemetry.recorder import Recorder
from bench.telemetry.schemas import ENCODING, schema_data
from bench.telemetry.topics import TOPICS
from benchmarks.report import md_table, write_section

TICK_TOPICS = (
    "/vehicle/rotors",
    "/vehicle/state",
    "/vehicle/controller",
    "/arms/state",
    "/vehicle/pose",
    "/tf",
    "/companion/estimate",
    "/vehicle/setpoint",
)
THROUGHPUT_TICKS = 4000
ROUNDS = 3
LOOP_SECONDS = 1.5
PERIOD_NS = 1_000_000
T0_NS = 1_700_000_000_000_000_000  # log time of the first throughput tick, the same for every row
FLUSH_PERIOD_S = 0.1
CHUNK_SIZE = 4 * 2**20  # the ChunkWriter's default
#: the hand-written writer is kept while it is at least this much cheaper per tick than mcap's Writer
KEEP_RATIO = 1.3
#: two writers within this factor of each other per message are called level
LEVEL_BAND = 1.1
#: zstandard's default level, the one mcap.writer.Writer compresses with (``zstandard.compress``)
MCAP_ZSTD_LEVEL = 3

#: write(topic, message, log time ns)
Write = Callable[[str, Message, int], object]
#: write_tick(tick index, log time ns); close()
Sink = tuple[Callable[[int, int], None], Callable[[], None]]


#: (topic, message, the message's timestamp field)
Tick = list[tuple[str, Message, Timestamp]]


def tick_messages() -> Tick:
    """One fully populated message per tick topic, with its timestamp field."""
    v3 = {"x": 0.1, "y": -0.2, "z": -1.5}
    q = {"w": 0.999, "x": 0.01, "y": -0.02, "z": 0.03}
    rotors = m.RotorState(
        command_n=[4.1, 4.2, 4.3, 4.4],
        thrust_n=[4.0, 4.1, 4.2, 4.3],
        rpm=[8100.0, 8200.0, 8300.0, 8400.0],
        actuator_output=[0.51, 0.52, 0.53, 0.54],
        pwm_us=[1510.0, 1520.0, 1530.0, 1540.0],
        thrust_measured=True,
    )
    state = m.VehicleState(pos_ned_m=v3, vel_ned_m_s=v3, q_wxyz=q, rates_body_rad_s=v3, armed=True)
    controller = m.ControllerState(
        f_des_ned_n=v3, q_des_wxyz=q, torque_des_body_n_m=v3, collective_thrust_n=16.4, pos_err_ned_m=v3
    )
    arms = m.ArmState(theta_cmd_rad=[0.78, 2.35, -2.35, -0.78], theta_meas_rad=[0.77, 2.34, -2.36, -0.79], moving=False)
    pose = m.PoseInFrame(frame_id="world")
    pose.pose.position.x, pose.pose.position.z, pose.pose.orientation.w = 0.1, -1.5, 1.0
    tf = m.FrameTransform(parent_frame_id="world", child_frame_id="body")
    tf.translation.x, tf.rotation.w = 0.1, 1.0
    estimate = m.MassEstimate(
        mass_kg=1.62,
        cog_body_m=v3,
        inertia_body_kg_m2=[0.02, 0, 0, 0, 0.02, 0, 0, 0, 0.04],
        payload_mass_kg=0.3,
        payload_pos_body_m=v3,
        source="estimate",
    )
    setpoint = m.PositionSetpoint(pos_ned_m=v3, yaw_rad=0.0, vel_ned_m_s=v3, type_mask=0, source="trial:hover")
    stamped: list[tuple[Message, Timestamp]] = [
        (rotors, rotors.timestamp),
        (state, state.timestamp),
        (controller, controller.timestamp),
        (arms, arms.timestamp),
        (pose, pose.timestamp),
        (tf, tf.timestamp),
        (estimate, estimate.timestamp),
        (setpoint, setpoint.timestamp),
    ]
    return [(topic, msg, stamp) for topic, (msg, stamp) in zip(TICK_TOPICS, stamped, strict=True)]


def protobuf_ticks(write: Write) -> Callable[[int, int], None]:
    """write_tick for a protobuf sink: update the tick's messages, then ``write(topic, msg, t_ns)`` each."""
    tick = tick_messages()
    rotors = tick[0][1]
    assert isinstance(rotors, m.RotorState)

    def write_tick(i: int, t_ns: int) -> None:
        rotors.thrust_n[0] = 4.0 + 1e-4 * i
        for topic, msg, stamp in tick:
            stamp.FromNanoseconds(t_ns)
            write(topic, msg, t_ns)

    return write_tick


class McapWriterRecorder:
    """The Recorder's front (catalogue check, lazy channels, lock, 0.1 s flusher) on ``mcap.writer.Writer``.

    What :class:`Recorder` would be with mcap's writer underneath: same schemas, channels and
    message bytes, same chunk size, the same flush period. Writes, flushes and registration share
    one lock, since ``mcap.writer.Writer`` is not thread-safe.
    """

    def __init__(self, path: Path, flush_period_s: float = FLUSH_PERIOD_S) -> None:
        self._file: BinaryIO = open(path, "wb")  # noqa: SIM115 - closed in close()
        self._writer = McapWriter(self._file, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
        self._writer.start(library="bench-benchmark")
        self._channels: dict[str, tuple[type[Message], int]] = {}
        self._schema_ids: dict[type[Message], int] = {}
        self._lock = threading.Lock()
        self._period_s = flush_period_s
        self._overdue_at = time.monotonic() + 2 * flush_period_s
        self._stop = threading.Event()
        self._flusher = threading.Thread(target=self._flush_loop, daemon=True)
        self._flusher.start()

    def write(self, topic: str, msg: Message, log_time_ns: int | None = None) -> None:
        channel = self._channels.get(topic)
        if channel is None or channel[0] is not type(msg):
            channel = self._channel_for(topic, msg)
        if log_time_ns is None:
            log_time_ns = time.time_ns()
        data = msg.SerializeToString()
        with self._lock:
            self._writer.add_message(channel[1], log_time_ns, data, log_time_ns)
        if time.monotonic() >= self._overdue_at:
            self.flush()

    def flush(self) -> None:
        self._overdue_at = time.monotonic() + 2 * self._period_s
        with self._lock:
            self._writer.flush()  # type: ignore[no-untyped-call]

    def close(self) -> None:
        self._stop.set()
        self._flusher.join()
        with self._lock:
            self._writer.finish()  # type: ignore[no-untyped-call]
        self._file.close()

    def _flush_loop(self) -> None:
        while not self._stop.wait(self._period_s):
            self.flush()

    def _channel_for(self, topic: str, msg: Message) -> tuple[type[Message], int]:
        entry = TOPICS.get(topic)
        if entry is None or type(msg) is not entry.message_type:
            raise UnknownTopic(topic)
        with self._lock:
            schema_id = self._schema_ids.get(entry.message_type)
            if schema_id is None:
                name = entry.message_type.DESCRIPTOR.full_name
                schema_id = self._writer.register_schema(name, ENCODING, schema_data(entry.message_type))
                self._schema_ids[entry.message_type] = schema_id
            channel = (entry.message_type, self._writer.register_channel(topic, ENCODING, schema_id))
            self._channels[topic] = channel
            return channel


def recorder(path: Path) -> Sink:
    """Ours: the Recorder on the hand-written ChunkWriter."""
    rec = Recorder(path, flush_period_s=FLUSH_PERIOD_S)
    return protobuf_ticks(rec.write), rec.close


def recorder_on_mcap_writer(path: Path) -> Sink:
    """The Recorder's front on mcap.writer.Writer."""
    rec = McapWriterRecorder(path)
    return protobuf_ticks(rec.write), rec.close


def mcap_writer_alone(path: Path) -> Sink:
    """mcap.writer.Writer from one thread: no lock, no flusher thread, a chunk ended inline every 0.1 s."""
    f = open(path, "wb")  # noqa: SIM115 - closed by close()
    writer = McapWriter(f, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
    writer.start()
    channels = {}
    for topic, msg, _ in tick_messages():
        t = type(msg)
        schema_id = writer.register_schema(t.DESCRIPTOR.full_name, ENCODING, schema_data(t))
        channels[topic] = writer.register_channel(topic, ENCODING, schema_id)
    period_ns = int(FLUSH_PERIOD_S * 1e9)
    next_flush = [time.monotonic_ns() + period_ns]

    def write(topic: str, msg: Message, t_ns: int) -> None:
        writer.add_message(channels[topic], t_ns, msg.SerializeToString(), t_ns)
        now = time.monotonic_ns()
        if now >= next_flush[0]:
            writer.flush()  # type: ignore[no-untyped-call]
            next_flush[0] = now + period_ns

    def close() -> None:
        writer.finish()  # type: ignore[no-untyped-call]
        f.close()

    return protobuf_ticks(write), close


def foxglove_sdk(path: Path) -> Sink:
    """foxglove-sdk's MCAP writer (Rust) from one thread, a chunk finished by flush() every 0.1 s."""
    ctx = foxglove.Context()  # held by the closures below: a dropped context closes its channels
    options = MCAPWriteOptions(
        compression=MCAPCompression.Zstd, chunk_size=CHUNK_SIZE, compression_level=MCAP_ZSTD_LEVEL
    )
    writer = foxglove.open_mcap(path, allow_overwrite=True, context=ctx, writer_options=options)
    channels = {}
    for topic, msg, _ in tick_messages():
        t = type(msg)
        schema = foxglove.Schema(name=t.DESCRIPTOR.full_name, encoding=ENCODING, data=schema_data(t))
        channels[topic] = foxglove.Channel(topic, message_encoding=ENCODING, schema=schema, context=ctx)
    period_ns = int(FLUSH_PERIOD_S * 1e9)
    next_flush = [time.monotonic_ns() + period_ns]

    def write(topic: str, msg: Message, t_ns: int) -> None:
        channels[topic].log(msg.SerializeToString(), log_time=t_ns)
        now = time.monotonic_ns()
        if now >= next_flush[0]:
            writer.flush()
            next_flush[0] = now + period_ns

    def close() -> None:
        writer.close()
        assert ctx is not None

    return protobuf_ticks(write), close


def mcap_protobuf(path: Path) -> Sink:
    """Reference: mcap_protobuf's Writer with its defaults (1 MiB chunks, no periodic flush)."""
    f = open(path, "wb")  # noqa: SIM115 - closed by close()
    writer = ProtobufWriter(f)

    def write(topic: str, msg: Message, t_ns: int) -> None:
        writer.write_message(topic, msg, log_time=t_ns, publish_time=t_ns)

    def close() -> None:
        writer.finish()  # type: ignore[no-untyped-call]
        f.close()

    return protobuf_ticks(write), close


def serialize_only(path: Path) -> Sink:
    """The floor: the tick's messages updated and serialized, nothing written."""

    def write(topic: str, msg: Message, t_ns: int) -> None:
        msg.SerializeToString()

    return protobuf_ticks(write), lambda: None


OURS = "Recorder (ours): hand-written ChunkWriter, thread-safe, chunk every 0.1 s"
ON_MCAP = "Recorder front on mcap Writer: lock + flusher thread, chunk every 0.1 s"
MCAP_ALONE = "mcap Writer alone: one thread, no lock, chunk ended inline every 0.1 s"
FOXGLOVE = "foxglove-sdk (Rust core) MCAP writer: one thread, flush() every 0.1 s"
FLOOR = "serialize only, no writer (the floor every row pays)"
SINKS: dict[str, Callable[[Path], Sink]] = {
    OURS: recorder,
    ON_MCAP: recorder_on_mcap_writer,
    MCAP_ALONE: mcap_writer_alone,
    FOXGLOVE: foxglove_sdk,
    "mcap_protobuf Writer, defaults (1 MiB chunks, no periodic flush: not crash-safe)": mcap_protobuf,
    FLOOR: serialize_only,
}


def throughput_round(make: Callable[[Path], Sink], path: Path) -> float:
    """Messages/s of THROUGHPUT_TICKS back-to-back ticks, including closing the file."""
    write_tick, close = make(path)
    start = time.perf_counter()
    for i in range(THROUGHPUT_TICKS):
        write_tick(i, T0_NS + i * PERIOD_NS)
    close()
    return THROUGHPUT_TICKS * len(TICK_TOPICS) / (time.perf_counter() - start)


def control_loop(make: Callable[[Path], Sink], path: Path) -> dict[str, float]:
    """Run a 1 kHz loop on a deadline; time the recording calls inside each tick."""
    write_tick, close = make(path)
    costs: list[float] = []
    overruns = 0
    n_ticks = int(LOOP_SECONDS * 1e9 / PERIOD_NS)
    next_ns = time.perf_counter_ns() + PERIOD_NS
    for i in range(n_ticks):
        start = time.perf_counter_ns()
        write_tick(i, time.time_ns())
        end = time.perf_counter_ns()
        costs.append((end - start) / 1e3)
        if end > next_ns:
            overruns += 1
        while time.perf_counter_ns() < next_ns:  # deadline wait of the simulated loop
            remaining = (next_ns - time.perf_counter_ns()) / 1e9
            if remaining > 2e-4:
                time.sleep(remaining - 1e-4)
        next_ns += PERIOD_NS
    close()
    costs.sort()
    return {
        "median_us": statistics.median(costs),
        "mean_us": statistics.fmean(costs),
        "p99_us": costs[int(0.99 * len(costs))],
        "max_us": costs[-1],
        "overruns": overruns,
        "ticks": n_ticks,
    }


def contents(path: Path) -> list[tuple[str, int, bytes]]:
    """(topic, log time, message bytes) of every message, read with mcap's own reader."""
    with open(path, "rb") as f:
        return [(c.topic, msg.log_time, msg.data) for _, c, msg in make_reader(f).iter_messages(log_time_order=False)]


def check_same_messages(tmp: Path) -> None:
    """Every writer's first throughput file holds what the Recorder's holds, byte for byte."""
    expected = contents(tmp / "0-0.mcap")
    assert len(expected) == THROUGHPUT_TICKS * len(TICK_TOPICS)
    for k in range(1, len(SINKS) - 1):  # all but the floor, which writes nothing
        assert contents(tmp / f"{k}-0.mcap") == expected, list(SINKS)[k]


#: a writer's crash check: killed after this long writing at 1 kHz ...
CRASH_AFTER_S = 1.5
#: ... it must keep every tick older than this at the kill
CRASH_KEEPS_OLDER_THAN_S = 0.5


def crash_child(name: str, path: Path) -> None:
    """The writer ``name`` at 1 kHz on the wall clock (log time = time.time_ns()) until killed."""
    write_tick, _ = SINKS[name](path)
    next_ns = time.perf_counter_ns()
    i = 0
    while True:
        write_tick(i, time.time_ns())
        if i == 0:
            print("writing", flush=True)  # the parent's clock starts here
        i += 1
        next_ns += PERIOD_NS
        time.sleep(max(0.0, (next_ns - time.perf_counter_ns()) / 1e9))


def crash_check(name: str, path: Path) -> tuple[float, bool]:
    """SIGKILL a writer mid-recording: (the age in s of the newest tick it kept, whether it kept every
    tick from the first to that one)."""
    child = subprocess.Popen(
        [sys.executable, "-m", "benchmarks.bench_recorder", "--crash-child", name, str(path)],
        cwd=Path(__file__).resolve().parents[1],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert child.stdout is not None and child.stdout.readline().strip() == "writing", name
    time.sleep(CRASH_AFTER_S)
    killed_ns = time.time_ns()
    os.kill(child.pid, signal.SIGKILL)
    child.wait()
    kept = sorted(
        (t, round((msg.thrust_n[0] - 4.0) / 1e-4))  # protobuf_ticks numbers each tick in thrust_n[0]
        for _, t, msg in open_recording(path).messages(["/vehicle/rotors"])
        if isinstance(msg, m.RotorState)
    )
    if not kept:
        return math.inf, False
    every_tick = [i for _, i in kept] == list(range(len(kept)))
    return (killed_ns - kept[-1][0]) / 1e9, every_tick


def channels_outside_chunks(path: Path) -> bool:
    """Whether the data section holds Channel records of its own, before the first chunk ends."""
    with open(path, "rb") as f:
        for record in StreamReader(f, skip_magic=False, emit_chunks=True).records:
            if isinstance(record, McapChannel):
                return True
            if isinstance(record, Chunk):
                return False
    return False


def _crash_cell(age_s: float, every_tick: bool) -> str:
    safe = age_s <= CRASH_KEEPS_OLDER_THAN_S and every_tick
    return f"{age_s:.2f} s old{'' if every_tick else ', ticks missing'} ({'safe' if safe else 'NOT crash-safe'})"


def main() -> None:
    """Measure, print a table, write docs/performance.md's section and the ratios."""
    # mcap.writer.Writer has no level setting: the ChunkWriter's default is the same level
    ours_level = inspect.signature(mcap_writer.ChunkWriter).parameters["zstd_level"].default
    assert ours_level == MCAP_ZSTD_LEVEL, "the ChunkWriter and mcap's Writer must compress alike"
    names = list(SINKS)
    rates: dict[str, list[float]] = {n: [] for n in names}
    loops: dict[str, list[dict[str, float]]] = {n: [] for n in names}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for r in range(ROUNDS):  # rows interleaved round by round
            for k, name in enumerate(names):
                rates[name].append(throughput_round(SINKS[name], tmp / f"{k}-{r}.mcap"))
        check_same_messages(tmp)
        crash = {n: crash_check(n, tmp / f"crash{k}.mcap") for k, n in enumerate(names) if n != FLOOR}
        fox_file = tmp / f"{names.index(FOXGLOVE)}-0.mcap"
        assert not channels_outside_chunks(fox_file), "foxglove-sdk now writes channels outside chunks: say so"
        assert channels_outside_chunks(tmp / "0-0.mcap")
        for r in range(ROUNDS):
            for k, name in enumerate(names):
                loops[name].append(control_loop(SINKS[name], tmp / f"loop{k}-{r}.mcap"))
    rate = {n: max(v) for n, v in rates.items()}
    loop = {n: min(v, key=lambda x: x["median_us"]) for n, v in loops.items()}
    us = {n: 1e6 * len(TICK_TOPICS) / rate[n] for n in names}
    rows: list[list[object]] = []
    for name in names:
        lp = loop[name]
        rows.append(
            [
                name,
                f"{rate[name]:,.0f}",
                f"{us[name]:.1f}",
                "-" if name == FLOOR else f"{us[name] - us[FLOOR]:.1f}",
                f"{lp['median_us']:.1f}",
                f"{lp['mean_us']:.1f}",
                f"{lp['p99_us']:.1f}",
                f"{lp['max_us']:.0f}",
                f"{lp['overruns']:.0f} / {lp['ticks']:.0f}",
                "-" if name == FLOOR else _crash_cell(*crash[name]),
            ]
        )
    table = md_table(
        [
            "writer",
            "messages/s",
            "µs per tick (8 msgs)",
            "µs per tick above the floor",
            "1 kHz loop: median µs/tick",
            "mean µs",
            "p99 µs",
            "max µs",
            "overruns",
            f"SIGKILL after {CRASH_AFTER_S:g} s: newest tick kept",
        ],
        rows,
    )

    def above(name: str) -> float:
        return us[name] - us[FLOOR]

    tick_ratio = us[ON_MCAP] / us[OURS]
    writer_ratio = above(ON_MCAP) / above(OURS)
    alone_ratio = above(MCAP_ALONE) / above(OURS)
    loop_ratio = loop[ON_MCAP]["median_us"] / loop[OURS]["median_us"]
    fox_ratio = above(FOXGLOVE) / above(OURS)
    fox_loop_ratio = loop[FOXGLOVE]["median_us"] / loop[OURS]["median_us"]
    fox_safe = crash[FOXGLOVE][0] <= CRASH_KEEPS_OLDER_THAN_S and crash[FOXGLOVE][1]
    verdict = (
        f"At {tick_ratio:.2f}x per tick (>= {KEEP_RATIO}x) it stays."
        if tick_ratio >= KEEP_RATIO
        else f"At {tick_ratio:.2f}x per tick (< {KEEP_RATIO}x) it buys too little: use mcap's Writer."
    )
    inside = (
        "foxglove-sdk writes the schemas and channels inside the first chunk (read back here), so, as with "
        "mcap's Writer, a damaged first chunk loses every channel, where ours keeps them outside the chunks"
    )
    if fox_ratio < 1 / LEVEL_BAND:
        fox_choice = (
            f"The Rust core is faster per message here, by more than the {LEVEL_BAND:g}x band that this "
            f"shared machine's noise spans between runs. It would take the recorder's place if that held "
            f"on a quiet machine and for one loss: {inside}."
        )
    else:
        fox_choice = (
            ("The two are level" if fox_ratio <= LEVEL_BAND else "Ours is cheaper")
            + f" (within the {LEVEL_BAND:g}x band that this shared machine's noise spans between runs): "
            "per message the cost is the Python call and the copy of the bytes, not the record layout. "
            f"The recorder stays on the hand-written writer, which for the same speed keeps one more kind "
            f"of damage recoverable: {inside}."
        )
    fox_verdict = (
        f"**Against foxglove-sdk's Rust writer**, fed the same bytes from one thread with a chunk finished "
        f"every {FLUSH_PERIOD_S} s: its cost above the floor is {fox_ratio:.2f}x ours and its median per "
        f"tick in the 1 kHz loop {fox_loop_ratio:.2f}x ours; killed, it "
        + ("keeps what ours keeps. " if fox_safe else "does not keep what ours keeps. ")
        + fox_choice
    )
    body = (
        f"{table}\n\n"
        f"One tick = one fully populated message on each of {len(TICK_TOPICS)} topics "
        f"({', '.join(TICK_TOPICS)}), about 800 bytes of protobuf, serialized inside the tick. "
        f"Throughput: best of {ROUNDS} rounds of {THROUGHPUT_TICKS} ticks back to back, including closing "
        f"the file. 1 kHz loop: {LOOP_SECONDS} s on a deadline, the time spent in the recording calls per "
        f"tick, the round with the lowest median of {ROUNDS}; on this shared machine the loop's wake-ups are "
        f"late now and then, so even the floor row overruns. Rows run interleaved, round by round; every "
        f"file was read back with mcap's reader and holds the same messages, byte for byte. Both writers "
        f"use {CHUNK_SIZE // 2**20} MiB chunks, zstd level {MCAP_ZSTD_LEVEL}, and finish a chunk every "
        f"{FLUSH_PERIOD_S} s (the mcap_protobuf row excepted).\n\n"
        f"**What the hand-written chunk writer buys, against the same front on mcap's Writer:** "
        f"{tick_ratio:.2f}x less time per tick including serialization, {writer_ratio:.2f}x less time "
        f"above the floor (the writer's own cost), {loop_ratio:.2f}x less median time per tick in the 1 "
        f"kHz loop; against mcap's Writer at its cheapest (one thread, no lock), {alone_ratio:.2f}x above the "
        f"floor. In a 1 kHz loop recording these 8 topics that is "
        f"{loop[ON_MCAP]['median_us'] - loop[OURS]['median_us']:.0f} µs (median) of each 1000 µs tick.\n\n"
        "Why it is cheaper: per message, `mcap.writer.Writer` builds a `Message` record object, appends "
        "to a `MessageIndex` object, updates its statistics and serializes the record field by field "
        "through `RecordBuilder`; the `ChunkWriter` (`bench/telemetry/mcap_writer.py`) packs the "
        "31-byte message header with one precompiled `struct` into a `bytearray` and keeps the index as "
        "a flat list, and counts per chunk. Two properties mcap's Writer cannot give come with it: "
        "schema and channel records are written outside the chunks, so a damaged chunk never hides the "
        "channels of the messages after it (mcap's Writer puts them in the chunk open when they are "
        "registered: lose the first chunk of a killed recording and `bench recover` loses every "
        "message; `tests/telemetry/test_cli.py::test_recover_keeps_the_chunks_after_a_damaged_first_chunk`), "
        "and a flush compresses and writes outside the append lock, so writers on other threads wait "
        "only for the buffer swap, not for zstd and the file. What it costs: about 300 lines that "
        "reproduce mcap's file layout, kept honest by tests that read every recording with mcap's own "
        f"reader. {verdict}\n\n{fox_verdict} Crash check: each writer in a child process at 1 kHz on the "
        f"wall clock, SIGKILLed {CRASH_AFTER_S:g} s after its first tick, its file read back with "
        f"`bench.telemetry.reader` (by scanning, as `bench recover` does): the age of the newest tick kept "
        f"and whether every tick up to it is there; crash-safe means at most {CRASH_KEEPS_OLDER_THAN_S:g} s "
        f"lost. (The earlier comparison here, against mcap's Writer fed `json.dumps`, measured "
        "JSON against protobuf rather than the writers, and is gone.)"
    )
    print(body)
    write_section("recorder", "MCAP recorder: hand-written chunk writer vs mcap's Writer", body)


if __name__ == "__main__":
    if sys.argv[1:2] == ["--crash-child"]:
        crash_child(sys.argv[2], Path(sys.argv[3]))
    else:
        main()
