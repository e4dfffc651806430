"""The companion on the simulated bench, through the real links only.

The simulated autopilot runs in the test process (its truth is read from the simulator's objects,
only to score); the companion is ``bench companion`` in a process of its own, on its own MAVLink
endpoint and on the Dynamixel twin's pty; the flight script flies through MAVSDK (``VehicleLink``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from bench.devices.uri import free_udp_port
from bench.sim.attached import DxlBusDevice
from bench.sim.build import build_sim, sim_spec
from bench.sim.sitl import Sitl
from bench.telemetry.reader import open_recording
from bench.telemetry.recorder import Recorder
from bench.trials.recording import SnapshotDevice
from bench.trials.trial import TWIN_BUS_OPTIONS


@dataclasses.dataclass
class SimBench:
    sitl: Sitl
    dxl: DxlBusDevice
    script_url: str
    companion_url: str
    dxl_path: Path

    def truth(self):
        return self.sitl.vehicle.state


@contextlib.contextmanager
def sim_bench(tmp_path: Path, truth_record: Path | None = None, **options) -> Iterator[SimBench]:
    """The simulated vehicle with two MAVLink endpoints (script, companion) and the servo twin;
    with ``truth_record`` the simulator's own topics (``/sim/truth`` ...) are recorded there."""
    p_script, p_companion = free_udp_port(), free_udp_port()
    dxl = DxlBusDevice(tmp_path / "dxl")
    with contextlib.ExitStack() as stack:
        devices: list = [dxl]
        if truth_record is not None:
            rec = stack.enter_context(Recorder(truth_record))
            devices.append(SnapshotDevice(rec, 20.0))
        links = (f"udpout://127.0.0.1:{p_script}", f"udpout://127.0.0.1:{p_companion}")
        sitl = build_sim(sim_spec(links=links, **options), devices=devices).sitl
        assert sitl is not None
        stack.enter_context(sitl)
        yield SimBench(sitl, dxl, f"udpin://127.0.0.1:{p_script}", f"udpin://127.0.0.1:{p_companion}", dxl.link_path)


@contextlib.contextmanager
def companion_process(
    bench: SimBench, record: Path, mode: str = "adaptive", extra: tuple[str, ...] = ()
) -> Iterator[subprocess.Popen]:
    """``bench companion`` in its own process (``extra``: more flags); stopped with Ctrl-C (SIGINT) at the end.

    It stops within a second or so. One that is still running 15 s after Ctrl-C is hung: it is sent
    SIGABRT, which Python's fault handler (on in that process) answers with every thread's stack on
    stderr, and the test fails with them."""
    args = [sys.executable, "-m", "bench.cli", "companion", "--vehicle", bench.companion_url, "--mode", mode, *extra]
    if mode != "fixed":
        args += ["--arms", f"serial://{bench.dxl_path}?{TWIN_BUS_OPTIONS}"]
    env = {**os.environ, "PYTHONFAULTHANDLER": "1"}
    proc = subprocess.Popen(
        [*args, "--record", str(record)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    )
    try:
        line = proc.stdout.readline()
        assert line.startswith("companion ready"), proc.stderr.read() if proc.poll() is not None else line
        yield proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        try:
            proc.communicate(timeout=15)
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGABRT)
            try:
                _out, err = proc.communicate(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                _out, err = proc.communicate()
            hung = f"the companion did not stop within 15 s of Ctrl-C; its stderr:\n{err[-6000:]}"
            raise AssertionError(hung) from None


class TruthSampler:
    """Samples the simulator's truth at ``rate_hz`` on a thread (wall time, sim state); ``read``
    samples something else of the simulator instead."""

    def __init__(self, bench: SimBench, rate_hz: float = 20.0, read: Callable[[], object] | None = None) -> None:
        self.bench = bench
        self.read = read or bench.truth
        self.period_s = 1.0 / rate_hz
        self.samples: list[tuple[float, object]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            self.samples.append((time.time(), self.read()))
            self._stop.wait(self.period_s)

    def __enter__(self) -> TruthSampler:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(2.0)

    def between(self, t0: float, t1: float) -> list:
        return [s for t, s in self.samples if t0 <= t <= t1]


def topic(path: Path, name: str) -> list[tuple[float, object]]:
    """(wall time s, message) of one topic of a recording."""
    rec = open_recording(path)
    return [(entry[1] / 1e9, entry[-1]) for entry in rec.messages(topics=[name])]


def mean_thrusts(states: list) -> np.ndarray:
    return np.mean([s.rotor_thrust_n for s in states], axis=0)
