"""The pyserial stand driver against the simulated stand on a pty (no mocks: real pyserial, real pty)."""

from __future__ import annotations

import itertools
import os
import time
import tty
from collections.abc import Iterator

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bench.devices.stand import protocol as p
from bench.devices.stand.base import SafetyLimits, Sample
from bench.devices.stand.hw import SLEW_LEAD_S, SerialStand, send_estop
from bench.errors import DeviceError, DeviceTimeout, LinkLost, SafetyTrip, SpecError
from bench.sim.stand.faults import SimFault
from bench.sim.stand.server import SimStand, start_sim_stand


@pytest.fixture
def sim() -> Iterator[SimStand]:
    s = start_sim_stand(seed=5, time_scale=5.0)
    yield s
    s.close()


def samples_until(stand: SerialStand, t_s: float) -> list[Sample]:
    out = [stand.next_sample()]
    while out[-1].t_s < t_s:
        out.append(stand.next_sample())
    return out


def test_identify_tare_and_stream(sim: SimStand) -> None:
    with SerialStand(sim.port_path) as stand:
        assert stand.info.serial == "SIM-5" and stand.info.protocol_version == 1
        offsets = stand.tare()
        assert offsets.thrust_offset_n == pytest.approx(sim.params.thrust_zero_offset_n, abs=0.02)
        stand.start_stream(250)
        first = stand.next_sample()
        got = samples_until(stand, first.t_s + 0.5)
        seqs = [s.seq for s in got]
        assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
        assert {b.t_us - a.t_us for a, b in itertools.pairwise(got)} == {4000}  # 250 Hz on the stand's clock
        assert abs(sum(s.thrust_n for s in got) / len(got)) < 0.02  # tared
        assert stand.stats.drops == stand.stats.corrupt == stand.stats.out_of_order == 0


def test_throttle_is_slewed_on_stand_time(sim: SimStand) -> None:
    with SerialStand(sim.port_path, slew_us_per_s=500.0) as stand:
        stand.start_stream(200)
        stand.arm()
        t0 = stand.next_sample().t_s
        stand.set_throttle(1500, "test")
        got = samples_until(stand, t0 + 1.5)
        moving = [s for s in got if 1000 < s.throttle_us < 1500]
        reached = next(s for s in got if s.throttle_us == 1500)
        assert reached.t_s - moving[0].t_s <= 1.5  # 500 us at 500 us/s, later only if commands lag
        # never faster than 500 us/s over any stretch of stand time, give or take the ramp's lead
        # over the throttle the stand reports (SLEW_LEAD_S of slew, 50 us): a first command that lagged
        # more than the last ends the ramp sooner after it (0.965 s seen on a loaded machine)
        lead_us = 500.0 * SLEW_LEAD_S
        for a, b in itertools.combinations(got, 2):
            assert b.throttle_us - a.throttle_us <= 500.0 * (b.t_s - a.t_s) + lead_us + 1, (a, b)
        steps = [b.throttle_us - a.throttle_us for a, b in itertools.pairwise(got)]
        assert max(steps) <= 50 and min(steps) >= 0  # 10 us per 20 ms command; 0.1 s of slew if they bunch


def test_throttle_commands_are_checked() -> None:
    with start_sim_stand(seed=1) as sim, SerialStand(sim.port_path, limits=SafetyLimits(throttle_us_max=1800)) as st_:
        with pytest.raises(DeviceError, match="start the stream"):
            st_.set_throttle(1300)
        st_.start_stream(100)
        with pytest.raises(SpecError, match="throttle_us_max"):
            st_.set_throttle(1900)
        with pytest.raises(SpecError):
            st_.set_throttle(float("nan"))
        with pytest.raises(SpecError, match="rate_hz"):
            st_.start_stream(5000)


