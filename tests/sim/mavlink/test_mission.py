"""The mission protocol of the simulated autopilot (bench.sim.mavlink.mission), driven by raw pymavlink.

The Harness of test_server services the server by hand with a frozen wall clock; the tests move
that clock to check PX4's retry (250 ms) and timeout (5 s).
"""

from __future__ import annotations

import pytest

from bench.devices.vehicle.mavlink_dialect import mavlink as M
from bench.sim.mavlink import mission as proto
from tests.sim.mavlink.test_server import GCS_COMP, GCS_SYS, Harness

MISSION = M.MAV_MISSION_TYPE_MISSION
REL = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


@pytest.fixture
def h():
    harness = Harness()
    yield harness
    harness.close()


def _latlon(h: Harness, north_m: float, east_m: float) -> tuple[int, int]:
    lat, lon, _ = h.server.packer.lat_lon_alt((north_m, east_m, 0.0))
    return round(lat * 1e7), round(lon * 1e7)


def _item(seq: int, command: int, frame: int = REL, p=(0.0, 0.0, 0.0, 0.0), xy=(0, 0), z=0.0, mtype=MISSION):
    return M.MAVLink_mission_item_int_message(1, 1, seq, frame, command, int(seq == 0), 1, *p, *xy, z, mtype)


def _grasp_items(h: Harness) -> list:
    x, y = _latlon(h, 1.0, 0.0)
    return [
        _item(0, M.MAV_CMD_NAV_TAKEOFF, z=2.0),
        _item(1, M.MAV_CMD_NAV_WAYPOINT, p=(1.0, 0.0, 0.0, 0.0), xy=(x, y), z=2.0),
        _item(2, M.MAV_CMD_DO_GRIPPER, M.MAV_FRAME_MISSION, p=(1.0, 1.0, 0.0, 0.0)),
        _item(3, M.MAV_CMD_NAV_LAND, xy=(x, y)),
    ]


def _of(got: list, kind: str) -> list:
    return [m for m in got if m.get_type() == kind]


def upload(h: Harness, items: list) -> M.MAVLink_message:
    """The whole upload as MAVSDK does it; the final MISSION_ACK."""
    got = h.exchange(M.MAVLink_mission_count_message(1, 1, len(items), MISSION))
    for item in items:
        (req,) = _of(got, "MISSION_REQUEST_INT")
        assert (req.seq, req.target_system, req.target_component) == (item.seq, GCS_SYS, GCS_COMP)
        got = h.exchange(item)
    (ack,) = _of(got, "MISSION_ACK")
    return ack


def test_upload_download_round_trip(h: Harness) -> None:
    items = _grasp_items(h)
    ack = upload(h, items)
    assert (ack.type, ack.mission_type) == (M.MAV_MISSION_ACCEPTED, MISSION)
    plan = h.vehicle.commander.mission.plan
    assert [p.kind for p in plan] == ["takeoff", "waypoint", "gripper", "land"]
    home_down_m = h.vehicle.state.home_pos_ned_m[2]  # relative altitudes are above home (PX4)
    assert plan[1].pos_ned_m == pytest.approx((1.0, 0.0, home_down_m - 2.0), abs=0.02)  # the shared converter
    assert plan[1].hold_s == 1.0 and plan[2].grab
    # download: REQUEST_LIST -> COUNT -> REQUEST_INT each -> items as uploaded -> ACK
    got = h.exchange(M.MAVLink_mission_request_list_message(1, 1, MISSION))
    (count,) = _of(got, "MISSION_COUNT")
    assert count.count == 4
    for item in items:
        (back,) = _of(h.exchange(M.MAVLink_mission_request_int_message(1, 1, item.seq, MISSION)), "MISSION_ITEM_INT")
        assert (back.command, back.frame, back.x, back.y, back.z, back.param1) == (
            item.command,
            item.frame,
            item.x,
            item.y,
            item.z,
            item.param1,
        )
    h.exchange(M.MAVLink_mission_ack_message(1, 1, M.MAV_MISSION_ACCEPTED, MISSION))
    assert not h.server.mission.busy


def test_lost_request_is_retried_and_a_silent_partner_times_out(h: Harness) -> None:
    h.exchange(M.MAVLink_mission_count_message(1, 1, 2, MISSION))
    h.wall_s += proto.RETRY_TIMEOUT_S + 0.01
    got = h.pump(1, client=0)
    assert [m.seq for m in _of(got, "MISSION_REQUEST_INT")] == [0]  # asked again
    h.wall_s += proto.PROTOCOL_TIMEOUT_S + 0.1
    got = h.pump(1, client=0)
    assert any(m.text == "Operation timeout" for m in _of(got, "STATUSTEXT"))
    assert not h.server.mission.busy


