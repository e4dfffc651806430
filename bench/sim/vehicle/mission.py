"""The simulated autopilot's mission executor: a plan of items in local NED and the state machine over it.

This is PX4's navigator (``src/modules/navigator/mission.cpp``, ``mission_base.cpp``,
``mission_block.cpp``) cut down to the items a hover or a grasp needs. The MAVLink mission protocol
(:mod:`bench.sim.mavlink.mission`) turns uploaded MISSION_ITEM_INTs into a :data:`Plan`; a lockstep
flight hands one directly (:meth:`bench.sim.vehicle.vehicle.SimVehicle.upload_mission`). The
commander runs the :class:`MissionRunner` in AUTO.MISSION (and, over :func:`rtl_plan`, in AUTO.RTL)
at its 100 Hz update.

Items (``PlanItem.kind``):

- ``takeoff``: climb at MPC_TKO_SPEED to ``pos_ned_m[2]`` over where the vehicle is;
- ``waypoint``: fly to ``pos_ned_m``; reached within ``acceptance_m`` (horizontal and vertical),
  then hold ``hold_s`` there (PX4: ``time_inside``, MAV_CMD_NAV_WAYPOINT param1) before the next;
- ``land``: descend at MPC_LAND_SPEED over ``pos_ned_m[:2]`` (NaN: here); done at touchdown;
- ``gripper``: grab (``grab`` True) or release, at once (PX4 issues the DO_GRIPPER as a vehicle
  command and goes on, ``mission_block.cpp`` ``issue_command``);
- ``rtl``: the return of :func:`rtl_plan` (climb, fly home, descend, land), then the mission ends;
- ``skip``: a DO item PX4 accepts but this vehicle has nothing to do for (speed, camera, gimbal).

Every item is *reached* when it is complete (a waypoint after its hold: PX4's
``is_mission_item_reached_or_completed``) and the next becomes *current*: the MAVLink face reports
both (MISSION_ITEM_REACHED, MISSION_CURRENT). On the ground with a first item that is not a take-off,
the vehicle first climbs straight up to the item's altitude (PX4's ``do_need_vertical_takeoff``),
at least MIS_TAKEOFF_ALT. At the end of a mission without a landing the vehicle holds at the last
item, still in AUTO.MISSION (PX4: "Mission finished, loitering").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

from bench.model.control import Vec3

NAN = float("nan")
#: acceptance radius when an item gives none (m). PX4's NAV_ACC_RAD default (10 m) is for fields; the
#: bench flies indoors and takes the offboard script's tolerance instead
DEFAULT_ACCEPT_M = 0.2
#: MAV_MISSION_STATE as MISSION_CURRENT reports it (mavlink common.xml)
STATE_NO_MISSION, STATE_NOT_STARTED, STATE_ACTIVE, STATE_PAUSED, STATE_COMPLETE = 1, 2, 3, 4, 5

ItemKind = Literal["takeoff", "waypoint", "land", "gripper", "rtl", "skip"]


@dataclass(frozen=True)
class PlanItem:
    """One mission item in local NED (m, from the NED origin); NaN where the item leaves it open."""

    kind: ItemKind
    pos_ned_m: Vec3 = (NAN, NAN, NAN)
    hold_s: float = 0.0
    acceptance_m: float = 0.0
    grab: bool = False

    @property
    def accept_m(self) -> float:
        return self.acceptance_m if self.acceptance_m > 0.0 else DEFAULT_ACCEPT_M


Plan = tuple[PlanItem, ...]


@dataclass(frozen=True)
class MissionStatus:
    """A mission's progress: items, the current one, the last reached (-1: none), every reach (seq, t_s)."""

    count: int
    current: int
    reached: int
    reached_log: tuple[tuple[int, float], ...]
    #: MAV_MISSION_STATE
    state: int
    finished: bool


def rtl_plan(here_ned_m: Vec3, home_ned_m: Vec3, return_alt_m: float, descend_alt_m: float) -> Plan:
    """PX4's RTL, simplified (``src/modules/navigator/rtl_direct.cpp``): climb to RTL_RETURN_ALT above home
    (or stay higher), fly home at that altitude, descend to RTL_DESCEND_ALT, land there."""
    hx, hy, hz = home_ned_m
    return_z = min(here_ned_m[2], hz - return_alt_m)  # NED: up is negative
    descend_z = max(return_z, hz - descend_alt_m)
    return (
        PlanItem("waypoint", (here_ned_m[0], here_ned_m[1], return_z), acceptance_m=0.3),
        PlanItem("waypoint", (hx, hy, return_z), acceptance_m=0.3),
        PlanItem("waypoint", (hx, hy, descend_z), acceptance_m=0.3),
        PlanItem("land", (hx, hy, NAN)),
    )


@dataclass(frozen=True)
class Step:
    """What the runner asks of the commander for this update."""

    #: fly: go to ``pos_ned_m`` (NaN z: descend at the land speed); idle: nothing to fly (done or waiting)
    action: Literal["fly", "land", "hold", "gripper", "done"]
    pos_ned_m: Vec3 = (NAN, NAN, NAN)
    climb_max_m_s: float = math.inf
    grab: bool = False


