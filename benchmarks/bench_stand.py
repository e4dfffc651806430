"""Thrust-stand driver at the protocol's top rate (500 Hz): 60 s in real time through the driver, and a naive
``readline()``-per-sample loop on the same simulated stand, side by side.

The simulated stand runs in its own process (as the stand's microcontroller would) with its
clock at real time (``time_scale`` 1), streaming 500 samples per second over a pty. The
driver path is :class:`bench.devices.stand.hw.SerialStand` (a reader thread reading in chunks,
limit checks, slew, keepalives, the bounded queue) consumed with ``next_sample()``; the baseline
reads the same port with ``serial.Serial.readline()`` and parses each line. Drops are gaps in the
stand's sequence numbers (a sample the stand could not send because its transmit buffer was full
counts too); host CPU is this process's CPU time (all threads) per sample.

    python -m benchmarks.bench_stand              # 60 s each (about 2 min 10 s)
    python -m benchmarks.bench_stand --seconds 10 # a quick look (does not write docs/performance.md)
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import serial

from bench.devices.stand import protocol as p
from bench.devices.stand.base import Sample
from bench.devices.stand.hw import SerialStand
from benchmarks.report import md_table, write_section

RATE_HZ = p.MAX_STREAM_HZ  # the protocol's top rate (500 Hz since the firmware, docs/stand-protocol.md)


@dataclass
class Run:
    name: str
    samples: int
    drops: int
    corrupt: int
    out_of_order: int
    overflow: int
    stand_span_s: float
    wall_s: float
    cpu_s: float

    def row(self) -> list[object]:
        return [
            self.name,
            f"{self.samples:,}",
            self.drops,
            self.corrupt,
            self.out_of_order,
            self.overflow,
            f"{self.stand_span_s:.2f}",
            f"{self.wall_s:.2f}",
            f"{(self.samples - 1) / self.stand_span_s:.1f}" if self.stand_span_s else "-",
            f"{self.cpu_s:.2f}",
            f"{1e6 * self.cpu_s / max(self.samples, 1):.1f}",
        ]


HEADER = [
    "path",
    "samples",
    "drops",
    "corrupt",
    "out of order",
    "queue overflow",
    "stand time (s)",
    "wall (s)",
    "rate (Hz)",
    "host CPU (s)",
    "CPU / sample (us)",
]


def start_sim(link: Path) -> subprocess.Popen[str]:
    """The simulated stand in its own process, real-time clock; returns once its pty exists."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "bench.cli", "stand", "sim", "--link", str(link), "--seed", "1"],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    proc.stdout.readline()  # the port path: the pty is up
    return proc


def driver_run(port: str, n: int) -> Run:
    with SerialStand(port) as stand:
        stand.start_stream(RATE_HZ)
        first = stand.next_sample()
        cpu0, wall0 = time.process_time(), time.perf_counter()
        last = first
        for _ in range(n - 1):
            last = stand.next_sample()
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        stats = stand.stats
        stand.stop_stream()
        return Run(
            "driver (`SerialStand.next_sample`)",
            n,
            stats.drops,
            stats.corrupt,
            stats.out_of_order,
            stats.overflow,
            last.t_s - first.t_s,
            wall,
            cpu,
        )


def naive_run(port: str, n: int) -> Run:
    """One ``readline()`` per line, parse, count gaps: what a first script would do."""
    with serial.Serial(port, p.BAUD, timeout=1.0) as ser:
        ser.reset_input_buffer()
        ser.write(p.encode_command("STREAM", RATE_HZ))
        got, drops, corrupt, disorder = 0, 0, 0, 0
        first: Sample | None = None
        last: Sample | None = None
        cpu0 = wall0 = 0.0
        keepalive_at = 0.0
        while got < n:
            line = ser.readline()
            if not line:
                raise RuntimeError("the stand stopped streaming")
            try:
                msg = p.parse_line(line.rstrip(b"\n"))
            except p.LineError:
                corrupt += 1
                continue
            if not isinstance(msg, Sample):
                continue
            if last is not None:
                gap = (msg.seq - last.seq) % 2**32
                if gap == 0 or gap >= 2**31:
                    disorder += 1
                    continue
                drops += gap - 1
            if first is None:
                first = msg
                cpu0, wall0 = time.process_time(), time.perf_counter()
            last = msg
            got += 1
            if msg.t_s >= keepalive_at:  # feed the watchdog like the driver does
                ser.write(p.encode_command("PING"))
                keepalive_at = msg.t_s + 0.25
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        ser.write(p.encode_command("STREAM", 0))
    assert first is not None and last is not None
    return Run("naive `readline()` loop", got, drops, corrupt, disorder, 0, last.t_s - first.t_s, wall, cpu)


def parse_cost_us(lines: int = 100_000) -> float:
    """Microseconds to parse one sample line (CRC-8 in Python + fields)."""
    line = p.encode_sample(Sample(123456, 123456789, 1500, 7.612, 0.1218, 24.883, 7.658, 15488, 35.2, 1))[:-1]
    t0 = time.perf_counter()
    for _ in range(lines):
        p.parse_line(line)
    return 1e6 * (time.perf_counter() - t0) / lines


def main(seconds: float = 60.0, write: bool = True) -> list[Run]:
    n = int(seconds * RATE_HZ)
    with tempfile.TemporaryDirectory() as tmp:
        link = Path(tmp) / "stand"
        sim = start_sim(link)
        try:
            print(f"streaming {n:,} samples at {RATE_HZ} Hz through the driver ...", flush=True)
            driver = driver_run(str(link), n)
            print("... and through a naive readline() loop ...", flush=True)
            naive = naive_run(str(link), n)
        finally:
            sim.terminate()
            sim.wait(timeout=10)
    parse_us = parse_cost_us()
    runs = [driver, naive]
    verdict = (
        "Target met: no drops through the driver."
        if driver.drops == 0 and driver.samples >= n
        else f"Target NOT met: {driver.drops} drops through the driver over {driver.samples:,} samples."
    )
    table = md_table(HEADER, [r.row() for r in runs])
    print(table)
    print(f"parse one sample line: {parse_us:.1f} us")
    body = f"""The simulated stand in its own process streams {RATE_HZ} samples/s in real time (sim clock =
wall clock, `time_scale` 1) over a pty; {n:,} samples ({seconds:g} s) go through each path, one after
the other, on the same stand. Target: no drops over 60 s at {RATE_HZ} Hz.

{table}

{verdict} The driver needs {naive.cpu_s / driver.cpu_s:.1f}x less host CPU per sample than the naive
loop: its reader thread takes whatever has arrived in one `read()`, while `readline()` (inherited
from `io.IOBase`) calls `read(1)` once per byte.

Drops are gaps in the stand's sequence numbers (including lines the stand dropped because its
transmit buffer was full while the host was not reading). Host CPU counts every thread of the
benchmark process (the driver's reader thread included), not the simulated stand's process.
Parsing one sample line (CRC-8 in Python, 11 fields) costs {parse_us:.1f} us. A pty does not limit
the byte rate; on the real 1 Mbaud link a 500 Hz stream uses 34 % of the line (worst case 41 %,
see docs/stand-protocol.md).

`python -m benchmarks.bench_stand` reproduces this (about {2 * seconds + 10:.0f} s)."""
    if write:
        write_section("stand", f"Thrust stand driver: {RATE_HZ} Hz streaming", body)
    return runs


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=60.0, help="samples per path / 1000")
    args = ap.parse_args()
    main(args.seconds, write=args.seconds >= 60.0)
