"""The one MAVLink session (pymavlink, over real UDP) against the simulated autopilot.

The sim runs in real time on a thread (``conftest.simulated_autopilot``); what it received is read
from its own frame recorder, so a re-send is counted where it arrives. Messages from other systems
and components come from a second sender built on pymavlink's own packer. Nothing is mocked.
"""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import socket
import threading
import time
from collections.abc import Iterator

import pytest

from bench.devices.uri import free_udp_port
from bench.devices.vehicle.mavlink_dialect import mavlink
from bench.devices.vehicle.mavlink_session import (
    HEARTBEAT_PERIOD_S,
    MAV_AUTOPILOT_INVALID,
    Identity,
    MavlinkSession,
    mavutil_device,
    open_connection,
)
from bench.devices.vehicle.params_file import ParamEntry
from bench.errors import DeviceTimeout
from bench.sim.sitl import Sitl
from tests.devices.vehicle.conftest import FrameLog, simulated_autopilot
from tests.ports import quiet_port

#: not a GCS (no failsafe bookkeeping in the sim), not the autopilot's system
ME = Identity(system=250, component=190, mav_type=0)
MAV_RESULT_DENIED = 2
MAV_PX4 = 12


@dataclasses.dataclass
class Sim:
    runner: Sitl
    frames: FrameLog
    #: where a session reaches the sim's udpin endpoint
    url_out: str
    #: where a session listens for the sim's udpout endpoint
    url_in: str
    port_in: int

    def param(self, name: str) -> float | None:
        return self.runner.vehicle.get_param(name)


@pytest.fixture(scope="module")
def sim() -> Iterator[Sim]:
    """One sim, two endpoints: udpin (sessions send first) and udpout (sessions listen)."""
    p_in, p_out = free_udp_port(), free_udp_port()
    frames = FrameLog()
    with simulated_autopilot(f"udpin://127.0.0.1:{p_in}", f"udpout://127.0.0.1:{p_out}", recorder=frames) as runner:
        yield Sim(runner, frames, f"udpout://127.0.0.1:{p_in}", f"udpin://127.0.0.1:{p_out}", p_out)


@pytest.fixture
def session(sim: Sim) -> Iterator[MavlinkSession]:
    s = MavlinkSession.open(sim.url_out, ME, timeout_s=5)
    yield s
    s.close()


def _drain_for(session: MavlinkSession, seconds: float, kind: str | None = None) -> list:
    """Drain every 5 ms for ``seconds``; the messages (of ``kind``) received."""
    got = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        got += [m for m in session.drain() if kind is None or m.get_type() == kind]
        time.sleep(0.005)
    return got


def test_connection_strings():
    assert mavutil_device("udpin://0.0.0.0:14550") == ("udpin:0.0.0.0:14550", 57600)
    assert mavutil_device("udpout://10.0.0.2:14555") == ("udpout:10.0.0.2:14555", 57600)
    assert mavutil_device("serial:///dev/ttyACM0?baud=921600") == ("/dev/ttyACM0", 921600)


def test_open_finds_the_autopilot_and_the_sim_hears_our_heartbeat(sim, session):
    assert session.target_system == 1 and not session.armed and session.wire_protocol == "2.0"
    assert session.heartbeat_age_s < 1.5
    endpoint = sim.runner.server.endpoints[0]
    before = endpoint.stats.frames_in
    _drain_for(session, 2.2)  # sends nothing but its heartbeat meanwhile
    assert 2 <= endpoint.stats.frames_in - before <= 3
    assert session.heartbeat_age_s < 1.5  # the sim's heartbeats kept coming and were noted


def test_a_session_that_listens_finds_the_autopilot_too(sim):
    with contextlib.closing(MavlinkSession.open(sim.url_in, ME, timeout_s=5)) as s:
        assert s.target_system == 1
        assert s.read_param("MQ_MASS") is not None