@dataclass
class MissionRunner:
    """Progress through a :data:`Plan`: the current item, the last reached, and where in an item it is."""

    plan: Plan = ()
    current: int = 0
    #: the last item reached (-1: none yet)
    reached: int = -1
    finished: bool = False
    started: bool = False
    #: seq -> when it was reached (s), in order (the MAVLink face sends MISSION_ITEM_REACHED for each)
    reached_log: list[tuple[int, float]] = field(default_factory=list)
    _arrived_s: float | None = None
    _anchor: Vec3 | None = None  # where a take-off or land item started (its x, y)
    _gripper_done: bool = False
    _sub: MissionRunner | None = None  # an RTL item's own plan

    def load(self, plan: Sequence[PlanItem], current: int = 0) -> None:
        self.plan = tuple(plan)
        self.reset(current)

    def reset(self, current: int = 0) -> None:
        self.current = max(0, min(current, max(0, len(self.plan) - 1)))
        self.reached = -1
        self.finished = False
        self.started = False
        self.reached_log = []
        self._enter()

    def set_current(self, seq: int) -> bool:
        """MISSION_SET_CURRENT: go on from ``seq`` (False if not in the plan)."""
        if not 0 <= seq < len(self.plan):
            return False
        self.current = seq
        self.finished = False
        self._enter()
        return True

    def state(self, active: bool, paused: bool) -> int:
        """MAV_MISSION_STATE (PX4's ``MavlinkMissionManager::get_mission_state``)."""
        if not self.plan:
            return STATE_NO_MISSION
        if self.finished:
            return STATE_COMPLETE
        if not self.started:
            return STATE_NOT_STARTED
        return STATE_ACTIVE if active else STATE_PAUSED if paused else STATE_NOT_STARTED

    def resume(self) -> None:
        """Back in AUTO.MISSION after a pause: the current item again from its start (PX4 repositions to it)."""
        self._enter()

    def _enter(self) -> None:
        self._arrived_s = None
        self._anchor = None
        self._gripper_done = False
        self._sub = None

    def _reach(self, t_s: float) -> None:
        self.reached = self.current
        self.reached_log.append((self.current, t_s))
        if self.current + 1 >= len(self.plan):
            self.finished = True
        else:
            self.current += 1
        self._enter()

    def step(
        self,
        t_s: float,
        pos_ned_m: Vec3,
        landed: bool,
        *,
        home_ned_m: Vec3,
        takeoff_alt_m: float,
        tko_speed_m_s: float,
        rtl_alt_m: tuple[float, float],
    ) -> Step:
        """Advance over every item complete now (DO items take no time) and say what to fly."""
        self.started = True
        for _ in range(len(self.plan) + 1):
            if self.finished or not self.plan:
                return Step("done")
            item = self.plan[self.current]
            step = self._item_step(item, t_s, pos_ned_m, landed, home_ned_m, takeoff_alt_m, tko_speed_m_s, rtl_alt_m)
            if step is not None:
                return step
            self._reach(t_s)
        return Step("done")

    def _item_step(
        self,
        item: PlanItem,
        t_s: float,
        pos: Vec3,
        landed: bool,
        home: Vec3,
        takeoff_alt_m: float,
        tko_speed_m_s: float,
        rtl_alt_m: tuple[float, float],
    ) -> Step | None:
        """The step for ``item``, or None when it is complete."""
        if item.kind == "skip":
            return None
        if item.kind == "gripper":
            if not self._gripper_done:
                self._gripper_done = True
                return Step("gripper", grab=item.grab)
            return None
        if item.kind == "rtl":
            if self._sub is None:
                self._sub = MissionRunner(rtl_plan(pos, home, *rtl_alt_m))
            sub = self._sub.step(
                t_s,
                pos,
                landed,
                home_ned_m=home,
                takeoff_alt_m=takeoff_alt_m,
                tko_speed_m_s=tko_speed_m_s,
                rtl_alt_m=rtl_alt_m,
            )
            return None if sub.action == "done" else sub
        if item.kind == "land":
            if self._anchor is None:
                if landed:
                    return None  # on the ground already: nothing to land
                x, y = item.pos_ned_m[0], item.pos_ned_m[1]
                self._anchor = (pos[0] if math.isnan(x) else x, pos[1] if math.isnan(y) else y, NAN)
            if landed and self._arrived_s is not None:
                return None
            if not landed:
                self._arrived_s = t_s  # airborne seen during this item: a touchdown completes it
            return Step("land", self._anchor)
        if item.kind == "takeoff":
            if self._anchor is None:
                # straight up from here; NaN altitude: MIS_TAKEOFF_ALT; already higher: stay (takeoff.cpp)
                z = item.pos_ned_m[2] if not math.isnan(item.pos_ned_m[2]) else home[2] - takeoff_alt_m
                self._anchor = (pos[0], pos[1], min(pos[2], z))
            if abs(pos[2] - self._anchor[2]) <= item.accept_m:
                return None
            return Step("fly", self._anchor, climb_max_m_s=tko_speed_m_s)
        if self._anchor is None:
            self._anchor = pos
        # waypoint: an open axis (NaN) stays where the item started
        tx, ty, tz = (a if math.isnan(v) else v for a, v in zip(self._anchor, item.pos_ned_m, strict=True))
        if landed:
            # on the ground with a waypoint to fly to: climb straight up first (PX4's do_need_vertical_takeoff)
            return Step("fly", (pos[0], pos[1], min(tz, home[2] - takeoff_alt_m)), climb_max_m_s=tko_speed_m_s)
        if self._arrived_s is None:
            if math.hypot(pos[0] - tx, pos[1] - ty) <= item.accept_m and abs(pos[2] - tz) <= item.accept_m:
                self._arrived_s = t_s
            else:
                return Step("fly", (tx, ty, tz))
        if t_s - self._arrived_s >= item.hold_s:
            return None
        return Step("fly", (tx, ty, tz))
