"""The simulated thrust stand behind a pty: its thread, its clock and the lines it sends.

::

    sim = start_sim_stand(seed=1, gamma=8.9, time_scale=20)   # sim clock 20x faster than wall
    stand = SerialStand(sim.port_path)                          # the real pyserial driver
    ...
    sim.close()

:class:`SimStand` serves the stand protocol on the master side of a pty from its own thread: it
steps the :mod:`~bench.sim.stand.physics`, lets the :mod:`~bench.sim.stand.firmware` answer
commands and watch each sample, streams the samples at 1..500 Hz, and applies the line faults
of :mod:`~bench.sim.stand.faults` (corrupt / dropped / garbage lines, a hang, an unplugged
cable). The sim's clock runs ``time_scale`` times faster than wall time (slower when the machine
starves its thread: it never bursts to catch up); every timestamp it sends is sim time.
``bench stand sim --link PATH`` runs one in its own process.
"""

from __future__ import annotations

import os
import random
import select
import threading
import time
from dataclasses import replace
from pathlib import Path

from bench.devices.stand import protocol as p
from bench.devices.stand.base import Sample
from bench.sim.pty_link import PtyLink
from bench.sim.stand.constants import StandSimParams
from bench.sim.stand.faults import SimFault
from bench.sim.stand.firmware import Firmware
from bench.sim.stand.physics import StandPhysics

#: the sim's transmit buffer: sample lines beyond it are dropped (a UART TX overflow)
TX_BUFFER_BYTES = 32 * 1024
#: physics step while not streaming, s
IDLE_STEP_S = 0.01
#: when the sim thread falls this far (wall s) behind its schedule, its clock slows instead of
#: catching up in a burst (the host, starved alike, could not have fed the watchdog meanwhile)
MAX_LAG_S = 0.1


