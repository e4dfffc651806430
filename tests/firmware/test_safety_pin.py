"""The firmware's own safety, measured on the emulated ESC pin in emulated time.

The harness times every ESC pulse on OC1A in emulated cycles (``AvrStand.esc_log``) and every
command line's arrival at the UART (``line_times_s``); the physics it served is logged too. The
host here is a raw link that stays silent or lies, as a hung or broken program would: whatever
cuts the motor is the firmware's doing (docs/stand-protocol.md, Behaviour the host relies on).
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest

from bench.devices.stand import protocol as p
from bench.sim.stand.avr import AvrStand, FirmwareBuild, start_avr_stand
from tests.firmware.link import Link

ESC_FRAME_S = 0.0025  # 400 Hz: a new width starts with the next frame
RATE_HZ = 200  # the stream these cases run, one sample = 5 ms
#: figures for the report (pytest -s prints them)
FIGURES: dict[str, float] = {}


#: command lines written to the module's board by links already closed
_LINES_BEFORE = {"n": 0}


@pytest.fixture(scope="module")
def board(built_firmware: FirmwareBuild) -> Iterator[AvrStand]:
    _LINES_BEFORE["n"] = 0
    with start_avr_stand(seed=5) as b:
        yield b


@pytest.fixture
def link(board: AvrStand) -> Iterator[Link]:
    link = Link(board.port_path, "avr")
    try:
        for cmd in (("STREAM", 0), ("THR", 1000), ("CLR",), ("WDT", 1000), ("LIM", "THR_MAX", "2000")):
            link.ask(*cmd)
        for name in ("CUR_MAX", "THRUST_MAX", "TEMP_MAX"):
            link.ask("LIM", name, f"{p.STAND_LIMIT_BOOT[name]:g}")
        yield link
        link.ask("STREAM", 0)
    finally:  # counted even when the board did not answer, so the next test's lines keep their place
        link.close()
        _LINES_BEFORE["n"] += link.newlines_sent


def wait_pin(board: AvrStand, width_us: float, after_s: float, timeout_s: float = 5.0) -> float:
    """Emulated time of the first pulse of ``width_us`` starting after ``after_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for t, w in list(board.esc_log):
            if t > after_s and abs(w - width_us) < 1.0:
                return t
        time.sleep(0.01)
    raise AssertionError(f"no {width_us} us pulse after {after_s:.4f} s: {board.esc_log[-5:]}")


def ask_timed(link: Link, board: AvrStand, name: str, *args: object) -> tuple[p.Reply, float]:
    """The reply to the command and the emulated time its line reached the UART.

    The harness reports each line's time on its own channel ("L <t_us>" per '\n', in order), and
    that report may be read after the reply has come back over the pty, for this line or an earlier
    one. So neither the last report nor the count before asking names this line: its place does,
    the number of lines written to the board so far."""
    reply = link.ask(name, *args)
    line_no = _LINES_BEFORE["n"] + link.newlines_sent  # 1-based: this command's line
    deadline = time.monotonic() + 5.0
    while len(board.line_times_s) < line_no:
        assert time.monotonic() < deadline, f"the harness never reported the line of {name}"
        time.sleep(0.001)
    return reply, board.line_times_s[line_no - 1]


def spin(link: Link, board: AvrStand, throttle_us: int) -> float:
    """Run the motor at ``throttle_us`` once the pin carries it; the emulated time the command arrived."""
    reply, asked_s = ask_timed(link, board, "THR", throttle_us)
    assert reply.ok
    wait_pin(board, throttle_us, asked_s)
    return asked_s


def test_a_silent_host_is_cut_by_the_watchdog_within_one_period(link: Link, board: AvrStand) -> None:
    period_s = 0.2
    assert link.ask("WDT", round(period_s * 1000)).ok
    last_command_s = spin(link, board, 1400)
    heard = link.lines(3 * period_s)  # the host hangs
    cut_s = wait_pin(board, 1000, last_command_s)
    FIGURES["watchdog fall after the last command, s (period 0.2)"] = cut_s - last_command_s
    assert period_s < cut_s - last_command_s <= period_s + 0.001 + ESC_FRAME_S  # 1 ms tick + a frame
    assert board.esc_width_at(cut_s - 1e-4) == 1400  # not before: the host was within its rights
    assert any(isinstance(m, p.Event) and m.kind == "WDT" for m in map(p.parse_line, heard))


