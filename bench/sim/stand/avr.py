"""The stand's real firmware on an emulated board: the flashed image in simavr, fed by the one physics.

::

    board = start_avr_stand(seed=1, gamma=8.9, time_scale=4)   # firmware/stand/build/stand.hex
    stand = SerialStand(board.port_path)                        # the same pyserial driver
    ...
    board.close()

:class:`AvrStand` starts ``stand_harness`` (``firmware/stand/harness/``), a C program on libsimavr
that runs ``stand.hex`` on an emulated ATmega2560 and serves its UART0 on a pty made here. The
harness plays the board's parts on the MCU's pins (HX711s, analog sensors, tach, the ESC input);
the values those parts measure come from :class:`~bench.sim.stand.physics.StandPhysics` -- the
same model the Python twin (:mod:`~bench.sim.stand.server`) runs -- stepped here on every
physics request the harness sends over its stdin/stdout pipe, with the ESC pulse width the
harness measured on the pin as the motor's input. So the motor, prop, supply and sensors are
modelled once, in Python; the firmware, its protocol and its safety are the C code that a
real stand runs. The physical faults of :mod:`~bench.sim.stand.faults` (noise bursts, a stuck
reading, over-current) act in that physics; the line faults of the Python twin do not exist here.

The image and the harness are found in ``$BENCH_STAND_FIRMWARE``, else in
``firmware/stand/build`` of the project folder; ``make firmware`` builds them.
"""

from __future__ import annotations

import contextlib
import math
import os
import subprocess
import threading
from collections import deque
from dataclasses import dataclass, replace
from pathlib import Path

from bench import project
from bench.devices.stand.base import THROTTLE_MIN_US
from bench.errors import DeviceError, UserError
from bench.sim.pty_link import PtyLink
from bench.sim.stand.constants import StandSimParams
from bench.sim.stand.faults import SimFault
from bench.sim.stand.physics import StandPhysics

FIRMWARE_ENV = "BENCH_STAND_FIRMWARE"
HEX_NAME = "stand.hex"
HARNESS_NAME = "stand_harness"
#: the physics is stepped every this much emulated time (the HX711s convert every 12.5 ms)
PHYSICS_PERIOD_US = 2500
#: the fault kinds the emulated board takes: those of the physics (the line faults are the Python twin's)
PHYSICAL_FAULTS = ("noise_burst", "stuck", "overcurrent")
START_TIMEOUT_S = 10.0


class FirmwareNotBuilt(UserError):
    """The stand firmware image or the emulator harness is missing."""


@dataclass(frozen=True)
class FirmwareBuild:
    """Where the flashed image and the emulator harness are."""

    hex_path: Path
    harness_path: Path
    elf_path: Path


def firmware_build() -> FirmwareBuild:
    """The built image and harness (``FirmwareNotBuilt``, one line saying to run make, if absent)."""
    folder = os.environ.get(FIRMWARE_ENV)
    root = Path(folder) if folder else project.current().root / "firmware" / "stand" / "build"
    build = FirmwareBuild(root / HEX_NAME, root / HARNESS_NAME, root / "stand.elf")
    if not build.hex_path.is_file() or not os.access(build.harness_path, os.X_OK):
        raise FirmwareNotBuilt(
            f"the stand firmware is not built ({root} has no {HEX_NAME} and {HARNESS_NAME}): run `make firmware` "
            "in the bench checkout (it installs gcc-avr, avr-libc, simavr, libsimavr-dev), "
            f"or point ${FIRMWARE_ENV} at its build folder",
            field="firmware",
        )
    return build