def test_no_autopilot_is_a_quick_timeout_and_other_components_do_not_count():
    """Heartbeats of a non-autopilot of system 1 and of a PX4-claiming component 2 are no autopilot."""
    port = free_udp_port()
    url = f"udpin://127.0.0.1:{port}"
    impostors = [
        (1, 1, mavlink.MAVLink_heartbeat_message(6, MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)),  # a GCS as 1/1
        (1, 2, mavlink.MAVLink_heartbeat_message(2, MAV_PX4, 0, 0, 0, 3)),  # component 2 claiming PX4
    ]
    sent = 0
    t0 = time.monotonic()
    with pytest.raises(DeviceTimeout) as exc, _Sender(port) as sender:
        conn = open_connection(url, ME.system, ME.component)
        s = MavlinkSession(url, conn, ME)
        try:
            end = t0 + 0.6
            while time.monotonic() < end:
                for sysid, compid, msg in impostors:
                    sender.send(sysid, compid, msg)
                    sent += 1
                s.recv(["HEARTBEAT"], time.monotonic() + 0.05)
            assert s.target_system == 0
            s.wait_autopilot(0.3)
        finally:
            s.close()
    assert sent >= 10  # the impostors were really talking
    assert str(exc.value) == f"no autopilot heartbeat on {url} within 0.3 s"
    assert time.monotonic() - t0 < 1.5
    t1 = time.monotonic()
    with pytest.raises(DeviceTimeout, match=r"^no autopilot heartbeat on .* within 0\.3 s$"):
        MavlinkSession.open(f"udpin://127.0.0.1:{quiet_port()}", ME, timeout_s=0.3)
    assert time.monotonic() - t1 < 1.0


def test_heartbeat_pacing_holds_while_blocked():
    """Our HEARTBEAT every second, with our ids and type, also while a blocking wait is on."""
    port = free_udp_port()
    listener = open_connection(f"udpin://127.0.0.1:{port}", 1, 1)
    beats: list[tuple[float, object]] = []
    stop = threading.Event()

    def listen() -> None:
        while not stop.is_set():
            m = listener.recv_match(type="HEARTBEAT", blocking=True, timeout=0.05)
            if m is not None:
                beats.append((time.monotonic(), m))

    thread = threading.Thread(target=listen, daemon=True)
    thread.start()
    s = MavlinkSession(f"udpout://127.0.0.1:{port}", open_connection(f"udpout://127.0.0.1:{port}", *_ids(ME)), ME)
    try:
        t0 = time.monotonic()
        assert s.recv(["PARAM_VALUE"], t0 + 3.3) is None  # nobody answers: blocked 3.3 s
        assert time.monotonic() - t0 == pytest.approx(3.3, abs=0.2)
        time.sleep(0.2)
    finally:
        stop.set()
        thread.join(2.0)
        s.close()
        listener.close()
    assert len(beats) == 4  # t = 0, 1, 2, 3 s
    for _t, m in beats:
        assert (m.get_srcSystem(), m.get_srcComponent()) == (ME.system, ME.component)
        assert m.type == ME.mav_type and m.autopilot == MAV_AUTOPILOT_INVALID
    gaps = [b[0] - a[0] for a, b in itertools.pairwise(beats)]
    assert all(g == pytest.approx(HEARTBEAT_PERIOD_S, abs=0.15) for g in gaps), gaps


def test_message_interval_takes_effect(sim, session):
    assert session.set_message_interval("ATTITUDE", 5.0) == 0
    _drain_for(session, 0.3)
    slow = len(_drain_for(session, 2.0, "ATTITUDE"))
    assert session.set_message_interval("ATTITUDE", 50.0) == 0
    _drain_for(session, 0.3)
    fast = len(_drain_for(session, 2.0, "ATTITUDE"))
    assert session.set_message_interval("ATTITUDE", 0.0) == 0
    _drain_for(session, 0.3)
    stopped = len(_drain_for(session, 1.0, "ATTITUDE"))
    assert session.set_message_interval("ATTITUDE", None) == 0  # the sim's default, 20 Hz
    _drain_for(session, 0.3)
    default = len(_drain_for(session, 1.0, "ATTITUDE"))
    assert 7 <= slow <= 13, slow
    assert 75 <= fast <= 110, fast
    assert stopped == 0
    assert 14 <= default <= 26, default
    # a message the autopilot does not stream is refused, and the refusal is what comes back
    assert session.set_message_interval("SCALED_IMU", 10.0) == MAV_RESULT_DENIED
    with pytest.raises(ValueError, match="rate"):
        session.set_message_interval("ATTITUDE", -1.0)
    with pytest.raises(ValueError, match="NO_SUCH_MESSAGE"):
        session.set_message_interval("NO_SUCH_MESSAGE", 1.0)


