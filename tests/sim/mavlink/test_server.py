"""The simulated autopilot's MAVLink face, driven by pymavlink over real UDP sockets.

The server is serviced by hand (step the vehicle, call ``service``) with a frozen wall clock,
so every exchange is deterministic: what a test sends is in the server's socket buffer when
``service`` runs, and what the server sends is in the client's buffer when the test reads.
"""

from __future__ import annotations

import math
import socket
import struct

import pytest

from bench.devices.vehicle import param_codec
from bench.devices.vehicle.mavlink_dialect import mavlink as M
from bench.sim.mavlink.endpoint import EndpointAddress, UdpEndpoint
from bench.sim.mavlink.param_table import ParamTable
from bench.sim.mavlink.server import MavlinkServer
from bench.sim.vehicle.param_defs import DEFAULT_PARAMS
from bench.sim.vehicle.vehicle import SimVehicle
from bench.telemetry.reader import open_recording
from bench.telemetry.recorder import Recorder

GCS_SYS, GCS_COMP = 255, 190


class Client:
    """A pymavlink MAVLink 2 peer on its own UDP socket."""

    def __init__(self, server_port: int, sysid: int = GCS_SYS, compid: int = GCS_COMP) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.addr = ("127.0.0.1", server_port)
        self.mav = M.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.parser = M.MAVLink(None)
        self.parser.robust_parsing = True

    @property
    def port(self) -> int:
        return self.sock.getsockname()[1]

    def send(self, msg: M.MAVLink_message) -> None:
        self.sock.sendto(msg.pack(self.mav), self.addr)
        self.mav.seq = (self.mav.seq + 1) % 256

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.addr)

    def read(self) -> list[M.MAVLink_message]:
        out = []
        while True:
            try:
                data = self.sock.recv(65535)
            except BlockingIOError:
                return out
            out.extend(m for m in (self.parser.parse_buffer(data) or []) if not isinstance(m, M.MAVLink_bad_data))

    def close(self) -> None:
        self.sock.close()


class Harness:
    """A SimVehicle behind a MavlinkServer on udpin endpoints, serviced by hand."""

    def __init__(self, n_endpoints: int = 1, recorder=None) -> None:
        self.table, _ = ParamTable.load()
        self.vehicle = SimVehicle(
            params={k: v for k, v in self.table.values().items() if k in DEFAULT_PARAMS}, noise=False, seed=1
        )
        self.endpoints = [UdpEndpoint(EndpointAddress("udpin", "127.0.0.1", 0)) for _ in range(n_endpoints)]
        self.wall_s = 0.0
        self.server = MavlinkServer(
            self.vehicle, self.endpoints, self.table, recorder=recorder, wall_clock=lambda: self.wall_s
        )
        self.clients = [Client(ep.local_port) for ep in self.endpoints]
        for c in self.clients:  # a udpin endpoint answers whoever spoke last: introduce each client
            c.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GENERIC, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
        self.pump()
        self.drain()

    @property
    def client(self) -> Client:
        return self.clients[0]

    def pump(self, steps: int = 1, every: int = 1, client: int | None = None) -> list[M.MAVLink_message]:
        """Step the vehicle ``steps`` ms, servicing MAVLink every ``every`` steps; what ``client`` got.

        Every client's socket is read as it goes (so none overflows); the messages of the others
        are dropped.
        """
        got: list[M.MAVLink_message] = []
        for _ in range(max(1, steps // every)):
            self.vehicle.step(every)
            self.server.service()
            for i, c in enumerate(self.clients):
                msgs = c.read()
                if i == client:
                    got += msgs
        return got

    def drain(self) -> None:
        for c in self.clients:
            c.read()

    def exchange(self, msg: M.MAVLink_message, client: int = 0, steps: int = 1) -> list[M.MAVLink_message]:
        self.drain()
        self.clients[client].send(msg)
        return self.pump(steps, client=client)

    def command(self, command: int, *params: float, client: int = 0) -> tuple[M.MAVLink_message, list]:
        p = list(params) + [0.0] * (7 - len(params))
        got = self.exchange(M.MAVLink_command_long_message(1, 1, command, 0, *p), client)
        acks = [m for m in got if m.get_type() == "COMMAND_ACK" and m.command == command]
        assert len(acks) == 1, f"expected one ack of {command}, got {[m.get_type() for m in got]}"
        return acks[0], got

    def close(self) -> None:
        self.server.close()
        for c in self.clients:
            c.close()


@pytest.fixture
def h():
    harness = Harness()
    yield harness
    harness.close()


def of_type(msgs, name):
    return [m for m in msgs if m.get_type() == name]


def texts(msgs) -> list[str]:
    return [m.text for m in of_type(msgs, "STATUSTEXT")]


# --- heartbeat and modes -------------------------------------------------------------------
def test_heartbeat_is_px4_quadrotor_and_resent_at_once_on_arming(h):
    h.wall_s += 1.0
    hb = of_type(h.pump(client=0), "HEARTBEAT")
    assert len(hb) == 1
    assert (hb[0].type, hb[0].autopilot) == (M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4)
    assert hb[0].base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb[0].base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb[0].custom_mode == 4 << 16 | 3 << 24  # AUTO.LOITER
    assert (hb[0].get_srcSystem(), hb[0].get_srcComponent()) == (1, 1)

    ack, got = h.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)  # the wall clock is frozen: no periodic beat
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert (ack.target_system, ack.target_component) == (GCS_SYS, GCS_COMP)
    armed = of_type(got + h.pump(client=0), "HEARTBEAT")
    assert armed and armed[-1].base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert "Armed" in texts(got)


def test_do_set_mode_uses_px4_main_and_sub_mode(h):
    assert h.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0].result == M.MAV_RESULT_ACCEPTED
    ack, _ = h.command(M.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    h.pump(3000, every=10)
    ack, got = h.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 3)  # AUTO.LOITER
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert (h.vehicle.state.main_mode, h.vehicle.state.sub_mode) == (4, 3)
    ack, got = h.command(M.MAV_CMD_DO_SET_MODE, 0, 4, 3)  # no custom-mode flag
    assert ack.result == M.MAV_RESULT_DENIED and texts(got)


