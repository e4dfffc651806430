"""The thin shell around the decision object: MAVLink in and out, the arm servos, the records.

::

    bench companion --vehicle udpin://127.0.0.1:14541 --arms serial:///tmp/dxl?baud=1000000 --record c.mcap

Loop (:data:`LOOP_PERIOD_S`): drain MAVLink (:class:`~bench.devices.vehicle.companion_link.CompanionLink`),
read the arms' last poll (the Dynamixel driver polls at :data:`ARMS_POLL_HZ` on its own thread), run
:meth:`Companion.step`, then do what it says — arm goals through the driver (its travel clamp; the
servos' profile velocity is the speed limit), holds, parameter pushes — and record everything:
``/companion/estimate``, ``/companion/morphology``, ``/companion/params`` (each push and its echo),
``/log``, and through the driver (opened with the same recorder) ``/arms/command`` and ``/arms/state``.

Faults never end the loop with a traceback: a servo fault holds the arms (the decision object
says so); a lost MAVLink link holds the arms where they are until the heartbeat returns; an arm
command the driver refuses is logged and the arms hold.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from google.protobuf.message import Message

from bench.companion.decision import Companion, Step
from bench.companion.messages import (
    INFO,
    LOG_TOPIC,
    PARAMS_TOPIC,
    WARNING,
    log_message,
    param_message,
    step_messages,
)
from bench.companion.samples import ArmsSample
from bench.devices.arms.base import ArmSet
from bench.devices.vehicle.companion_link import CompanionLink
from bench.errors import BenchError
from bench.telemetry import messages as m
from bench.telemetry.recorder import Recorder

log = logging.getLogger("bench.companion")

LOOP_PERIOD_S = 0.01
ARMS_POLL_HZ = 25.0


@dataclass
class ShellStats:
    """What a run did (for the command's summary and the tests)."""

    flight_samples: int = 0
    estimates: int = 0
    decisions: int = 0
    moves: int = 0
    pushes: int = 0
    confirmed: int = 0
    failed_pushes: int = 0
    holds: int = 0
    link_losses: int = 0
    log: list[str] = field(default_factory=list)


class CompanionShell:
    """Runs a :class:`Companion` over a :class:`CompanionLink` and (unless ``fixed``) an :class:`ArmSet`."""

    def __init__(
        self,
        companion: Companion,
        link: CompanionLink,
        arms: ArmSet | None,
        *,
        recorder: Recorder | None = None,
        clock: Callable[[], float] = time.monotonic,
        echo: Callable[[str], None] | None = None,
        notes: Sequence[str] = (),
    ) -> None:
        if arms is None and companion.mode != "fixed":
            raise ValueError(f"mode {companion.mode} needs the arm servos")
        self.companion = companion
        self.link = link
        self.arms = arms
        self.recorder = recorder
        self.stats = ShellStats()
        self._clock = clock
        self._echo = echo
        self._stop = threading.Event()
        self._link_was_alive = True
        self._frozen: str | None = None
        self._held_frozen = False
        #: said once when the loop starts (e.g. the mode the firmware allows instead of the one asked)
        self.notes = list(notes)

    def stop(self) -> None:
        """Ask the loop to end (thread-safe; from a signal handler too)."""
        self._stop.set()

    def freeze(self, reason: str) -> None:
        """E-stop: from the next pass on the arms hold where they are and are moved no more, and no
        parameter is pushed (thread-safe, returns at once; the loop's own thread holds the arms)."""
        self._frozen = self._frozen or reason

    def run(self, duration_s: float | None = None) -> ShellStats:
        """Loop until :meth:`stop` (or ``duration_s``); the arms hold where they are at the end."""
        end = None if duration_s is None else self._clock() + duration_s
        if self.arms is not None:
            self.arms.torque_on()  # the driver first sets each goal to the present position: nothing jumps
            self.arms.start_polling(ARMS_POLL_HZ)
        c = self.companion
        self._say(f"companion running: mode {c.mode} against the {c.firmware} firmware", level=INFO)
        for note in self.notes:
            self._say(note)
        try:
            while not self._stop.is_set() and (end is None or self._clock() < end):
                self.tick()
                self._stop.wait(LOOP_PERIOD_S)
        finally:
            if self.arms is not None:
                self.arms.stop_polling()
        return self.stats

    def tick(self) -> None:
        """One pass of the loop."""
        c = self.companion
        sample = self.link.poll()
        if sample is not None:
            c.on_flight(sample)
            self.stats.flight_samples += 1
        alive = self.link.alive
        if alive != self._link_was_alive:
            self._link_was_alive = alive
            if not alive:
                self.stats.link_losses += 1
                self._say("MAVLink link lost (no heartbeat): holding the arms, pushing nothing")
            else:
                self._say("MAVLink link back", level=INFO)
        c.on_link(alive)
        if self.arms is not None:
            st = self.arms.state()
            arm_of = {s.servo_id: s.arm for s in st.servos}
            faulted = tuple(sorted({arm_of.get(f.servo_id, 0) for f in st.faults}))
            th = st.theta_meas_rad
            c.on_arms(ArmsSample(self._clock(), (th[0], th[1], th[2], th[3]), st.moving, faulted))
        self._do(c.step(self._clock()))
        for name, value, result in self.link.take_echoes():
            if result == "ok":
                c.confirmed({name: value})
                self.stats.confirmed += 1
            else:
                self.stats.failed_pushes += 1
                self._say(f"parameter {name} = {value:g}: {result}")
            self._write(PARAMS_TOPIC, param_message(name, value, result, time.time_ns()))

    def _do(self, step: Step) -> None:
        for topic, msg in step_messages(step, time.time_ns(), "sent"):
            self._write(topic, msg)
        if step.estimate is not None:
            self.stats.estimates += 1
        if step.decision is not None:
            self.stats.decisions += 1
            if step.decision.move:
                self._say(f"morphing: {step.decision.reason}", level=INFO)
        for text in step.log:
            self._say(text)
        if self._frozen is not None:
            if not self._held_frozen:
                self._held_frozen = True
                self._say(f"arms frozen ({self._frozen}): holding, no more moves or pushes")
                if self.arms is not None:
                    self._move(dataclasses.replace(step, hold=True))
            return
        if self.arms is not None and (step.hold or step.move_rad is not None):
            self._move(step)
        if step.push:
            dropped = self.link.set_params(step.push)  # never a name the flight controller did not list
            self.stats.pushes += len(step.push) - len(dropped)
            if dropped:
                self._say(f"not sent (the flight controller does not list them): {', '.join(dropped)}")

    def _move(self, step: Step) -> None:
        assert self.arms is not None
        try:
            if step.hold:
                self.stats.holds += 1
                self.arms.hold()
                return
            assert step.move_rad is not None
            self.arms.move(step.move_rad)  # the driver records /arms/command and /arms/state
            self.stats.moves += 1
        except BenchError as exc:
            self._say(f"arm command not carried out ({exc}); the arms hold")

    def _say(self, text: str, level: m.Log.Level.ValueType = WARNING) -> None:
        self.stats.log.append(text)
        if self._echo is not None:
            self._echo(text)
            log.info(text)  # shown by the echo already: not again through logging's last resort
        else:
            (log.info if level == INFO else log.warning)(text)
        self._write(LOG_TOPIC, log_message(text, time.time_ns(), level))

    def _write(self, topic: str, msg: Message) -> None:
        if self.recorder is None:
            return
        try:
            self.recorder.write(topic, msg)
        except Exception:
            log.exception("recording %s failed", topic)