def test_read_by_name(sim, session):
    mass = session.read_param("MQ_MASS")
    assert mass is not None and mass.type == 9 and mass.value == pytest.approx(sim.param("MQ_MASS"))
    count = session.read_param("CA_ROTOR_COUNT")  # INT32, bytewise in the float: 4, not 5.6e-45
    assert count is not None and (count.value, count.type) == (4.0, 6)
    asked = len(sim.frames.received("PARAM_REQUEST_READ", "NO_SUCH_PARAM"))
    t0 = time.monotonic()
    assert session.read_param("NO_SUCH_PARAM", timeout_s=0.1, retries=2) is None
    assert 0.29 <= time.monotonic() - t0 < 0.8
    assert len(sim.frames.received("PARAM_REQUEST_READ", "NO_SUCH_PARAM")) - asked == 3  # asked 3 times


def test_blocking_write_confirmed_refused_mistyped_and_unknown(sim, session):
    def sets(name: str) -> int:
        return len(sim.frames.received("PARAM_SET", name))

    try:
        ok = session.write_param(ParamEntry("MQ_MASS", 2.25, 9))
        assert ok.confirmed and ok.failure is None and sim.param("MQ_MASS") == pytest.approx(2.25)
        before = sets("MQ_MASS")
        refused = session.write_param(ParamEntry("MQ_MASS", 0.0, 9))  # below the sim's 0.1 kg
        assert refused.failure == "refused: the vehicle kept 2.25"
        assert sets("MQ_MASS") - before == 1  # the vehicle answered: not sent again
        assert sim.param("MQ_MASS") == pytest.approx(2.25)
        mode = session.write_param(ParamEntry("MQ_CTRL_MODE", 0, 6))  # INT32 travels bytewise
        assert mode.confirmed and sim.param("MQ_CTRL_MODE") == 0
        mistyped = session.write_param(ParamEntry("MQ_CTRL_MODE", 1.0, 9))
        assert mistyped.failure == "the vehicle has it as type 6, not 9" and sim.param("MQ_CTRL_MODE") == 0
        before = sets("NO_SUCH_PARAM")
        unknown = session.write_param(ParamEntry("NO_SUCH_PARAM", 1.0, 9), timeout_s=0.1, retries=2)
        assert unknown.failure == "no echo after 3 tries (unknown to the vehicle?)"
        assert sets("NO_SUCH_PARAM") - before == 3
        assert session.pending_writes == 0 and session.take_writes() == []  # blocking writes are handed back
    finally:
        session.write_param(ParamEntry("MQ_MASS", 2.0, 9))
        session.write_param(ParamEntry("MQ_CTRL_MODE", 1, 6))