# --- commands ------------------------------------------------------------------------------
def test_takeoff_while_disarmed_is_denied_with_a_statustext(h):
    ack, got = h.command(M.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7)
    assert ack.result == M.MAV_RESULT_DENIED
    assert any("arm first" in t for t in texts(got))
    assert not h.vehicle.state.armed


def test_a_takeoff_altitude_below_home_is_accepted_and_raised_as_px4s_navigator_does(h):
    """A ground station's take-off at 2 m AMSL where home is at 488 m: PX4 accepts it and says it is
    already higher (takeoff.cpp), where the sim used to deny it ("invalid altitude -486.0")."""
    assert h.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0].result == M.MAV_RESULT_ACCEPTED
    ack, got = h.command(M.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 6, 2.0)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert any("Already higher than takeoff altitude" in t for t in texts(got + h.pump(50)))
    assert h.vehicle.state.armed and h.vehicle.state.landed and h.vehicle.state.crashed is None


def test_takeoff_climbs_to_mis_takeoff_alt_and_land_auto_disarms(h):
    h.exchange(M.MAVLink_param_set_message(1, 1, b"MIS_TAKEOFF_ALT", 1.5, param_codec.REAL32))
    assert h.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0].result == M.MAV_RESULT_ACCEPTED
    assert h.command(M.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7)[0].result == M.MAV_RESULT_ACCEPTED
    h.pump(6000, every=20)
    pos = of_type(h.pump(100, client=0), "LOCAL_POSITION_NED")[-1]
    assert pos.z == pytest.approx(-1.5, abs=0.15)
    assert h.command(M.MAV_CMD_NAV_LAND)[0].result == M.MAV_RESULT_ACCEPTED
    h.pump(8000, every=20)
    assert not h.vehicle.state.armed  # COM_DISARM_LAND after touchdown
    assert h.vehicle.state.crashed is None


def test_force_disarm_needs_the_magic_number(h):
    h.vehicle.place((0.0, 0.0, -3.0))
    assert h.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196)[0].result == M.MAV_RESULT_ACCEPTED
    assert h.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0)[0].result == M.MAV_RESULT_DENIED  # in the air
    assert h.vehicle.state.armed
    assert h.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196)[0].result == M.MAV_RESULT_ACCEPTED
    assert not h.vehicle.state.armed


def test_offboard_without_setpoints_is_refused(h):
    h.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    ack, got = h.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0)
    assert ack.result in (M.MAV_RESULT_DENIED, M.MAV_RESULT_TEMPORARILY_REJECTED)
    assert texts(got)
    assert h.vehicle.state.main_mode != 6