class SimStand:
    """A simulated stand serving the line protocol on the master side of a pty (its own thread)."""

    def __init__(
        self,
        *,
        seed: int = 0,
        params: StandSimParams | None = None,
        time_scale: float = 1.0,
        faults: tuple[SimFault, ...] | list[SimFault] = (),
        link_path: str | Path | None = None,
    ) -> None:
        if not time_scale > 0:
            raise ValueError(f"time_scale must be > 0, got {time_scale}")
        self.seed, self.time_scale = seed, float(time_scale)
        self.params = params or StandSimParams()
        self.physics = StandPhysics(self.params, seed)
        for fault in faults:
            self.physics.add_fault(fault)
        self.fw = Firmware(serial=self.serial)
        self._rng = random.Random(seed + 7919)
        self._pty = PtyLink(link_path)
        self._master = self._pty.master
        self.port_path, self.link_path = self._pty.port_path, self._pty.link_path
        self._out = bytearray()
        self._in = bytearray()
        self._discarding = False  # inside an over-long line, until its '\n'
        self._lock = threading.Lock()  # guards fw + physics against inject()/stats readers
        self._stop = threading.Event()
        self._closed = False
        self._closed_fds = False
        #: counters for tests: lines the sim dropped for TX overflow, commands by name, events sent
        self.tx_overflow = 0
        self.commands: dict[str, int] = {}
        self.events: list[tuple[float, str]] = []
        self._thread = threading.Thread(target=self._run, name=f"sim-stand:{self.port_path}", daemon=True)
        self._thread.start()

    # --- public ------------------------------------------------------------------------
    @property
    def sim_time_s(self) -> float:
        """The stand's clock, s."""
        return self.physics.t_s

    @property
    def serial(self) -> str:
        return f"SIM-{self.seed}"

    @property
    def estop_times_s(self) -> list[float]:
        """Stand time at which each ESTOP command arrived."""
        return self.fw.estop_times_s

    @property
    def running(self) -> bool:
        """True until the sim is closed or unplugged."""
        return self._thread.is_alive()

    def inject(self, fault: SimFault) -> None:
        """Add a fault while running (its ``at_s`` counts from the stand's boot)."""
        with self._lock:
            self.physics.add_fault(fault)

    def close(self) -> None:
        """Stop the thread, close the pty (the host then sees the port vanish), remove the link."""
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout=5.0)
        self._close_fds()

    def __enter__(self) -> SimStand:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- the loop ------------------------------------------------------------------------
    def _dt_s(self) -> float:
        return 1.0 / self.fw.rate_hz if self.fw.rate_hz else IDLE_STEP_S

    def _run(self) -> None:
        wall0, sim0 = time.perf_counter(), 0.0
        rate = self.fw.rate_hz
        try:
            while not self._stop.is_set():
                if self.fw.rate_hz != rate:  # re-anchor the pacing at a new step size
                    rate, wall0, sim0 = self.fw.rate_hz, time.perf_counter(), self.physics.t_s
                due_s = sim0 + (time.perf_counter() - wall0) * self.time_scale
                if due_s - self.physics.t_s > MAX_LAG_S * self.time_scale:  # starved: slow the clock, no burst
                    wall0, sim0 = time.perf_counter(), self.physics.t_s
                    due_s = sim0
                n = 0
                while self.physics.t_s + self._dt_s() <= due_s + 1e-12 and n < 256 and not self._stop.is_set():
                    with self._lock:
                        self._tick()
                    n += 1
                    if n % 8 == 0:  # stay responsive to commands while catching up
                        self._service(0.0)
                    if self.fw.rate_hz != rate:
                        break
                if self._stop.is_set():
                    break
                wait = max(0.0, (self.physics.t_s + self._dt_s() - due_s) / self.time_scale)
                self._service(min(wait, 0.05))
        except _Unplugged:
            self._close_fds()
        except OSError:  # the host side is gone for good
            self._close_fds()

    def _service(self, timeout_s: float) -> None:
        """Wait up to ``timeout_s`` for input or output room; handle commands, flush output."""
        if self._closed_fds:
            return
        wlist = [self._master] if self._out else []
        readable, _writable, _ = select.select([self._master], wlist, [], timeout_s)
        if readable and not self._hung():
            try:
                data = os.read(self._master, 4096)
            except BlockingIOError:
                data = b""
            self._in += data
            self._handle_input()
        if self._out:
            try:
                sent = os.write(self._master, self._out)
                del self._out[:sent]
            except BlockingIOError:
                pass

    def _close_fds(self) -> None:
        if self._closed_fds:
            return
        self._closed_fds = True
        self._pty.close()

    def _hung(self) -> bool:
        return bool(self.physics.active_faults("hang", self.fw.throttle_us))

    # --- one physics tick ------------------------------------------------------------
    def _tick(self) -> None:
        fw, ph = self.fw, self.physics
        dt = self._dt_s()
        ph.step(dt, fw.throttle_us)
        if ph.active_faults("unplug", fw.throttle_us):
            raise _Unplugged
        values = fw.calibrated(ph.read(fw.throttle_us))
        t_us = round(ph.t_s * 1e6)
        for kind, fields in fw.supervise(ph.t_s, values):
            self._event(t_us, kind, *fields)
        if not fw.rate_hz:
            return
        sample = Sample(
            fw.seq,
            t_us,
            fw.throttle_us,
            values["thrust_n"],
            values["torque_n_m"],
            values["voltage_v"],
            values["current_a"],
            round(values["rpm"]),
            values["motor_temp_c"],
            fw.flags | p.FLAGS_FRESH,  # every reading is measured anew for every sample here
        )
        fw.seq = (fw.seq + 1) % 2**32
        if self._hung() or self._chance("drop"):
            return
        if len(self._out) > TX_BUFFER_BYTES:
            self.tx_overflow += 1
            return
        line = p.encode_sample(sample)
        if self._chance("corrupt"):
            i = self._rng.randrange(len(line) - 1)
            line = line[:i] + bytes([self._rng.randrange(32, 127)]) + line[i + 1 :]
        if self._chance("garbage"):
            self._out += bytes(self._rng.randrange(256) for _ in range(self._rng.randrange(1, 40)))
        self._out += line

    def _chance(self, kind: str) -> bool:
        probability = sum(f.fault.magnitude for f in self.physics.active_faults(kind, self.fw.throttle_us))
        return probability > 0 and self._rng.random() < probability

    def _event(self, t_us: int, kind: str, *fields: object) -> None:
        self.events.append((t_us * 1e-6, kind))
        self._out += p.encode_event(t_us, kind, *fields)

    # --- commands ------------------------------------------------------------------------
    def _handle_input(self) -> None:
        """Split the input into lines as the firmware does: an over-long line (more than
        ``MAX_LINE_BYTES`` before its ``\n``, a ``\r`` aside) is discarded up to its ``\n`` and
        answered once, ``ERR,?,1,line too long``."""
        while True:
            end = self._in.find(b"\n")
            if end < 0:
                if len(self._in) > p.MAX_LINE_BYTES:  # keep one byte more than a line may hold
                    self._discarding = True
                    del self._in[: len(self._in) - 1]
                return
            line = bytes(self._in[:end])
            del self._in[: end + 1]
            if line.endswith(b"\r"):
                line = line[:-1]
            if self._discarding or len(line) >= p.MAX_LINE_BYTES:
                self._discarding = False
                self._out += p.encode_err("?", p.ERR_CHECKSUM, "line too long")
                continue
            with self._lock:
                self._out += self._command(line)

    def _command(self, line: bytes) -> bytes:
        try:
            cmd = p.parse_command(line)
            if not p.printable(line):
                raise p.LineError("not printable")
        except p.LineError:
            return p.encode_err("?", p.ERR_CHECKSUM, "checksum")
        self.commands[cmd.name] = self.commands.get(cmd.name, 0) + 1
        return self.fw.execute(cmd, self.physics)


class _Unplugged(Exception):
    """The ``unplug`` fault fired."""


#: the simulated ESC's idle draw unless told otherwise, W
IDLE_W_DEFAULT = 3.0


def start_sim_stand(
    link_path: str | Path | None = None,
    *,
    seed: int = 0,
    gamma: float = 8.9,
    idle_w: float = IDLE_W_DEFAULT,
    time_scale: float = 1.0,
    faults: tuple[SimFault, ...] | list[SimFault] = (),
    params: StandSimParams | None = None,
) -> SimStand:
    """Start a simulated stand on a new pty; ``.port_path`` is its device (``link_path`` a symlink to it).

    :param gamma: the rotor's true gamma, W/N^1.5 (eq 3) — what a calibration should recover.
    :param idle_w: the ESC's idle draw, W.
    :param time_scale: the sim clock runs this many times faster than wall time.
    """
    base = params or StandSimParams()
    return SimStand(
        seed=seed,
        params=replace(base, gamma_w_per_n1_5=gamma, idle_w=idle_w),
        time_scale=time_scale,
        faults=faults,
        link_path=link_path,
    )