def test_unsupported_command_frame_and_float_forms_are_refused(h: Harness) -> None:
    h.exchange(M.MAVLink_mission_count_message(1, 1, 1, MISSION))
    (ack,) = _of(h.exchange(_item(0, M.MAV_CMD_NAV_LOITER_TO_ALT, z=2.0)), "MISSION_ACK")
    assert ack.type == M.MAV_MISSION_UNSUPPORTED  # parse_mavlink_mission_item's default
    h.exchange(M.MAVLink_mission_count_message(1, 1, 1, MISSION))
    (ack,) = _of(h.exchange(_item(0, M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_LOCAL_NED)), "MISSION_ACK")
    assert ack.type == M.MAV_MISSION_UNSUPPORTED_FRAME
    h.exchange(M.MAVLink_mission_count_message(1, 1, 1, MISSION))
    float_item = M.MAVLink_mission_item_message(1, 1, 0, REL, M.MAV_CMD_NAV_TAKEOFF, 1, 1, 0, 0, 0, 0, 0, 0, 2.0)
    (ack,) = _of(h.exchange(float_item), "MISSION_ACK")
    assert ack.type == M.MAV_MISSION_UNSUPPORTED
    assert not h.server.mission.busy and h.vehicle.commander.mission.plan == ()
    # a skipped DO item (camera) is accepted, as PX4 accepts it
    assert upload(h, [_item(0, M.MAV_CMD_IMAGE_START_CAPTURE, M.MAV_FRAME_MISSION)]).type == M.MAV_MISSION_ACCEPTED


def test_fence_refused_clear_all_and_set_current(h: Harness) -> None:
    got = h.exchange(M.MAVLink_mission_count_message(1, 1, 3, M.MAV_MISSION_TYPE_FENCE))
    (ack,) = _of(got, "MISSION_ACK")
    assert (ack.type, ack.mission_type) == (M.MAV_MISSION_UNSUPPORTED, M.MAV_MISSION_TYPE_FENCE)
    (count,) = _of(h.exchange(M.MAVLink_mission_request_list_message(1, 1, M.MAV_MISSION_TYPE_RALLY)), "MISSION_COUNT")
    assert count.count == 0
    upload(h, _grasp_items(h))
    got = h.exchange(M.MAVLink_mission_set_current_message(1, 1, 2))
    got += h.pump(20, client=0)
    assert _of(got, "MISSION_CURRENT")[-1].seq == 2
    got = h.exchange(M.MAVLink_mission_set_current_message(1, 1, 9))
    assert any("Not in list" in m.text for m in _of(got, "STATUSTEXT"))
    got = h.exchange(M.MAVLink_mission_clear_all_message(1, 1, MISSION))
    (ack,) = _of(got, "MISSION_ACK")
    assert ack.type == M.MAV_MISSION_ACCEPTED and h.vehicle.commander.mission.plan == ()
    (cur,) = _of(got + h.pump(20, client=0), "MISSION_CURRENT")[-1:]  # at once on the change
    assert (cur.total, cur.mission_state) == (65535, 1)  # no mission: UINT16_MAX, MISSION_STATE_NO_MISSION


def test_capability_and_mission_flown_with_progress(h: Harness) -> None:
    ack, got = h.command(M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)
    (version,) = _of(got, "AUTOPILOT_VERSION")
    assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    ack, _ = h.command(M.MAV_CMD_MISSION_START, 0)
    assert ack.result == M.MAV_RESULT_DENIED  # no mission yet (Commander: needs a valid mission)
    x, y = _latlon(h, 1.0, 0.0)
    upload(
        h,
        [
            _item(0, M.MAV_CMD_NAV_TAKEOFF, z=2.0),
            _item(1, M.MAV_CMD_NAV_WAYPOINT, p=(1.0, 0.0, 0.0, 0.0), xy=(x, y), z=2.0),
            _item(2, M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_FRAME_MISSION),
        ],
    )
    ack, _ = h.command(M.MAV_CMD_MISSION_START, 0)  # PX4: AUTO.MISSION and arm
    assert ack.result == M.MAV_RESULT_ACCEPTED
    reached, currents, modes = [], [], set()
    for _ in range(300):  # 30 s of sim time
        got = h.pump(100, every=10, client=0)
        reached += [m.seq for m in _of(got, "MISSION_ITEM_REACHED")]
        currents += [m.seq for m in _of(got, "MISSION_CURRENT")]
        modes |= {m.custom_mode for m in _of(got, "HEARTBEAT")}
        if not h.vehicle.state.armed:
            break
    assert not h.vehicle.state.armed and h.vehicle.state.landed  # RTL landed at home, disarmed
    assert sorted(set(reached)) == [0, 1, 2]
    assert currents[0] == 0 and currents[-1] == 2
    assert (4 << 16 | 4 << 24) in modes  # AUTO.MISSION in the heartbeat
    s = h.vehicle.state
    assert abs(s.pos_ned_m[0]) < 0.3 and abs(s.pos_ned_m[1]) < 0.3