def test_unknown_and_malformed_commands(h):
    assert h.command(31000, 1, 2, 3)[0].result == M.MAV_RESULT_UNSUPPORTED  # MAV_CMD_USER_1
    assert h.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0.5)[0].result == M.MAV_RESULT_DENIED
    assert h.command(M.MAV_CMD_DO_GRIPPER, 1, 7)[0].result == M.MAV_RESULT_DENIED
    assert h.command(M.MAV_CMD_REQUEST_MESSAGE, math.nan)[0].result == M.MAV_RESULT_DENIED
    assert h.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 1000)[0].result == M.MAV_RESULT_DENIED  # HEARTBEAT
    # addressed to another system: ignored, no ack
    got = h.exchange(M.MAVLink_command_long_message(7, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
    assert not of_type(got, "COMMAND_ACK") and not h.vehicle.state.armed


def test_request_message_and_command_int(h):
    ack, got = h.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    version = of_type(got, "AUTOPILOT_VERSION")[0]
    assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    got = h.exchange(
        M.MAVLink_command_int_message(
            1, 1, 0, M.MAV_CMD_REQUEST_MESSAGE, 0, 0, M.MAVLINK_MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0
        )
    )
    assert of_type(got, "COMMAND_ACK")[0].result == M.MAV_RESULT_ACCEPTED
    home = of_type(got, "HOME_POSITION")[0]
    lat, lon, alt = h.vehicle.home_lat_lon_alt
    assert home.latitude == pytest.approx(lat * 1e7, abs=2)
    assert home.longitude == pytest.approx(lon * 1e7, abs=2)
    assert home.altitude == pytest.approx(alt * 1000, abs=100)  # the gear's height
    ack, got = h.command(M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)
    assert ack.result == M.MAV_RESULT_ACCEPTED and of_type(got, "AUTOPILOT_VERSION")


def test_gripper_grabs_the_object_within_reach_and_releases_it(h):
    from bench.model.vehicle import Payload

    ack, got = h.command(M.MAV_CMD_DO_GRIPPER, 1, 1)
    assert ack.result == M.MAV_RESULT_FAILED and any("nothing within reach" in t for t in texts(got))
    h.vehicle.set_pickup(Payload(0.5, (0.0, 0.2)))
    assert h.command(M.MAV_CMD_DO_GRIPPER, 1, 1)[0].result == M.MAV_RESULT_ACCEPTED
    assert h.vehicle.state.payload_attached
    assert h.vehicle.state.mass_kg == pytest.approx(2.5)
    assert h.command(M.MAV_CMD_DO_GRIPPER, 1, 0)[0].result == M.MAV_RESULT_ACCEPTED
    assert not h.vehicle.state.payload_attached


# --- setpoints -----------------------------------------------------------------------------
def _setpoint(x: float, y: float, z: float, mask: int = 0b0000_1101_1111_1000, yaw: float = 0.0):
    return M.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, M.MAV_FRAME_LOCAL_NED, mask, x, y, z, 0, 0, 0, 0, 0, 0, yaw, 0
    )


def test_bad_setpoints_are_rejected_and_the_sim_keeps_flying(h):
    h.vehicle.place((0.0, 0.0, -2.0))
    h.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196)
    h.exchange(_setpoint(0.0, 0.0, -2.0))
    ack, _ = h.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    got = h.exchange(_setpoint(math.nan, 0.0, -2.0)) + h.exchange(_setpoint(1e9, 0.0, -2.0))
    assert any("rejected" in t for t in texts(got))
    assert h.server.stats.setpoints_rejected == 2
    got = h.exchange(
        M.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, M.MAV_FRAME_BODY_NED, 0b0000_1101_1111_1000, 5, 0, -2, 0, 0, 0, 0, 0, 0, 0, 0
        )
    )
    assert h.server.stats.setpoints_rejected == 3
    for _ in range(100):  # keep the good setpoint fresh while flying 2 s
        h.exchange(_setpoint(0.0, 0.0, -2.0), steps=20)
    s = h.vehicle.state
    assert s.crashed is None and s.main_mode == 6
    assert math.dist(s.pos_ned_m, (0.0, 0.0, -2.0)) < 0.3