def test_estop_drops_the_pulse_at_once(link: Link, board: AvrStand) -> None:
    spin(link, board, 1500)
    reply, estop_s = ask_timed(link, board, "ESTOP")
    assert reply.ok
    cut_s = wait_pin(board, 1000, estop_s)
    FIGURES["ESTOP to the first 1000 us pulse, s"] = cut_s - estop_s
    # the very next frame once the line is in: 9 bytes at 1 Mbaud and at most one 1 ms tick's work
    assert cut_s - estop_s <= ESC_FRAME_S + 0.0006
    assert not link.ask("THR", 1300).ok  # latched
    link.lines(0.05)
    assert board.esc_width_at(board.sim_time_s) == 1000


@pytest.mark.parametrize(
    ("limit", "value", "reading", "throttle_us"),
    [
        ("CUR_MAX", "3", "current_a", 1500),  # ~7 A at 1500 us
        ("THRUST_MAX", "2", "thrust_n", 1500),  # ~7.6 N
        ("TEMP_MAX", "24", "motor_temp_c", 1200),  # the motor is at 25 degC already
    ],
)
def test_a_limit_cuts_within_one_sample_and_latches_until_clr(
    link: Link, board: AvrStand, limit: str, value: str, reading: str, throttle_us: int
) -> None:
    deadline = time.monotonic() + 5.0
    while not link.ask("TARE").ok:  # busy until the rotor has stood still a while
        assert time.monotonic() < deadline
        link.lines(0.05)
    assert link.ask("LIM", limit, value).ok
    assert link.ask("STREAM", RATE_HZ).ok
    reply, start_s = ask_timed(link, board, "THR", throttle_us)
    assert reply.ok
    samples = list(link.samples)
    deadline = time.monotonic() + 5.0
    while not any(s.flags & p.FLAG_FAULT for s in samples):  # the stand latched its limit
        assert time.monotonic() < deadline, f"{limit} never tripped"
        for m in map(p.parse_line, link.lines(0.05)):
            (samples if isinstance(m, p.Sample) else link.events).append(m)  # type: ignore[arg-type]
    samples.sort(key=lambda s: s.seq)
    latched = next(s for s in samples if s.flags & p.FLAG_FAULT)
    over = [s for s in samples if s.t_s >= start_s and getattr(s, reading) > float(value)]
    # no sample breaks the limit before the latch: the first that does already reports the cut
    # (the stand checks every millisecond, so it may cut between two samples, before any shows it)
    first = over[0] if over and over[0].seq <= latched.seq else latched
    assert first.throttle_us == 1000 and first.flags & p.FLAG_FAULT, first
    events = [e for e in link.events if isinstance(e, p.Event) and e.kind == "LIM"]
    assert events and events[-1].fields[0] == limit and float(events[-1].fields[1]) > float(value)
    # ... and the pin carries 1000 us within one sample period of it: the first 1000 us pulse after
    # the last wider one (none wider: the cut came before the ESC frame that would have carried it)
    pin = [(t, w) for t, w in list(board.esc_log) if t > start_s - ESC_FRAME_S]
    ran = [t for t, w in pin if w > 1001]
    cut_s = next(t for t, w in pin if t > ran[-1] and w <= 1001) if ran else start_s
    FIGURES[f"{limit}: first over-limit sample to 1000 us on the pin, s"] = cut_s - first.t_s
    assert cut_s - first.t_s <= 1.0 / RATE_HZ, (pin, start_s, first)
    # the physics' first over-limit value to the pin: the sensor's own delay plus one frame
    crossed_s = next(
        (t for t, v in list(board.physics_log) if t > start_s and v[reading] - _zero(reading) > float(value)), cut_s
    )
    FIGURES[f"{limit}: physics over the limit to 1000 us on the pin, s"] = cut_s - crossed_s
    assert link.ask("THR", throttle_us).code == p.ERR_LATCHED
    assert link.ask("CLR").ok
    assert link.ask("LIM", limit, f"{p.STAND_LIMIT_BOOT[limit]:g}").ok
    assert link.ask("THR", 1100).ok  # cleared: the motor may run again


def _zero(reading: str) -> float:
    """The physics serves the load cell untared (the board tares it): its zero at rest."""
    return 0.35 if reading == "thrust_n" else 0.0


def test_thr_beyond_thr_max_never_reaches_the_pin(link: Link, board: AvrStand) -> None:
    assert link.ask("LIM", "THR_MAX", "1500").ok
    spin(link, board, 1450)
    reply, asked_s = ask_timed(link, board, "THR", 1600)
    assert reply.code == p.ERR_RANGE
    link.lines(0.05)
    assert all(w <= 1500 for t, w in board.esc_log if t >= asked_s)
    assert board.esc_width_at(board.sim_time_s) == 1450


def test_report_the_figures() -> None:
    for name, value in FIGURES.items():
        print(f"{name}: {value * 1e3:.3f} ms")
