"""The MAVLink mission protocol of the simulated autopilot, as PX4's mission manager speaks it.

PX4: ``src/modules/mavlink/mavlink_mission.cpp`` / ``mavlink_mission.h`` (``MavlinkMissionManager``);
the protocol: https://mavlink.io/en/services/mission.html. One transfer at a time over all endpoints
(PX4's static ``_transfer_in_progress``), with one partner (sysid, compid):

- upload: MISSION_COUNT -> MISSION_REQUEST_INT(seq) -> MISSION_ITEM_INT(seq) ... -> MISSION_ACK;
  the request is sent again after 250 ms without the item (``MAVLINK_MISSION_RETRY_TIMEOUT_DEFAULT``),
  and the transfer is dropped with "Operation timeout" after 5 s without anything from the partner
  (``MAVLINK_MISSION_PROTOCOL_TIMEOUT_DEFAULT``). Both on the wall clock: the link runs in real time.
  A COUNT of 0 clears the mission. Each item is checked as it arrives (``parse_mavlink_mission_item``):
  a command the sim cannot fly ends the transfer with MAV_MISSION_UNSUPPORTED, a frame it does not
  know with MAV_MISSION_UNSUPPORTED_FRAME. The complete mission replaces the vehicle's at once.
- download: MISSION_REQUEST_LIST -> MISSION_COUNT -> MISSION_REQUEST_INT(seq) -> MISSION_ITEM_INT ...
  -> MISSION_ACK from the partner. The items go back as they were uploaded.
- MISSION_CLEAR_ALL (ACK ACCEPTED), MISSION_SET_CURRENT (no ack: MISSION_CURRENT answers; not in the
  list or busy: a STATUSTEXT, PX4's texts).
- MISSION_CURRENT to every endpoint on a change and every second (PX4's mission manager ``send()``:
  on a new ``mission_result``, else at its slow rate), total = the count (UINT16_MAX when empty) and
  mission_state; MISSION_ITEM_REACHED for each reached item, the last one sent again with each
  MISSION_CURRENT up to 10 times (PX4: "send the reached message another 10 times").

Differences from PX4, on purpose: only ``MAV_MISSION_TYPE_MISSION`` is stored. A fence or rally
upload is refused with MAV_MISSION_UNSUPPORTED and a STATUSTEXT (PX4 stores them), a download of
them answers MISSION_COUNT 0, a clear of them is ACCEPTED. The float forms (MISSION_ITEM,
MISSION_REQUEST, deprecated by MAVLink) are answered MISSION_ACK MAV_MISSION_UNSUPPORTED, which
is how PX4's own manager learns that its partner lacks a form (``handle_mission_ack``); PX4 itself
still accepts them.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from bench.devices.vehicle.mavlink_dialect import mavlink as M
from bench.sim.vehicle.mission import PlanItem

if TYPE_CHECKING:
    from bench.sim.mavlink.telemetry import TelemetryPacker
    from bench.sim.vehicle.vehicle import SimVehicle

log = logging.getLogger(__name__)

NAN = float("nan")
#: mavlink_mission.h: retry a MISSION_REQUEST_INT after this long without the item (s)
RETRY_TIMEOUT_S = 0.25
#: mavlink_mission.h: drop a transfer after this long without a message from the partner (s)
PROTOCOL_TIMEOUT_S = 5.0
#: MISSION_CURRENT period when nothing changes (s)
CURRENT_PERIOD_S = 1.0
#: the last MISSION_ITEM_REACHED is repeated this many times (mavlink_mission.cpp send())
REACHED_REPEATS = 10
#: how often the vehicle's mission progress is looked at (s, sim time: the commander's 100 Hz)
POLL_PERIOD_S = 0.01
#: most items a mission may have (PX4's dataman: DM_KEY_WAYPOINTS_OFFBOARD_0_MAX, board dependent)
MAX_ITEMS = 500
#: an item farther than this from home is refused (m): PX4's feasibility check refuses far first
#: waypoints (MIS_DIST_1WP); here it guards the local frame
MAX_DISTANCE_M = 1000.0

GLOBAL_FRAMES = frozenset(
    {M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
)
RELATIVE_FRAMES = frozenset({M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})
#: MAV_FRAME_MISSION commands PX4 accepts (parse_mavlink_mission_item) that have nothing to act on
#: here (speed, home, camera, gimbal, ROI, actuators): accepted and skipped
SKIPPED_DO = frozenset(
    {
        M.MAV_CMD_DO_CHANGE_SPEED,
        M.MAV_CMD_DO_SET_HOME,
        M.MAV_CMD_DO_LAND_START,
        M.MAV_CMD_DO_TRIGGER_CONTROL,
        M.MAV_CMD_DO_DIGICAM_CONTROL,
        M.MAV_CMD_DO_MOUNT_CONFIGURE,
        M.MAV_CMD_DO_MOUNT_CONTROL,
        M.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
        M.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE,
        M.MAV_CMD_SET_CAMERA_FOCUS,
        M.MAV_CMD_SET_CAMERA_ZOOM,
        M.MAV_CMD_IMAGE_START_CAPTURE,
        M.MAV_CMD_IMAGE_STOP_CAPTURE,
        M.MAV_CMD_VIDEO_START_CAPTURE,
        M.MAV_CMD_VIDEO_STOP_CAPTURE,
        M.MAV_CMD_DO_CONTROL_VIDEO,
        M.MAV_CMD_DO_SET_CAM_TRIGG_DIST,
        M.MAV_CMD_OBLIQUE_SURVEY,
        M.MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL,
        M.MAV_CMD_SET_CAMERA_MODE,
        M.MAV_CMD_SET_CAMERA_SOURCE,
        M.MAV_CMD_DO_SET_ROI_WPNEXT_OFFSET,
        M.MAV_CMD_DO_SET_ROI_NONE,
        M.MAV_CMD_DO_SET_ROI,
        M.MAV_CMD_NAV_ROI,
        M.MAV_CMD_DO_SET_ACTUATOR,
    }
)
SKIPPED_GLOBAL = frozenset({M.MAV_CMD_NAV_ROI, M.MAV_CMD_DO_SET_ROI, M.MAV_CMD_DO_SET_ROI_LOCATION})


@dataclass(frozen=True)
class RawItem:
    """A MISSION_ITEM_INT as uploaded (what a download sends back)."""

    seq: int
    frame: int
    command: int
    autocontinue: int
    params: tuple[float, float, float, float]
    x: int
    y: int
    z: float

    @classmethod
    def from_message(cls, msg: Any) -> RawItem:
        p = (float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4))
        return cls(
            int(msg.seq),
            int(msg.frame),
            int(msg.command),
            int(msg.autocontinue),
            p,
            int(msg.x),
            int(msg.y),
            float(msg.z),
        )

    def message(self, target: tuple[int, int], current: bool) -> Any:
        return M.MAVLink_mission_item_int_message(
            target[0],
            target[1],
            self.seq,
            self.frame,
            self.command,
            int(current),
            self.autocontinue,
            *self.params,
            self.x,
            self.y,
            self.z,
            M.MAV_MISSION_TYPE_MISSION,
        )


class ItemRefused(Exception):
    """An item the sim refuses: ``code`` is the MAV_MISSION_RESULT for the ack."""

    def __init__(self, code: int, text: str) -> None:
        super().__init__(text)
        self.code = code


def to_plan_item(item: RawItem, packer: TelemetryPacker, home_ned_m: tuple[float, float, float]) -> PlanItem:
    """The executor's item for ``item`` (positions to local NED about the packer's origin), or ItemRefused."""
    cmd, p1, p2 = item.command, item.params[0], item.params[1]
    if item.frame == M.MAV_FRAME_MISSION:
        if cmd == M.MAV_CMD_DO_GRIPPER:
            action = round(p2) if math.isfinite(p2) else -1
            if action not in (M.GRIPPER_ACTION_RELEASE, M.GRIPPER_ACTION_GRAB):
                raise ItemRefused(M.MAV_MISSION_INVALID_PARAM2, f"gripper action {p2:g}: 0 release, 1 grab")
            return PlanItem("gripper", grab=action == M.GRIPPER_ACTION_GRAB)
        if cmd == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return PlanItem("rtl")
        if cmd in (M.MAV_CMD_NAV_DELAY, M.MAV_CMD_CONDITION_DELAY):
            # hold where the vehicle is for param1 s (MAVSDK's mission plugin sends loiter_time_s so)
            return PlanItem("waypoint", hold_s=max(0.0, p1) if math.isfinite(p1) else 0.0)
        if cmd in SKIPPED_DO:
            return PlanItem("skip")
        raise ItemRefused(M.MAV_MISSION_UNSUPPORTED, f"command {cmd} is not supported by the simulator")
    if item.frame not in GLOBAL_FRAMES:
        raise ItemRefused(M.MAV_MISSION_UNSUPPORTED_FRAME, f"frame {item.frame} is not supported")
    if cmd in SKIPPED_GLOBAL:
        return PlanItem("skip")
    if cmd not in (
        M.MAV_CMD_NAV_WAYPOINT,
        M.MAV_CMD_NAV_LOITER_UNLIM,
        M.MAV_CMD_NAV_LOITER_TIME,
        M.MAV_CMD_NAV_TAKEOFF,
        M.MAV_CMD_NAV_LAND,
    ):
        raise ItemRefused(M.MAV_MISSION_UNSUPPORTED, f"command {cmd} is not supported by the simulator")
    given = not (item.x == 0 and item.y == 0)  # lat/lon 0/0: "here" (QGC/MAVSDK send 0 for a take-off)
    if given:
        north, east, _ = packer.ned_of(item.x * 1e-7, item.y * 1e-7, packer.home_alt_m)
        if math.hypot(north - home_ned_m[0], east - home_ned_m[1]) > MAX_DISTANCE_M:
            raise ItemRefused(M.MAV_MISSION_INVALID, f"item {item.seq} is more than {MAX_DISTANCE_M:g} m from home")
    elif cmd in (M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_LOITER_UNLIM, M.MAV_CMD_NAV_LOITER_TIME):
        raise ItemRefused(M.MAV_MISSION_INVALID, f"item {item.seq}: a waypoint needs a latitude and longitude")
    else:
        north = east = NAN
    z = float(item.z)
    if not math.isfinite(z):
        down = NAN  # take-off: MIS_TAKEOFF_ALT
    elif item.frame in RELATIVE_FRAMES:
        down = home_ned_m[2] - z
    else:
        down = packer.home_alt_m - z
    pos = (north, east, down)
    if cmd == M.MAV_CMD_NAV_TAKEOFF:
        return PlanItem("takeoff", pos)
    if cmd == M.MAV_CMD_NAV_LAND:
        return PlanItem("land", (north, east, NAN))
    if cmd == M.MAV_CMD_NAV_LOITER_UNLIM:
        return PlanItem("waypoint", pos, hold_s=math.inf)
    hold_s = max(0.0, p1) if math.isfinite(p1) else 0.0  # WAYPOINT and LOITER_TIME: param1 time inside
    accept_m = max(0.0, p2) if cmd == M.MAV_CMD_NAV_WAYPOINT and math.isfinite(p2) else 0.0
    return PlanItem("waypoint", pos, hold_s=hold_s, acceptance_m=accept_m)


@dataclass
class _Transfer:
    """An upload (``getlist``) or a download (``sendlist``) in progress."""

    kind: str
    link: Any
    partner: tuple[int, int]
    mission_type: int
    count: int
    seq: int = 0
    items: list[RawItem] = field(default_factory=list)
    plan: list[PlanItem] = field(default_factory=list)
    #: the item uploaded with ``current`` set (PX4 starts there)
    current: int = 0
    last_recv_s: float = 0.0
    last_sent_s: float = 0.0


class MissionProtocol:
    """PX4's mission manager for the sim (see the module docstring). All calls from the sim's thread.

    :param send: send a message on a link (the server's, which records it)
    :param broadcast: send to every endpoint
    :param statustext: broadcast a STATUSTEXT
    :param clock: wall-clock seconds (the transfer timeouts; MISSION_CURRENT follows sim time)
    """

    def __init__(
        self,
        vehicle: SimVehicle,
        packer: TelemetryPacker,
        *,
        send: Callable[[Any, Any], None],
        broadcast: Callable[[Any], None],
        statustext: Callable[[int, str], None],
        clock: Callable[[], float],
    ) -> None:
        self.vehicle = vehicle
        self.packer = packer
        self._send, self._broadcast, self._text, self._clock = send, broadcast, statustext, clock
        #: the stored mission as uploaded
        self.items: list[RawItem] = []
        self._transfer: _Transfer | None = None
        #: (partner, seq) of the last item of the last completed upload: a repeated last item is acked again
        self._last_upload: tuple[tuple[int, int], int] | None = None
        self._next_poll_s = -math.inf
        self._next_current_s = -math.inf
        self._last_current: tuple[int, int, int] | None = None
        self._reached_seen = 0
        self._reached_repeats = REACHED_REPEATS
        self._last_reached = -1
        self.handlers: dict[str, Callable[[Any, Any], None]] = {
            "MISSION_COUNT": self.on_count,
            "MISSION_ITEM_INT": self.on_item_int,
            "MISSION_ITEM": self.on_float_form,
            "MISSION_REQUEST": self.on_float_form,
            "MISSION_REQUEST_LIST": self.on_request_list,
            "MISSION_REQUEST_INT": self.on_request_int,
            "MISSION_ACK": self.on_ack,
            "MISSION_CLEAR_ALL": self.on_clear_all,
            "MISSION_SET_CURRENT": self.on_set_current,
        }

    # --- helpers ------------------------------------------------------------------------------
    @staticmethod
    def _for_us(msg: Any) -> bool:
        # CHECK_SYSID_COMPID_MISSION: our system, and our component, the mission planner or all
        return bool(msg.target_system == 1 and msg.target_component in (0, 1, M.MAV_COMP_ID_MISSIONPLANNER))

    @staticmethod
    def _partner(msg: Any) -> tuple[int, int]:
        return int(msg.get_srcSystem()), int(msg.get_srcComponent())

    def _ack(self, link: Any, partner: tuple[int, int], result: int, mission_type: int) -> None:
        self._send(link, M.MAVLink_mission_ack_message(partner[0], partner[1], result, mission_type))

    def _request(self, t: _Transfer) -> None:
        t.last_sent_s = self._clock()
        self._send(t.link, M.MAVLink_mission_request_int_message(t.partner[0], t.partner[1], t.seq, t.mission_type))

    def _is_partner(self, t: _Transfer, link: Any, msg: Any) -> bool:
        return t.link is link and t.partner == self._partner(msg)

    @property
    def busy(self) -> bool:
        return self._transfer is not None

    # --- upload ------------------------------------------------------------------------------
    def on_count(self, link: Any, msg: Any) -> None:
        if not self._for_us(msg):
            return
        partner, mtype, count = self._partner(msg), int(msg.mission_type), int(msg.count)
        t = self._transfer
        if t is not None:
            if t.kind == "getlist" and self._is_partner(t, link, msg) and t.seq == 0:
                t.last_recv_s = self._clock()
                self._request(t)  # our first request was lost: again (handle_mission_count)
                return
            self._text(M.MAV_SEVERITY_CRITICAL, "WPM: REJ. CMD: Busy")
            self._ack(link, partner, M.MAV_MISSION_ERROR, mtype)
            return
        if mtype != M.MAV_MISSION_TYPE_MISSION:
            if count == 0:
                self._ack(link, partner, M.MAV_MISSION_ACCEPTED, mtype)  # nothing stored: cleared
                return
            self._text(M.MAV_SEVERITY_WARNING, f"Mission type {mtype} (geofence/rally) not supported by the simulator")
            self._ack(link, partner, M.MAV_MISSION_UNSUPPORTED, mtype)
            return
        if count > MAX_ITEMS:
            self._ack(link, partner, M.MAV_MISSION_NO_SPACE, mtype)
            return
        if count == 0:
            self._store([], [])
            self._ack(link, partner, M.MAV_MISSION_ACCEPTED, mtype)
            return
        self._transfer = _Transfer("getlist", link, partner, mtype, count, last_recv_s=self._clock())
        self._request(self._transfer)

    def on_item_int(self, link: Any, msg: Any) -> None:
        if not self._for_us(msg):
            return
        partner, mtype, seq = self._partner(msg), int(msg.mission_type), int(msg.seq)
        t = self._transfer
        if t is None:
            if self._last_upload == (partner, seq):
                # the partner missed our last ack and sent the last item again (handle_mission_item_both)
                self._ack(link, partner, M.MAV_MISSION_ACCEPTED, mtype)
            else:
                self._text(M.MAV_SEVERITY_CRITICAL, "IGN MISSION_ITEM: No transfer")
                self._ack(link, partner, M.MAV_MISSION_ERROR, mtype)
            return
        if not self._is_partner(t, link, msg):
            self._text(M.MAV_SEVERITY_CRITICAL, "REJ. MIS ITEM: partner id mismatch")
            return
        if t.kind != "getlist":
            self._text(M.MAV_SEVERITY_CRITICAL, "IGN MISSION_ITEM: Busy")
            self._ack(link, partner, M.MAV_MISSION_ERROR, mtype)
            return
        if mtype != t.mission_type:
            self._ack(link, partner, M.MAV_MISSION_ERROR, mtype)
            return
        t.last_recv_s = self._clock()
        if seq != t.seq:
            return  # not the one requested: ignored, the retry asks again
        raw = RawItem.from_message(msg)
        try:
            item = to_plan_item(raw, self.packer, tuple(self.vehicle.state.home_pos_ned_m))  # type: ignore[arg-type]
        except ItemRefused as exc:
            self._text(M.MAV_SEVERITY_CRITICAL, f"Mission item {seq} refused: {exc}")
            self._ack(link, partner, exc.code, mtype)
            self._transfer = None
            return
        t.items.append(raw)
        t.plan.append(item)
        if int(msg.current):
            t.current = seq
        t.seq += 1
        if t.seq < t.count:
            self._request(t)
            return
        self._transfer = None
        self._store(t.items, t.plan, t.current)
        self._last_upload = (partner, seq)
        self._ack(link, partner, M.MAV_MISSION_ACCEPTED, mtype)

    def _store(self, items: list[RawItem], plan: list[PlanItem], current: int = 0) -> None:
        self.items = list(items)
        self.vehicle.upload_mission(plan, current)
        self._reached_seen = 0
        self._last_reached = -1
        self._next_current_s = self._next_poll_s = -math.inf  # a MISSION_CURRENT for the new mission at once

    def on_float_form(self, link: Any, msg: Any) -> None:
        """MISSION_ITEM / MISSION_REQUEST: the deprecated float forms (see the module docstring)."""
        if not self._for_us(msg):
            return
        partner = self._partner(msg)
        t = self._transfer
        if t is not None and self._is_partner(t, link, msg):
            self._transfer = None
        self._text(M.MAV_SEVERITY_WARNING, f"{msg.get_type()} not supported, use the _INT messages")
        self._ack(link, partner, M.MAV_MISSION_UNSUPPORTED, int(msg.mission_type))

    # --- download ---------------------------------------------------------------------------
    def on_request_list(self, link: Any, msg: Any) -> None:
        if not self._for_us(msg):
            return
        partner, mtype = self._partner(msg), int(msg.mission_type)
        t = self._transfer
        if t is not None and not (t.kind == "sendlist" and self._is_partner(t, link, msg)):
            self._text(M.MAV_SEVERITY_INFO, "Mission download request ignored, already active")
            return
        count = len(self.items) if mtype == M.MAV_MISSION_TYPE_MISSION else 0
        self._transfer = None
        if count > 0:
            self._transfer = _Transfer("sendlist", link, partner, mtype, count, last_recv_s=self._clock())
        self._send(link, M.MAVLink_mission_count_message(partner[0], partner[1], count, mtype))

    def on_request_int(self, link: Any, msg: Any) -> None:
        if not self._for_us(msg):
            return
        t = self._transfer
        if t is None:
            return  # PX4: silently ignored ("some OSDs have buggy mission protocol implementations")
        if not self._is_partner(t, link, msg):
            self._text(M.MAV_SEVERITY_CRITICAL, "WPM: REJ. CMD: partner id mismatch")
            return
        if t.kind != "sendlist":
            self._text(M.MAV_SEVERITY_CRITICAL, "WPM: REJ. CMD: Busy")
            return
        if int(msg.mission_type) != t.mission_type:
            return
        t.last_recv_s = self._clock()
        seq = int(msg.seq)
        if seq == t.seq and t.seq < t.count:
            t.seq += 1
        elif seq != t.seq - 1:  # neither the next nor the last one again
            self._transfer = None
            self._ack(link, t.partner, M.MAV_MISSION_ERROR, t.mission_type)
            self._text(M.MAV_SEVERITY_CRITICAL, "WPM: REJ. CMD: Req. WP was unexpected")
            return
        if seq >= len(self.items):
            self._transfer = None
            self._ack(link, t.partner, M.MAV_MISSION_ERROR, t.mission_type)
            return
        current = self.vehicle.mission_status().current
        self._send(link, self.items[seq].message(t.partner, current == seq))

    def on_ack(self, link: Any, msg: Any) -> None:
        if not self._for_us(msg):
            return
        t = self._transfer
        if t is None or not self._is_partner(t, link, msg):
            return
        if t.kind == "sendlist" and int(msg.mission_type) == t.mission_type:
            self._transfer = None  # done (or given up by the partner): idle either way
        elif t.kind == "getlist" and msg.type == M.MAV_MISSION_OPERATION_CANCELLED:
            self._transfer = None

    # --- clear, set current ---------------------------------------------------------------------
    def on_clear_all(self, link: Any, msg: Any) -> None:
        if not self._for_us(msg):
            return
        if self._transfer is not None:
            self._text(M.MAV_SEVERITY_CRITICAL, "WPM: IGN CLEAR CMD: Busy")
            return
        mtype = int(msg.mission_type)
        if mtype in (M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_ALL):
            self._store([], [])
        self._ack(link, self._partner(msg), M.MAV_MISSION_ACCEPTED, mtype)

    def on_set_current(self, link: Any, msg: Any) -> None:
        if not self._for_us(msg):
            return
        if self._transfer is not None:
            self._text(M.MAV_SEVERITY_CRITICAL, "WPM: IGN WP CURR CMD: Busy")
            return
        if not self.vehicle.set_mission_current(int(msg.seq)):
            self._text(M.MAV_SEVERITY_CRITICAL, "WPM: WP CURR CMD: Not in list")
            return
        self._next_current_s = self._next_poll_s = -math.inf

    # --- the service tick -----------------------------------------------------------------------
    def service(self, now_sim_s: float) -> None:
        """Retries and timeouts of a transfer (wall clock); MISSION_CURRENT and MISSION_ITEM_REACHED
        when due (sim time, as the telemetry streams)."""
        now = self._clock()
        t = self._transfer
        if t is not None:
            if now - t.last_recv_s > PROTOCOL_TIMEOUT_S:
                self._transfer = None
                self._text(M.MAV_SEVERITY_CRITICAL, "Operation timeout")
            elif t.kind == "getlist" and now - t.last_sent_s > RETRY_TIMEOUT_S:
                self._request(t)
        now = now_sim_s
        if now < self._next_poll_s:
            return
        self._next_poll_s = now + POLL_PERIOD_S
        status = self.vehicle.mission_status()
        current = (status.current, status.count, status.state)
        changed = current != self._last_current
        for seq, _t_s in status.reached_log[self._reached_seen :]:
            self._broadcast(M.MAVLink_mission_item_reached_message(seq))
            self._last_reached = seq
            self._reached_repeats = 0
            changed = True
        self._reached_seen = len(status.reached_log)
        if changed or now >= self._next_current_s:
            self._last_current = current
            self._next_current_s = now + CURRENT_PERIOD_S
            total = status.count if status.count > 0 else 65535
            self._broadcast(M.MAVLink_mission_current_message(status.current, total, status.state, 0))
            if not changed and self._last_reached >= 0 and self._reached_repeats < REACHED_REPEATS:
                self._reached_repeats += 1
                self._broadcast(M.MAVLink_mission_item_reached_message(self._last_reached))