# --- parameters ----------------------------------------------------------------------------
def _param_values(msgs):
    return {m.param_id: m for m in of_type(msgs, "PARAM_VALUE")}


def test_param_read_by_name_and_index_and_unknown_gets_no_reply(h):
    got = _param_values(h.exchange(M.MAVLink_param_request_read_message(1, 1, b"CA_ROTOR0_PX", -1)))
    px = got["CA_ROTOR0_PX"]
    assert px.param_type == param_codec.REAL32 and px.param_count == len(h.table)
    assert px.param_value == pytest.approx(h.table.get("CA_ROTOR0_PX").value)
    got = _param_values(h.exchange(M.MAVLink_param_request_read_message(1, 1, b"", px.param_index)))
    assert list(got) == ["CA_ROTOR0_PX"]
    assert not of_type(h.exchange(M.MAVLink_param_request_read_message(1, 1, b"NO_SUCH_PARAM", -1)), "PARAM_VALUE")
    assert not of_type(h.exchange(M.MAVLink_param_request_read_message(1, 1, b"", 9999)), "PARAM_VALUE")
    replies = h.exchange(M.MAVLink_param_set_message(1, 1, b"NO_SUCH_PARAM", 1.0, 9))
    assert not of_type(replies, "PARAM_VALUE")
    # PX4 v1.14 mavlink_parameters.cpp: an unknown PARAM_SET is answered with this text, at INFO
    texts = [(m.severity, m.text) for m in of_type(replies, "STATUSTEXT")]
    assert texts == [(M.MAV_SEVERITY_INFO, "[pm] unknown param: NO_SUCH_PARAM")]


def test_int32_params_travel_bytewise(h):
    got = _param_values(h.exchange(M.MAVLink_param_request_read_message(1, 1, b"MQ_CTRL_MODE", -1)))
    mode = got["MQ_CTRL_MODE"]
    assert mode.param_type == param_codec.INT32
    assert struct.unpack("<i", struct.pack("<f", mode.param_value))[0] == 1  # bytewise, not 1.0
    wire0 = struct.unpack("<f", struct.pack("<i", 0))[0]
    echo = _param_values(h.exchange(M.MAVLink_param_set_message(1, 1, b"MQ_CTRL_MODE", wire0, param_codec.INT32)))
    assert echo["MQ_CTRL_MODE"].param_value == wire0
    assert h.vehicle.get_param("MQ_CTRL_MODE") == 0
    assert h.vehicle.state.controller == "conventional"


def test_param_set_reaches_the_vehicle_and_derived_geometry_is_broadcast(h):
    echo = _param_values(h.exchange(M.MAVLink_param_set_message(1, 1, b"MQ_MASS", 2.5, param_codec.REAL32)))
    assert echo["MQ_MASS"].param_value == pytest.approx(2.5)
    assert h.vehicle.get_param("MQ_MASS") == pytest.approx(2.5)
    echo = _param_values(h.exchange(M.MAVLink_param_set_message(1, 1, b"MQ_ARM1_DEG", 30.0, param_codec.REAL32)))
    assert "CA_ROTOR0_PX" in echo  # the firmware rewrote the rotor geometry from the arm angle (eq 1)
    expected_px = 0.06 + 0.134 * math.cos(math.radians(30.0))
    assert echo["CA_ROTOR0_PX"].param_value == pytest.approx(expected_px, abs=1e-6)
    assert h.table.get("CA_ROTOR0_PX").value == pytest.approx(expected_px, abs=1e-6)


def test_out_of_range_or_mistyped_param_set_is_refused_with_the_old_value(h):
    old = h.vehicle.get_param("MQ_MASS")
    got = h.exchange(M.MAVLink_param_set_message(1, 1, b"MQ_MASS", -3.0, param_codec.REAL32))
    assert _param_values(got)["MQ_MASS"].param_value == pytest.approx(old)
    assert h.vehicle.get_param("MQ_MASS") == old and texts(got)
    got = h.exchange(M.MAVLink_param_set_message(1, 1, b"MQ_MASS", math.nan, param_codec.REAL32))
    assert h.vehicle.get_param("MQ_MASS") == old
    got = h.exchange(M.MAVLink_param_set_message(1, 1, b"MQ_CTRL_MODE", 0.0, param_codec.REAL32))
    assert h.vehicle.get_param("MQ_CTRL_MODE") == 1 and texts(got)