def test_non_blocking_writes_settle_by_echo_refusal_and_retry(sim, session):
    cog_x, mass, jxx = sim.param("MQ_COG_X"), sim.param("MQ_MASS"), sim.param("MQ_JXX")
    sets_before = {name: len(sim.frames.received("PARAM_SET", name)) for name in ("MQ_COG_X", "NO_SUCH_PARAM")}
    t0 = time.monotonic()
    session.start_write("MQ_MASS", 2.4, 9)
    session.start_write("MQ_COG_X", 5.0, 9)  # outside the sim's +-1 m: refused
    session.start_write("MQ_JXX", 0.2, 9)
    session.start_write("MQ_JXX", 0.3, 9)  # replaces the pending 0.2
    session.start_write("NO_SUCH_PARAM", 1.0, 9, timeout_s=0.1, retries=2)
    assert time.monotonic() - t0 < 0.05 and session.pending_writes == 4  # sent, nothing waited for
    try:
        settled = {}
        end = time.monotonic() + 3.0
        while session.pending_writes and time.monotonic() < end:
            session.drain()
            settled.update({w.name: (w, time.monotonic() - t0) for w in session.take_writes()})
            time.sleep(0.005)
        assert session.pending_writes == 0
        assert set(settled) == {"MQ_MASS", "MQ_COG_X", "MQ_JXX", "NO_SUCH_PARAM"}
        assert settled["MQ_MASS"][0].confirmed and sim.param("MQ_MASS") == pytest.approx(2.4)
        jxx_write = settled["MQ_JXX"][0]
        assert jxx_write.confirmed and jxx_write.value == 0.3 and sim.param("MQ_JXX") == pytest.approx(0.3)
        cog, cog_at_s = settled["MQ_COG_X"]
        assert cog.failure is not None and cog.failure.startswith("refused: the vehicle kept")
        assert cog_at_s >= 0.5  # a refusal is settled when the try times out, ours might have followed
        assert len(sim.frames.received("PARAM_SET", "MQ_COG_X")) - sets_before["MQ_COG_X"] == 1
        assert sim.param("MQ_COG_X") == cog_x
        gone, gone_at_s = settled["NO_SUCH_PARAM"]
        assert gone.failure == "no echo after 3 tries (unknown to the vehicle?)"
        assert 0.29 <= gone_at_s < 1.0
        resent = len(sim.frames.received("PARAM_SET", "NO_SUCH_PARAM")) - sets_before["NO_SUCH_PARAM"]
        assert resent == 3  # sent, then re-sent twice by drain() alone
        assert session.take_writes() == []
    finally:
        for name, value in (("MQ_MASS", mass), ("MQ_JXX", jxx)):
            assert value is not None and session.write_param(ParamEntry(name, value, 9)).confirmed


def test_messages_of_other_systems_and_components_are_dropped(sim):
    """Another vehicle (system 2) and a camera of system 1 (component 100) talk on our port: their
    messages never come out, their heartbeats do not arm us, their echoes confirm nothing."""
    # we listen where the sim's udpout endpoint sends; the intruder sends there too
    with (
        contextlib.closing(MavlinkSession.open(sim.url_in, ME, timeout_s=5)) as s,
        _Sender(sim.port_in) as intruder,
    ):
        s.start_write("NO_SUCH_PARAM", 1.0, 9, timeout_s=0.2, retries=1)
        armed = mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        echo = mavlink.MAVLink_param_value_message(b"NO_SUCH_PARAM", 1.0, 9, 1, 0)
        seen = []
        end = time.monotonic() + 0.8
        while time.monotonic() < end:
            for sysid, compid in ((2, 1), (1, 100)):
                intruder.send(sysid, compid, mavlink.MAVLink_heartbeat_message(2, MAV_PX4, armed, 0, 4, 3))
                intruder.send(sysid, compid, echo)
                intruder.send(sysid, compid, mavlink.MAVLink_attitude_message(0, 1.0, 1.0, 1.0, 0, 0, 0))
            seen += s.drain()
            time.sleep(0.01)
        writes = s.take_writes()
        assert not s.armed and s.target_system == 1
    assert intruder.sent >= 30
    assert seen and {(m.get_srcSystem(), m.get_srcComponent()) for m in seen} == {(1, 1)}
    assert all(m.get_type() != "ATTITUDE" or abs(m.roll) < 0.5 for m in seen)  # the sim's, on the ground
    no_echo = "no echo after 2 tries (unknown to the vehicle?)"
    assert [(w.name, w.failure) for w in writes] == [("NO_SUCH_PARAM", no_echo)]


# --- helpers ---------------------------------------------------------------------------------------
def _ids(identity: Identity) -> tuple[int, int]:
    return identity.system, identity.component


class _Sender:
    """Sends MAVLink 2 frames as any system and component to 127.0.0.1:``port`` (pymavlink's packer)."""

    def __init__(self, port: int) -> None:
        self.port = port
        self.sent = 0
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._packers: dict[tuple[int, int], mavlink.MAVLink] = {}

    def send(self, sysid: int, compid: int, msg: mavlink.MAVLink_message) -> None:
        mav = self._packers.setdefault((sysid, compid), mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid))
        self._sock.sendto(msg.pack(mav), ("127.0.0.1", self.port))
        self.sent += 1

    def __enter__(self) -> _Sender:
        return self

    def __exit__(self, *exc: object) -> None:
        self._sock.close()