def test_over_current_trips_on_the_host_within_one_sample() -> None:
    # 37 A extra at >= 1600 us: beyond the host's 45 A, below the stand's 49.5 A backstop
    fault = SimFault("overcurrent", at_throttle_us=1600, magnitude=37.0)
    with (
        start_sim_stand(seed=2, time_scale=2.0, faults=[fault]) as sim,
        SerialStand(sim.port_path, limits=SafetyLimits(current_a_max=45.0), slew_us_per_s=2000) as stand,
    ):
        stand.start_stream(100)  # 10 ms of stand time = 5 ms of wall time per sample
        stand.arm()
        stand.set_throttle(1700, "into the fault")
        seen: list[Sample] = []
        with pytest.raises(SafetyTrip) as trip:
            for _ in range(500):
                seen.append(stand.next_sample())
        assert trip.value.limit == "current_a_max" and trip.value.value > 45.0
        assert stand.trip_seq == seen[-1].seq and seen[-1].current_a > 45.0
        assert all(s.current_a <= 45.0 for s in seen[:-1])
        after = stand.next_sample()
        assert after.seq == stand.trip_seq + 1 and after.throttle_us == 1000  # cut within one sample
        assert sim.estop_times_s and sim.fw.estop
        with pytest.raises(SafetyTrip):
            stand.set_throttle(1300)  # latched until arm()
        stand.arm()
        assert stand.set_throttle(1100) == 1100.0


def test_watchdog_cuts_the_motor_when_the_program_goes_quiet() -> None:
    with (
        start_sim_stand(seed=3) as sim,
        SerialStand(sim.port_path, slew_us_per_s=None, watchdog_s=0.3, consumer_timeout_s=0.15) as stand,
    ):
        stand.start_stream(100)
        stand.arm()
        stand.set_throttle(1300)
        samples_until(stand, stand.next_sample().t_s + 0.5)  # keepalives flow while we consume
        assert not sim.fw.watchdog and stand.stats.keepalives > 0
        time.sleep(0.8)  # the program "hangs": no calls, so no keepalives
        assert sim.fw.watchdog and sim.fw.throttle_us == 1000
        with pytest.raises(SafetyTrip) as trip:
            for _ in range(1000):
                stand.next_sample()
        assert trip.value.limit == "watchdog"


def test_leaving_the_block_on_an_exception_e_stops() -> None:
    with start_sim_stand(seed=4, time_scale=5.0) as sim:
        with pytest.raises(RuntimeError), SerialStand(sim.port_path, slew_us_per_s=None) as stand:
            stand.start_stream(100)
            stand.arm()
            stand.set_throttle(1500)
            samples_until(stand, stand.next_sample().t_s + 0.3)
            assert sim.fw.throttle_us == 1500
            raise RuntimeError("a bug in the trial script")
        deadline = time.monotonic() + 2
        while not sim.fw.estop and time.monotonic() < deadline:
            time.sleep(0.01)
        assert sim.fw.estop and sim.fw.throttle_us == 1000


def test_corrupt_dropped_and_garbage_lines_are_counted_and_skipped() -> None:
    faults = [
        SimFault("corrupt", magnitude=0.05),
        SimFault("drop", magnitude=0.05),
        SimFault("garbage", magnitude=0.05),
    ]
    with start_sim_stand(seed=6, time_scale=5.0, faults=faults) as sim, SerialStand(sim.port_path) as stand:
        stand.start_stream(500)
        got = [stand.next_sample() for _ in range(1500)]
        seqs = [s.seq for s in got]
        assert seqs == sorted(set(seqs))
        stats = stand.stats
        assert stats.corrupt > 20 and stats.drops > 50
        # every missing seq is a drop (a dropped line or a corrupted one)
        assert stats.samples + stats.drops >= seqs[-1] - seqs[0] + 1
        assert stand.identify().serial == "SIM-6"  # still talking


def test_out_of_order_and_duplicate_samples_are_skipped(sim: SimStand) -> None:
    with SerialStand(sim.port_path) as stand:
        old = Sample(5, 1, 1000, 0.0, 0.0, 25.0, 0.1, 0, 25.0, 0)
        stand.handle_line(p.encode_sample(Sample(10, 2, 1000, 0.0, 0.0, 25.0, 0.1, 0, 25.0, 0))[:-1])
        stand.handle_line(p.encode_sample(old)[:-1])
        stand.handle_line(p.encode_sample(Sample(10, 3, 1000, 0.0, 0.0, 25.0, 0.1, 0, 25.0, 0))[:-1])
        stand.handle_line(p.encode_sample(Sample(13, 4, 1000, 0.0, 0.0, 25.0, 0.1, 0, 25.0, 0))[:-1])
        assert stand.stats.out_of_order == 2 and stand.stats.drops == 2 and stand.stats.samples == 2
        assert [stand.next_sample().seq for _ in range(2)] == [10, 13]