def test_param_request_list_streams_every_parameter_once(h):
    h.client.send(M.MAVLink_param_request_list_message(1, 1))
    got = of_type(h.pump(20, client=0), "PARAM_VALUE")
    assert sorted(m.param_index for m in got) == list(range(len(h.table)))
    assert {m.param_id for m in got} == {e.name for e in h.table.entries()}


# --- streams -------------------------------------------------------------------------------
def test_set_message_interval_changes_and_stops_a_stream(h):
    def count_attitude(ms: int) -> int:
        h.drain()
        return len(of_type(h.pump(ms, every=10, client=0), "ATTITUDE"))

    assert count_attitude(1000) == pytest.approx(20, abs=1)  # default 20 Hz, in sim time
    assert h.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 200_000)[0].result == 0
    assert count_attitude(1000) == pytest.approx(5, abs=1)
    _ack, got = h.command(M.MAV_CMD_GET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE)
    assert of_type(got, "MESSAGE_INTERVAL")[0].interval_us == 200_000
    h.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, -1)
    assert count_attitude(500) == 0
    h.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 0)  # back to the default
    assert count_attitude(1000) == pytest.approx(20, abs=1)


def test_telemetry_has_health_bits_and_per_rotor_outputs(h):
    h.vehicle.place((0.0, 0.0, -2.0))
    h.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196)
    h.drain()
    h.wall_s += 1.0
    got = h.pump(2100, every=5, client=0)  # HOME_POSITION streams at 0.5 Hz
    names = {m.get_type() for m in got}
    for name in (
        "SYS_STATUS",
        "EXTENDED_SYS_STATE",
        "ATTITUDE",
        "ATTITUDE_QUATERNION",
        "LOCAL_POSITION_NED",
        "GLOBAL_POSITION_INT",
        "GPS_RAW_INT",
        "BATTERY_STATUS",
        "HOME_POSITION",
        "ALTITUDE",
        "ACTUATOR_OUTPUT_STATUS",
        "SERVO_OUTPUT_RAW",
        "ESC_STATUS",
        "HEARTBEAT",
    ):
        assert name in names, name
    sys_status = of_type(got, "SYS_STATUS")[-1]
    for bit in (M.MAV_SYS_STATUS_SENSOR_GPS, M.MAV_SYS_STATUS_PREARM_CHECK, M.MAV_SYS_STATUS_SENSOR_3D_GYRO):
        assert sys_status.onboard_control_sensors_present & bit
        assert sys_status.onboard_control_sensors_health & bit
    assert of_type(got, "GPS_RAW_INT")[-1].fix_type == 3
    assert of_type(got, "EXTENDED_SYS_STATE")[-1].landed_state == M.MAV_LANDED_STATE_IN_AIR
    state = h.vehicle.state
    u = of_type(got, "ACTUATOR_OUTPUT_STATUS")[-1].actuator[:4]
    ct = h.vehicle.get_param("CA_ROTOR0_CT")
    hover_n = sum(ct * ui * ui for ui in u)  # a companion's thrust estimate: CT u^2 per rotor
    assert hover_n == pytest.approx(state.mass_kg * 9.81, rel=0.15)
    esc = of_type(got, "ESC_STATUS")[-1]
    assert all(rpm > 1000 for rpm in esc.rpm)
    assert sum(esc.current) == pytest.approx(state.battery_current_a, rel=0.2)
    pwm = of_type(got, "SERVO_OUTPUT_RAW")[-1]
    assert all(1000 < p <= 2000 for p in (pwm.servo1_raw, pwm.servo2_raw, pwm.servo3_raw, pwm.servo4_raw))
    battery = of_type(got, "BATTERY_STATUS")[-1]
    assert sum(v for v in battery.voltages if v != 65535) == pytest.approx(state.battery_voltage_v * 1000, rel=0.01)
    glob = of_type(got, "GLOBAL_POSITION_INT")[-1]
    assert glob.relative_alt == pytest.approx(2000, abs=200)


def test_ping_timesync_and_a_long_statustext(h):
    got = h.exchange(M.MAVLink_ping_message(123456, 7, 0, 0))
    pong = of_type(got, "PING")[0]
    assert (pong.seq, pong.time_usec, pong.target_system, pong.target_component) == (7, 123456, GCS_SYS, GCS_COMP)
    got = h.exchange(M.MAVLink_timesync_message(0, 42))
    sync = of_type(got, "TIMESYNC")[0]
    assert sync.ts1 == 42 and sync.tc1 > 0
    h.server.statustext(M.MAV_SEVERITY_INFO, "x" * 120)
    chunks = of_type(h.client.read(), "STATUSTEXT")
    assert [c.chunk_seq for c in chunks] == [0, 1, 2]
    assert len({c.id for c in chunks}) == 1 and "".join(c.text for c in chunks) == "x" * 120


