"""The companion's link (on the one MAVLink session) against the simulated autopilot, over real UDP.

The link listens (``udpin``) as ``bench companion`` does and the sim sends to it (``udpout``), as
in the companion's end-to-end flights (``tests/companion/``); here it is driven directly, without
the decision object, so each promise of the link is checked on its own.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Iterator

import pytest

from bench.devices.uri import free_udp_port
from bench.devices.vehicle.companion_link import IDENTITY, LINK_TIMEOUT_S, CompanionLink
from bench.devices.vehicle.flight_sample import FlightSample
from bench.errors import DeviceTimeout
from bench.sim.sitl import Sitl
from tests.devices.vehicle.conftest import FrameLog, simulated_autopilot

MAV_LANDED_STATE_ON_GROUND = 1


@pytest.fixture(scope="module")
def bench() -> Iterator[tuple[Sitl, FrameLog, str]]:
    port = free_udp_port()
    frames = FrameLog()
    with simulated_autopilot(f"udpout://127.0.0.1:{port}", recorder=frames) as runner:
        yield runner, frames, f"udpin://127.0.0.1:{port}"


def _poll_for(link: CompanionLink, seconds: float) -> list[FlightSample]:
    samples = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if (s := link.poll()) is not None:
            samples.append(s)
        time.sleep(0.005)
    return samples


def test_connect_reads_the_rotor_model_and_asks_the_streams(bench):
    runner, frames, url = bench
    link = CompanionLink.connect(url, timeout_s=5)
    try:
        ct = tuple(runner.vehicle.get_param(f"CA_ROTOR{n}_CT") for n in range(4))
        assert link.thrust_full_n == ct and all(c > 0 for c in link.thrust_full_n)
        assert link.target_system == 1 and link.alive and not link.armed
        asked = [m for m in frames.received("COMMAND_LONG") if m.command == 511]
        assert {(m.get_srcSystem(), m.get_srcComponent()) for m in asked} == {(IDENTITY.system, IDENTITY.component)}
        assert {int(m.param1): round(m.param2) for m in asked} == {375: 20000, 30: 20000, 32: 20000, 245: 200000}
        samples = _poll_for(link, 2.0)
    finally:
        link.close()
    assert 70 <= len(samples) <= 110, len(samples)  # ACTUATOR_OUTPUT_STATUS asked at 50 Hz (sim default 10)
    assert link.landed_state == MAV_LANDED_STATE_ON_GROUND
    assert all(not s.airborne and s.rotor_thrust_n == (0.0, 0.0, 0.0, 0.0) for s in samples)  # disarmed
    assert all(b.time_s > a.time_s for a, b in itertools.pairwise(samples))
    assert all(abs(s.roll_rad) < 0.05 and abs(s.vel_ned_m_s[2]) < 0.05 for s in samples)


def test_pushes_settle_by_their_echo_without_blocking(bench):
    runner, frames, url = bench
    link = CompanionLink.connect(url, timeout_s=5)
    mass = runner.vehicle.get_param("MQ_MASS")
    try:
        t0 = time.monotonic()
        link.set_params({"MQ_MASS": 2.3, "MQ_COG_X": 5.0})  # the second is outside the sim's +-1 m
        assert time.monotonic() - t0 < 0.05 and link.unconfirmed == 2
        echoes = []
        end = time.monotonic() + 3.0
        while link.unconfirmed and time.monotonic() < end:
            link.poll()
            echoes += link.take_echoes()
            time.sleep(0.005)
        assert link.unconfirmed == 0
        by_name = {name: (value, result) for name, value, result in echoes}
        assert by_name["MQ_MASS"] == (2.3, "ok") and runner.vehicle.get_param("MQ_MASS") == pytest.approx(2.3)
        value, result = by_name["MQ_COG_X"]
        assert value == 5.0 and result.startswith("failed: refused: the vehicle kept ")
        assert len(frames.received("PARAM_SET", "MQ_COG_X")) == 1  # refused: answered, so not re-sent
        assert len(echoes) == 2 and link.take_echoes() == []
    finally:
        link.set_params({"MQ_MASS": mass})
        end = time.monotonic() + 3.0
        while link.unconfirmed and time.monotonic() < end:
            link.poll()
            time.sleep(0.005)
        link.close()
    assert runner.vehicle.get_param("MQ_MASS") == pytest.approx(mass)


def test_the_link_is_lost_when_the_heartbeat_stops():
    port = free_udp_port()
    with simulated_autopilot(f"udpout://127.0.0.1:{port}") as runner:
        link = CompanionLink.connect(f"udpin://127.0.0.1:{port}", timeout_s=5)
        try:
            assert _poll_for(link, 0.3) and link.alive
            runner.close()  # the autopilot goes silent
            t0 = time.monotonic()
            while link.alive and time.monotonic() - t0 < LINK_TIMEOUT_S + 2.0:
                link.poll()
                time.sleep(0.01)
            lost_after_s = time.monotonic() - t0
        finally:
            link.close()
    assert not link.alive
    assert LINK_TIMEOUT_S - 1.0 <= lost_after_s <= LINK_TIMEOUT_S + 0.5  # the last heartbeat was <= 1 s old


def test_no_flight_controller_is_a_timeout():
    url = f"udpin://127.0.0.1:{free_udp_port()}"
    with pytest.raises(DeviceTimeout) as exc:
        CompanionLink.connect(url, timeout_s=0.3)
    assert str(exc.value) == f"no autopilot heartbeat on {url} within 0.3 s"