class AvrStand:
    """The emulated stand board behind a pty (see the module docstring)."""

    def __init__(
        self,
        *,
        seed: int = 0,
        params: StandSimParams | None = None,
        time_scale: float = 1.0,
        faults: tuple[SimFault, ...] | list[SimFault] = (),
        link_path: str | Path | None = None,
        physics_period_us: int = PHYSICS_PERIOD_US,
    ) -> None:
        if not time_scale > 0:
            raise ValueError(f"time_scale must be > 0, got {time_scale}")
        for fault in faults:
            if fault.kind not in PHYSICAL_FAULTS:
                raise UserError(
                    f"fault {fault.kind!r}: the emulated board takes only {', '.join(PHYSICAL_FAULTS)}", field="fault"
                )
        build = firmware_build()
        self.seed, self.time_scale = seed, float(time_scale)
        self.params = params or StandSimParams()
        self.physics = StandPhysics(self.params, seed)
        for fault in faults:
            self.physics.add_fault(fault)
        self._lock = threading.Lock()
        #: the ESC pin: (emulated time of the pulse's rising edge, s, width in us) at every change
        self.esc_log: list[tuple[float, float]] = []
        #: emulated time at which each command line's '\n' reached the MCU's UART, s
        self.line_times_s: list[float] = []
        #: what the physics served, (emulated time s, readings), the last minute or so of it
        self.physics_log: deque[tuple[float, dict[str, float]]] = deque(maxlen=30_000)
        self._stderr: deque[str] = deque(maxlen=20)
        self._ready = threading.Event()
        self._closed = False
        self._pty = PtyLink(link_path)
        self.port_path, self.link_path = self._pty.port_path, self._pty.link_path
        try:
            self._proc = subprocess.Popen(
                [
                    str(build.harness_path),
                    str(build.hex_path),
                    "--uart-fd",
                    str(self._pty.master),
                    "--time-scale",
                    repr(self.time_scale),
                    "--physics-period-us",
                    str(physics_period_us),
                ],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                pass_fds=(self._pty.master,),
                bufsize=0,
            )
        except OSError as exc:
            self._pty.close()
            raise DeviceError(f"cannot start the emulated stand ({build.harness_path}): {exc}") from None
        self._thread = threading.Thread(target=self._serve, name=f"avr-stand:{self.port_path}", daemon=True)
        self._thread.start()
        threading.Thread(target=self._drain_stderr, name="avr-stand-stderr", daemon=True).start()
        if not self._ready.wait(START_TIMEOUT_S):
            self.close()
            raise DeviceError(f"the emulated stand did not start: {' / '.join(self._stderr) or 'no output'}")

    # --- public -------------------------------------------------------------------------
    @property
    def sim_time_s(self) -> float:
        """The emulated board's clock, s (as of the last physics step)."""
        return self.physics.t_s

    @property
    def running(self) -> bool:
        return self._proc.poll() is None and not self._closed

    def inject(self, fault: SimFault) -> None:
        """Add a physical fault while running (its ``at_s`` counts from the board's boot)."""
        if fault.kind not in PHYSICAL_FAULTS:
            raise UserError(f"fault {fault.kind!r}: the emulated board takes only {', '.join(PHYSICAL_FAULTS)}")
        with self._lock:
            self.physics.add_fault(fault)

    def esc_width_at(self, t_s: float) -> float:
        """The ESC pulse width (us) the pin carried at emulated time ``t_s``."""
        width = math.nan
        for t, w in list(self.esc_log):
            if t > t_s:
                break
            width = w
        return width

    def close(self) -> None:
        """Switch the board off (the harness exits when its pipe closes), close the pty."""
        if self._closed:
            return
        self._closed = True
        for stream in (self._proc.stdin,):
            with contextlib.suppress(OSError):
                if stream is not None:
                    stream.close()
        try:
            self._proc.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait(timeout=2.0)
        self._pty.close()

    def __enter__(self) -> AvrStand:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- the physics server ----------------------------------------------------------
    def _serve(self) -> None:
        out, back = self._proc.stdout, self._proc.stdin
        assert out is not None and back is not None
        ph = self.physics
        try:
            for raw in out:
                kind = raw[:1]
                if kind == b"P":  # step to t_us with the ESC at the measured width, read every sensor
                    _, t_text, esc_text = raw.split()
                    t_s = int(t_text) * 1e-6
                    esc_us = float(esc_text)
                    throttle = esc_us if esc_us >= THROTTLE_MIN_US else float(THROTTLE_MIN_US)  # 0: no signal
                    with self._lock:
                        if t_s > ph.t_s:
                            ph.step(t_s - ph.t_s, throttle)
                        v = ph.read(throttle)
                    self.physics_log.append((t_s, v))
                    back.write(
                        b"R %.6f %.7f %.5f %.5f %.3f %.4f\n"
                        % (
                            v["thrust_n"],
                            v["torque_n_m"],
                            v["voltage_v"],
                            v["current_a"],
                            v["rpm"],
                            v["motor_temp_c"],
                        )
                    )
                elif kind == b"W":
                    _, t_text, w_text = raw.split()
                    self.esc_log.append((int(t_text) * 1e-6, float(w_text)))
                elif kind == b"L":
                    self.line_times_s.append(int(raw.split()[1]) * 1e-6)
                elif raw.startswith(b"READY"):
                    self._ready.set()
        except (OSError, ValueError):
            pass  # the board was switched off

    def _drain_stderr(self) -> None:
        err = self._proc.stderr
        assert err is not None
        with contextlib.suppress(OSError, ValueError):
            for raw in err:
                self._stderr.append(raw.decode("ascii", "replace").strip())


def start_avr_stand(
    link_path: str | Path | None = None,
    *,
    seed: int = 0,
    gamma: float = 8.9,
    idle_w: float = 3.0,
    time_scale: float = 1.0,
    faults: tuple[SimFault, ...] | list[SimFault] = (),
    params: StandSimParams | None = None,
) -> AvrStand:
    """Start the emulated stand board on a new pty (``.port_path``), with the rotor's true ``gamma``."""
    base = params or StandSimParams()
    return AvrStand(
        seed=seed,
        params=replace(base, gamma_w_per_n1_5=gamma, idle_w=idle_w),
        time_scale=time_scale,
        faults=faults,
        link_path=link_path,
    )