# --- bad input -----------------------------------------------------------------------------
def test_garbage_bad_crc_and_truncated_frames_are_dropped_and_the_sim_still_answers(h):
    good = M.MAVLink_param_request_read_message(1, 1, b"MQ_MASS", -1).pack(M.MAVLink(None, GCS_SYS, GCS_COMP))
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    wrong_len = bytearray(good)
    wrong_len[1] = 200  # the header claims 200 payload bytes
    for data in (
        b"\x00\xff garbage \xfd\xfd\xfd",
        bytes(bad_crc),
        bytes(wrong_len),
        good[:7],
        bytes(range(256)),
        b"\xfd" * 300,
        b"",
    ):
        h.client.send_raw(data)
    assert not of_type(h.pump(5, client=0), "PARAM_VALUE")
    assert h.endpoints[0].stats.bad_frames >= 5
    assert h.server.stats.handler_errors == 0
    h.client.send_raw(good)  # the next good frame is answered
    assert "MQ_MASS" in _param_values(h.pump(client=0))
    assert h.vehicle.state.crashed is None


# --- several endpoints ---------------------------------------------------------------------
def test_every_endpoint_gets_telemetry_and_can_command_and_gcs_heartbeats_count():
    h = Harness(n_endpoints=2)
    try:
        seen = []
        h.vehicle.gcs_heartbeat = lambda t_s=None: seen.append(t_s)  # observe the call, keep nothing else
        assert of_type(h.pump(200, client=0), "ATTITUDE") and of_type(h.pump(200, client=1), "ATTITUDE")
        h.drain()
        h.clients[1].send(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
        h.vehicle.step(1)
        h.server.service()
        acks0, acks1 = (of_type(c.read(), "COMMAND_ACK") for c in h.clients)
        assert [a.result for a in acks1] == [M.MAV_RESULT_ACCEPTED]
        assert not acks0  # the ack goes to the sender only
        h.clients[0].send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
        h.clients[1].send(
            M.MAVLink_heartbeat_message(M.MAV_TYPE_ONBOARD_CONTROLLER, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
        )
        h.pump()
        assert len(seen) == 1
    finally:
        h.close()


def test_recorder_keeps_commands_acks_and_params_but_not_telemetry(tmp_path):
    path = tmp_path / "mav.mcap"
    with Recorder(path) as rec:
        h = Harness(recorder=rec)
        try:
            h.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            h.exchange(M.MAVLink_param_request_read_message(1, 1, b"MQ_MASS", -1))
            h.pump(500)
        finally:
            h.close()
    frames = [msg for topic, _t, msg in open_recording(path).messages(topics=["/mavlink"])]
    names = {(f.msg_name, f.direction) for f in frames}
    assert ("COMMAND_LONG", 1) in names and ("COMMAND_ACK", 2) in names
    assert ("PARAM_REQUEST_READ", 1) in names and ("PARAM_VALUE", 2) in names
    assert ("STATUSTEXT", 2) in names
    assert not {"ATTITUDE", "HEARTBEAT", "LOCAL_POSITION_NED"} & {f.msg_name for f in frames}
    ack = next(f for f in frames if f.msg_name == "COMMAND_ACK")
    decoded = M.MAVLink(None).parse_buffer(ack.raw)[0]
    assert decoded.command == M.MAV_CMD_COMPONENT_ARM_DISARM and (ack.sysid, ack.compid) == (1, 1)


def test_a_second_endpoint_on_a_udpin_port_in_use_is_refused():
    """Two sims on one udpin port would split the ground station's traffic: the second must fail."""
    from bench.devices.uri import free_udp_port
    from bench.errors import BadConnectionString

    taken = f"udpin://127.0.0.1:{free_udp_port()}"
    first = UdpEndpoint(EndpointAddress.parse(taken))
    try:
        with pytest.raises(BadConnectionString, match="port in use"):
            UdpEndpoint(EndpointAddress.parse(taken))
    finally:
        first.close()