def test_a_vanishing_port_ends_the_stream_with_link_lost_after_the_samples() -> None:
    with (
        start_sim_stand(seed=7, time_scale=5.0, faults=[SimFault("unplug", at_s=1.0)]) as sim,
        SerialStand(sim.port_path) as stand,
    ):
        stand.start_stream(200)
        got = []
        with pytest.raises(LinkLost):
            for _ in range(10_000):
                got.append(stand.next_sample())
        assert 100 <= len(got) <= 200 and got[-1].t_s <= 1.0  # what was measured is kept
        with pytest.raises(LinkLost):
            stand.set_throttle(1200)
        stand.estop()  # never raises, even with the port gone


@pytest.fixture(scope="module")
def fuzz_stand() -> Iterator[SerialStand]:
    """One sim + driver for all fuzz examples (opening one per example would be slow)."""
    with start_sim_stand(seed=9, time_scale=5.0) as sim, SerialStand(sim.port_path) as stand:
        yield stand


@settings(max_examples=150, deadline=None)
@given(
    lines=st.lists(
        st.one_of(
            st.binary(max_size=100),
            st.lists(
                st.sampled_from(
                    [
                        "S",
                        "OK",
                        "ERR",
                        "EV",
                        "WDT",
                        "LIM",
                        "CUR_MAX",
                        "THR",
                        "ID",
                        "1",
                        "-1",
                        "3.5",
                        "nan",
                        "1e999",
                        "FF",
                        "",
                        "?",
                    ]
                ),
                max_size=12,
            ).map(lambda f: p.frame(",".join(f))[:-1]),
        ),
        max_size=8,
    )
)
def test_fuzzed_lines_never_raise_from_the_driver(fuzz_stand: SerialStand, lines: list[bytes]) -> None:
    for line in lines:
        fuzz_stand.handle_line(line)  # the reader thread's entry point: must never raise


def test_driver_still_works_after_fuzzed_lines() -> None:
    # its own stand, not the module's fuzz_stand: a random fuzz example can be a well-formed
    # "ERR,THR,..." refusal, which the driver rightly queues for the consumer's next_sample()
    with start_sim_stand(seed=9, time_scale=5.0) as sim, SerialStand(sim.port_path) as stand:
        for line in (b"\xff\xfe", b"S,1,2", p.frame("EV,1,WDT,300")[:-1], p.frame("OK,")[:-1], b"*" * 200):
            stand.handle_line(line)
        assert stand.identify().serial == "SIM-9"
        stand.arm()  # acknowledges the (fuzzed) watchdog trip
        stand.start_stream(100)
        s = stand.next_sample()
        assert s.seq >= 0 and stand.set_throttle(1100) == 1100.0


def test_a_port_without_a_stand_times_out_and_a_missing_port_is_a_device_error() -> None:
    master, slave = os.openpty()
    tty.setraw(slave)
    try:
        t0 = time.monotonic()
        with pytest.raises(DeviceTimeout, match="did not answer ID"):
            SerialStand(os.ttyname(slave), reply_timeout_s=0.2)
        assert time.monotonic() - t0 < 3.0
    finally:
        os.close(master)
        os.close(slave)
    with pytest.raises(DeviceError, match="cannot open"):
        SerialStand("/dev/does-not-exist")
    with pytest.raises(DeviceError, match="cannot e-stop"):
        send_estop("/dev/does-not-exist")


def test_raw_estop_reaches_the_stand() -> None:
    with start_sim_stand(seed=8) as sim, SerialStand(sim.port_path, slew_us_per_s=None) as stand:
        stand.start_stream(100)
        stand.arm()
        stand.set_throttle(1400)
        samples_until(stand, stand.next_sample().t_s + 0.2)
        send_estop(sim.port_path)  # a second program on the same port, no handshake
        deadline = time.monotonic() + 2
        while not sim.fw.estop and time.monotonic() < deadline:
            time.sleep(0.01)
        assert sim.fw.estop and sim.fw.throttle_us == 1000
