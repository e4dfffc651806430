"""PX4-like commander of the simulated autopilot: arming, flight modes, failsafes.

Modes (PX4 custom_mode): POSCTL (3, holds position: the sim has no sticks), OFFBOARD (6), and
AUTO (4) with the sub-modes TAKEOFF (2), LOITER (3, MAVSDK "Hold"), MISSION (4: the uploaded plan,
:mod:`bench.sim.vehicle.mission`), RTL (5: climb to RTL_RETURN_ALT, fly home, descend to
RTL_DESCEND_ALT, land) and LAND (6). Other modes answer UNSUPPORTED. AUTO.LOITER during a mission
pauses it; AUTO.MISSION again resumes at the current item.

Failsafes, checked at the commander's 100 Hz update while armed and in the air:

- offboard setpoints older than ``COM_OF_LOSS_T`` in OFFBOARD -> AUTO.LOITER (hold);
- no GCS heartbeat for ``COM_DL_LOSS_T`` s (only once one was seen) -> AUTO.LAND;
- battery below ``BAT_LOW_THR``: a warning; below ``BAT_CRIT_THR`` -> AUTO.LAND.

Landing: the vehicle's land detector says ``landed``; after a touchdown the motors go to idle
and the vehicle disarms after ``COM_DISARM_LAND`` s (<= 0: never).

Flight termination (MAV_CMD_DO_FLIGHTTERMINATION, :meth:`Commander.terminate`): as PX4's Commander
(``src/modules/commander/Commander.cpp``, ``VEHICLE_CMD_DO_FLIGHTTERMINATION``): param1 > 0.5 on an
armed vehicle enters NAVIGATION_STATE_TERMINATION, which puts the outputs to their failsafe values
(a multicopter's motors stop, in the air too); DENIED when disarmed, and param1 <= 0.5 (undoing it)
is DENIED too. The state latches: nothing arms, takes off or flies again until the simulator is
restarted (PX4: until a reboot). Unlike PX4, which keeps reporting armed, the twin reports disarmed
at once, since its motors are stopped either way.

The commander decides *what* to fly; it hands the flight controller a :class:`Target`.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

from bench.model.control import Vec3
from bench.sim.vehicle.mission import MissionRunner, PlanItem, Step, rtl_plan

NAN = float("nan")

MAIN_MANUAL, MAIN_ALTCTL, MAIN_POSCTL, MAIN_AUTO, MAIN_ACRO, MAIN_OFFBOARD, MAIN_STABILIZED = 1, 2, 3, 4, 5, 6, 7
SUB_READY, SUB_TAKEOFF, SUB_LOITER, SUB_MISSION, SUB_RTL, SUB_LAND = 1, 2, 3, 4, 5, 6

MAIN_NAMES = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD", 7: "STABILIZED"}
SUB_NAMES = {1: "READY", 2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND"}

# MAV_LANDED_STATE
LANDED_ON_GROUND, LANDED_IN_AIR, LANDED_TAKEOFF, LANDED_LANDING = 1, 2, 3, 4
# MAV_SEVERITY
SEV_EMERGENCY, SEV_CRITICAL, SEV_WARNING, SEV_NOTICE, SEV_INFO = 0, 2, 4, 5, 6

#: offboard takeoff from the ground needs a setpoint at least this far above the vehicle (m)
OFFBOARD_TAKEOFF_M = 0.3
#: AUTO.TAKEOFF is complete within this height of its target (m)
TAKEOFF_ACCEPT_M = 0.1
EVENT_QUEUE = 100


class CommandResult(enum.Enum):
    """Outcome of a command; the values are MAV_RESULT."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4
    IN_PROGRESS = 5


Reply = tuple[CommandResult, str]


def mode_name(main: int, sub: int) -> str:
    """PX4-style mode name, e.g. ``AUTO.LOITER``, ``OFFBOARD``."""
    name = MAIN_NAMES.get(main, f"MODE{main}")
    return f"{name}.{SUB_NAMES.get(sub, sub)}" if main == MAIN_AUTO else name


@dataclass(frozen=True)
class OffboardSetpoint:
    """The last SET_POSITION_TARGET_LOCAL_NED: NaN entries are not commanded."""

    time_s: float
    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    yaw_rad: float


@dataclass(frozen=True)
class Target:
    """What the flight controller flies.

    ``kind``: ``off`` (motors stopped), ``idle`` (armed on the ground: idle thrust), ``fly``.
    A NaN position axis is velocity-controlled by ``vel_ned_m_s``; on a position axis the velocity
    is a feed-forward. ``yaw_rad`` NaN keeps the heading; ``climb_max_m_s`` caps the climb speed.
    """

    kind: Literal["off", "idle", "fly"]
    pos_ned_m: Vec3 = (NAN, NAN, NAN)
    vel_ned_m_s: Vec3 = (0.0, 0.0, 0.0)
    yaw_rad: float = NAN
    climb_max_m_s: float = math.inf


OFF = Target("off")
IDLE = Target("idle")


class Commander:
    """Mode and arming state machine; every public method returns quickly and never blocks.

    :param params: the live parameter view (read on use, so changes apply at once)
    """

    def __init__(self, params: Mapping[str, float], home_ned_m: Vec3 = (0.0, 0.0, 0.0)) -> None:
        self._p = params
        self.armed = False
        self.main_mode, self.sub_mode = MAIN_AUTO, SUB_LOITER
        self.flying = False
        self.crashed: str | None = None
        #: the flight was terminated (MAV_CMD_DO_FLIGHTTERMINATION): motors off, latched until restart
        self.terminated = False
        #: home: where the vehicle boots, then where it was armed (PX4 sets home at arming)
        self.home_ned_m: Vec3 = home_ned_m
        self._events: deque[tuple[int, str]] = deque(maxlen=EVENT_QUEUE)
        self._target = OFF
        self._offboard: OffboardSetpoint | None = None
        self._last_gcs_s: float | None = None
        self._gcs_failsafe = False
        self._bat_warned = self._bat_failsafe = False
        self._airborne_seen = False
        self._touchdown_s: float | None = None
        self._takeoff_z = NAN
        # latest vehicle status (observe())
        self._t = 0.0
        self._pos: Vec3 = home_ned_m
        self._yaw = 0.0
        self._landed = True
        self._battery = 1.0
        #: the uploaded mission and its progress; the RTL in progress (AUTO.RTL)
        self.mission = MissionRunner()
        self._rtl: MissionRunner | None = None
        self._auto_landing = False
        #: how a mission's DO_GRIPPER reaches the gripper (the vehicle sets it)
        self.on_gripper: Callable[[bool], Reply] | None = None

    # --- events ---------------------------------------------------------------------------------
    def emit(self, severity: int, text: str) -> None:
        """Queue a STATUSTEXT-like event."""
        self._events.append((severity, text))

    def pop_events(self) -> list[tuple[int, str]]:
        """Events since the last call, oldest first."""
        out = list(self._events)
        self._events.clear()
        return out

    # --- reading --------------------------------------------------------------------------------
    @property
    def mode_name(self) -> str:
        return mode_name(self.main_mode, self.sub_mode)

    @property
    def target(self) -> Target:
        return self._target

    def landed_state(self, landed: bool) -> int:
        """MAV_LANDED_STATE for the current mode."""
        if landed:
            return LANDED_ON_GROUND
        if self.main_mode == MAIN_AUTO and self.sub_mode == SUB_TAKEOFF:
            return LANDED_TAKEOFF
        if self.main_mode == MAIN_AUTO and (self.sub_mode == SUB_LAND or self._auto_landing):
            return LANDED_LANDING
        return LANDED_IN_AIR

    def offboard_fresh(self) -> bool:
        """A setpoint newer than COM_OF_LOSS_T exists."""
        sp = self._offboard
        return sp is not None and self._t - sp.time_s <= self._p["COM_OF_LOSS_T"]

    # --- commands -------------------------------------------------------------------------------
    def arm(self, force: bool = False) -> Reply:
        if self.crashed:
            return self._deny(f"Arming denied: vehicle crashed ({self.crashed})")
        if self.terminated:
            return self._deny("Arming denied: flight terminated (restart the vehicle)")
        if self.armed:
            return CommandResult.ACCEPTED, ""
        if not force:
            if not self._landed:
                return self._deny("Arming denied: not landed")
            if self._battery < self._p["BAT_CRIT_THR"]:
                return self._deny(f"Arming denied: battery critical ({100 * self._battery:.0f} %)")
        self.armed = True
        self.flying = False
        self._airborne_seen = not self._landed
        self._touchdown_s = None
        self.home_ned_m = self._pos
        self.emit(SEV_INFO, "Armed" + (" (forced)" if force else ""))
        if not self._landed:  # forced arming in the air: hold where it is
            self._start_flying()
            self._hold_here()
        self._retarget()
        return CommandResult.ACCEPTED, ""

    def disarm(self, force: bool = False) -> Reply:
        if not self.armed:
            return CommandResult.ACCEPTED, ""
        if not self._landed and not force:
            return self._deny("Disarming denied: not landed")
        self._disarm("Disarmed" + (" (forced, in the air)" if not self._landed else ""))
        return CommandResult.ACCEPTED, ""

    def takeoff(self, alt_m: float | None = None) -> Reply:
        if self.crashed:
            return self._deny("Takeoff denied: vehicle crashed")
        if not self.armed:
            return self._deny("Takeoff denied: arm first")
        alt = self._p["MIS_TAKEOFF_ALT"] if alt_m is None or math.isnan(alt_m) else float(alt_m)
        if not math.isfinite(alt) or alt > 1000.0:
            return self._deny(f"Takeoff denied: invalid altitude {alt_m!r}")
        here_m = self.home_ned_m[2] - self._pos[2]  # above home
        if alt < here_m:
            # PX4's navigator does not refuse a take-off altitude below the vehicle (a ground station's
            # AMSL below home, say): it raises it to where the vehicle is and says so
            # (src/modules/navigator/takeoff.cpp, Takeoff::set_takeoff_position: "Already higher than
            # takeoff altitude", not descending). With nothing to climb the take-off is complete at
            # once, and on the ground the vehicle idles in Hold.
            self.emit(SEV_CRITICAL, "Already higher than takeoff altitude")
            alt = here_m
            if self._landed:
                self._set_mode(MAIN_AUTO, SUB_LOITER)
                return CommandResult.ACCEPTED, ""
        self._takeoff_z = self.home_ned_m[2] - alt
        self._set_mode(MAIN_AUTO, SUB_TAKEOFF)
        self._start_flying()
        self._target = Target(
            "fly",
            (self._pos[0], self._pos[1], self._takeoff_z),
            yaw_rad=self._yaw,
            climb_max_m_s=self._p["MPC_TKO_SPEED"],
        )
        return CommandResult.ACCEPTED, ""

    def terminate(self, engage: bool = True) -> Reply:
        """MAV_CMD_DO_FLIGHTTERMINATION (see the module docstring): motors stopped now, latched."""
        if not engage:
            return self._deny("Flight termination cannot be undone")
        if not self.armed:
            return self._deny("Flight termination denied: not armed")
        self.terminated = True
        self.emit(SEV_EMERGENCY, "Flight termination active: motors stopped")
        self._disarm("Disarmed: flight termination")
        return CommandResult.ACCEPTED, ""

    def land(self) -> Reply:
        if self.crashed:
            return self._deny("Land denied: vehicle crashed")
        if not self.armed:
            return self._deny("Land denied: not armed")
        self._enter_land("")
        return CommandResult.ACCEPTED, ""

    def set_mode(self, main: int, sub: int = 0) -> Reply:
        if self.crashed:
            return self._deny("Mode change denied: vehicle crashed")
        if main == MAIN_AUTO and sub == SUB_TAKEOFF:
            return self.takeoff(None)
        if main == MAIN_AUTO and sub == SUB_LAND:
            if not self.armed:
                self._set_mode(MAIN_AUTO, SUB_LAND)
                return CommandResult.ACCEPTED, ""
            return self.land()
        if (main == MAIN_AUTO and sub == SUB_LOITER) or main == MAIN_POSCTL:
            self._set_mode(main, SUB_LOITER if main == MAIN_AUTO else 0)
            self._hold_here()
            return CommandResult.ACCEPTED, ""
        if main == MAIN_AUTO and sub == SUB_MISSION:
            return self._enter_mission()
        if main == MAIN_AUTO and sub == SUB_RTL:
            return self.return_to_launch()
        if main == MAIN_OFFBOARD:
            if not self.offboard_fresh():
                return self._deny("Offboard denied: no recent setpoint")
            self._set_mode(MAIN_OFFBOARD, 0)
            self._retarget()
            return CommandResult.ACCEPTED, ""
        return CommandResult.UNSUPPORTED, f"Mode {mode_name(main, sub)} not supported by the simulator"

    # --- missions (PX4's navigator: src/modules/navigator/mission.cpp) ---------------------------------
    def upload_mission(self, plan: Sequence[PlanItem], current: int = 0) -> None:
        """A new mission (PX4 takes it at once; in AUTO.MISSION the vehicle flies it from ``current``)."""
        self.mission.load(plan, current)
        if self.main_mode == MAIN_AUTO and self.sub_mode == SUB_MISSION and self.flying and not plan:
            self._hold_here()

    def set_mission_current(self, seq: int) -> bool:
        """MISSION_SET_CURRENT / DO_SET_MISSION_CURRENT: False if ``seq`` is not in the mission."""
        return self.mission.set_current(seq)

    def mission_start(self, first: int | None = None) -> Reply:
        """MAV_CMD_MISSION_START: AUTO.MISSION from ``first`` (None: the current item), and arm
        (PX4's Commander, ``VEHICLE_CMD_MISSION_START``: mode transition, then ``arm(MISSION_START)``)."""
        if not self.mission.plan:
            return self._deny("Mission start denied: no valid mission")
        if first is not None and not self.mission.set_current(first):
            return self._deny(f"Mission start denied: item {first} is not in the mission")
        reply = self._enter_mission()
        if reply[0] != CommandResult.ACCEPTED:
            return reply
        return self.arm()

    def _enter_mission(self) -> Reply:
        if not self.mission.plan:
            return self._deny("Mode AUTO.MISSION denied: no valid mission")
        if self.mission.finished:
            self.mission.reset(0)  # PX4 starts a finished mission over
        elif self.mission.started:
            self.mission.resume()
        self._set_mode(MAIN_AUTO, SUB_MISSION)
        if self.flying:
            self._target = Target("fly", self._pos, yaw_rad=self._yaw)  # until the next update
        return CommandResult.ACCEPTED, ""

    def return_to_launch(self) -> Reply:
        """AUTO.RTL (MAV_CMD_NAV_RETURN_TO_LAUNCH): climb, fly home, descend, land (:func:`rtl_plan`)."""
        if self.crashed:
            return self._deny("RTL denied: vehicle crashed")
        if not self.armed or not self.flying or self._landed:
            return self._deny("RTL denied: not flying")
        self._rtl = MissionRunner(rtl_plan(self._pos, self.home_ned_m, *self._rtl_alts()))
        self._set_mode(MAIN_AUTO, SUB_RTL)
        return CommandResult.ACCEPTED, ""

    def mission_active(self) -> bool:
        return self.main_mode == MAIN_AUTO and self.sub_mode == SUB_MISSION

    def mission_paused(self) -> bool:
        m = self.mission
        return self.main_mode == MAIN_AUTO and self.sub_mode == SUB_LOITER and m.started and not m.finished

    def _rtl_alts(self) -> tuple[float, float]:
        return float(self._p.get("RTL_RETURN_ALT", 3.0)), float(self._p.get("RTL_DESCEND_ALT", 2.0))

    def _run_auto(self, t_s: float) -> None:
        """AUTO.MISSION / AUTO.RTL: one step of the plan (DO items all at once, as the navigator's cycle)."""
        rtl = self.sub_mode == SUB_RTL
        runner = self._rtl if rtl else self.mission
        if runner is None:
            return
        was_finished = runner.finished
        step = self._plan_step(runner, t_s)
        while step.action == "gripper":
            if self.on_gripper is not None:
                result, text = self.on_gripper(step.grab)
                if result != CommandResult.ACCEPTED:
                    self.emit(SEV_WARNING, f"Mission: gripper failed ({text or result.name}), continuing")
            step = self._plan_step(runner, t_s)
        self._auto_landing = step.action == "land"
        if step.action in ("fly", "land"):
            if not self.flying:
                if self._landed and step.action == "land":
                    return
                self._start_flying()
            if step.action == "fly":
                self._target = Target("fly", step.pos_ned_m, yaw_rad=self._yaw_hold(), climb_max_m_s=step.climb_max_m_s)
            else:
                x, y, _ = step.pos_ned_m
                self._target = Target(
                    "fly", (x, y, NAN), (0.0, 0.0, self._p["MPC_LAND_SPEED"]), yaw_rad=self._yaw_hold()
                )
        elif step.action == "done" and not was_finished and not rtl:
            # the end without a landing: hold at the last item, still in AUTO.MISSION (mission.cpp)
            self.emit(SEV_INFO, "Mission finished" if self._landed else "Mission finished, loitering")

    def _plan_step(self, runner: MissionRunner, t_s: float) -> Step:
        return runner.step(
            t_s,
            self._pos,
            self._landed,
            home_ned_m=self.home_ned_m,
            takeoff_alt_m=self._p["MIS_TAKEOFF_ALT"],
            tko_speed_m_s=self._p["MPC_TKO_SPEED"],
            rtl_alt_m=self._rtl_alts(),
        )

    def _yaw_hold(self) -> float:
        """The heading an auto target keeps: the one it already has, else the vehicle's."""
        yaw = self._target.yaw_rad
        return yaw if not math.isnan(yaw) else self._yaw

    def offboard_setpoint(self, sp: OffboardSetpoint) -> None:
        """Store a validated offboard setpoint (the vehicle checks it)."""
        self._offboard = sp
        if self.main_mode == MAIN_OFFBOARD:
            self._retarget()

    def gcs_heartbeat(self, t_s: float) -> None:
        self._last_gcs_s = t_s
        self._gcs_failsafe = False

    def crash(self, reason: str) -> None:
        """The physics ended the run: motors off, disarmed, one emergency event."""
        if self.crashed:
            return
        self.crashed = reason
        self.emit(SEV_EMERGENCY, f"Crash detected: {reason}")
        if self.armed:
            self._disarm("Disarmed: crash")

    def battery_set(self, remaining: float) -> None:
        """Re-arm the battery warnings after a battery change (a sim hook)."""
        self._battery = remaining
        self._bat_warned = self._bat_failsafe = False

    # --- the 100 Hz update -------------------------------------------------------------------------
    def observe(self, t_s: float, pos_est: Vec3, yaw_est: float, landed: bool, battery_remaining: float) -> None:
        """Take the vehicle's status (time, estimated position and heading, land detector, charge)."""
        self._t, self._pos, self._yaw, self._landed, self._battery = t_s, pos_est, yaw_est, landed, battery_remaining

    def update(self, t_s: float, pos_est: Vec3, yaw_est: float, landed: bool, battery_remaining: float) -> Target:
        """Observe the status, run the failsafes and the land logic; return the target."""
        self.observe(t_s, pos_est, yaw_est, landed, battery_remaining)
        if not self.armed:
            return self._target
        if not landed:
            self._airborne_seen = True
        if self.main_mode == MAIN_AUTO and self.sub_mode in (SUB_MISSION, SUB_RTL):
            self._run_auto(t_s)
        else:
            self._auto_landing = False
        if self.flying:
            self._check_failsafes(t_s, battery_remaining, landed)
            taking_off = self.main_mode == MAIN_AUTO and self.sub_mode == SUB_TAKEOFF and not landed
            if taking_off and abs(pos_est[2] - self._takeoff_z) < TAKEOFF_ACCEPT_M:
                tgt = self._target.pos_ned_m
                self._set_mode(MAIN_AUTO, SUB_LOITER)
                self._target = Target("fly", tgt, yaw_rad=self._target.yaw_rad)
            touchdown = landed and (self._airborne_seen or (self.main_mode == MAIN_AUTO and self.sub_mode == SUB_LAND))
            if touchdown:
                self.flying = False
                self._airborne_seen = False
                self._touchdown_s = t_s
                self.emit(SEV_INFO, "Landing detected")
                self._retarget()
        else:
            if self.main_mode == MAIN_OFFBOARD and self._offboard_wants_up():
                self._start_flying()
                self._retarget()
            if (
                self._touchdown_s is not None
                and landed
                and self._p["COM_DISARM_LAND"] > 0.0
                and t_s - self._touchdown_s >= self._p["COM_DISARM_LAND"]
            ):
                self._disarm("Disarmed: landed")
        return self._target

    # --- internals --------------------------------------------------------------------------------
    def _check_failsafes(self, t_s: float, battery: float, landed: bool) -> None:
        if landed:
            return
        if self.main_mode == MAIN_OFFBOARD and not self.offboard_fresh():
            self.emit(SEV_WARNING, "Failsafe: offboard setpoints lost, holding position")
            self._set_mode(MAIN_AUTO, SUB_LOITER)
            self._hold_here()
        lost = self._last_gcs_s is not None and t_s - self._last_gcs_s > self._p["COM_DL_LOSS_T"]
        if lost and not self._gcs_failsafe:
            self._gcs_failsafe = True
            self._enter_land("Failsafe: GCS connection lost, landing")
        if battery < self._p["BAT_LOW_THR"] and not self._bat_warned:
            self._bat_warned = True
            self.emit(SEV_WARNING, f"Low battery: {100 * battery:.0f} % remaining")
        if battery < self._p["BAT_CRIT_THR"] and not self._bat_failsafe:
            self._bat_failsafe = True
            self._enter_land(f"Failsafe: battery critical ({100 * battery:.0f} %), landing")

    def _offboard_wants_up(self) -> bool:
        sp = self._offboard
        if sp is None or not self.offboard_fresh():
            return False
        z = sp.pos_ned_m[2]
        if not math.isnan(z):
            return z < self._pos[2] - OFFBOARD_TAKEOFF_M
        return sp.vel_ned_m_s[2] < -0.1

    def _enter_land(self, reason: str) -> None:
        if reason:
            self.emit(SEV_CRITICAL if "Failsafe" in reason else SEV_INFO, reason)
        self._set_mode(MAIN_AUTO, SUB_LAND)
        if not self.flying and self._landed and self._touchdown_s is None:
            self._touchdown_s = self._t  # landing while on the ground: disarm as after a touchdown
        if self.flying:
            self._target = Target(
                "fly", (self._pos[0], self._pos[1], NAN), (0.0, 0.0, self._p["MPC_LAND_SPEED"]), yaw_rad=self._yaw
            )
        else:
            self._retarget()

    def _hold_here(self) -> None:
        if self.flying and self._landed and not self._airborne_seen:
            self.flying = False  # a take-off abandoned before lift-off: back to idle on the ground
        if self.flying:
            self._target = Target("fly", self._pos, yaw_rad=self._yaw)
        else:
            self._retarget()

    def _start_flying(self) -> None:
        self.flying = True
        self._touchdown_s = None

    def _retarget(self) -> None:
        """The target implied by the state when no mode logic set one explicitly."""
        if not self.armed:
            self._target = OFF
        elif not self.flying:
            self._target = IDLE
        elif self.main_mode == MAIN_OFFBOARD and self._offboard is not None:
            sp = self._offboard
            vx, vy, vz = (0.0 if math.isnan(v) else v for v in sp.vel_ned_m_s)
            self._target = Target("fly", sp.pos_ned_m, (vx, vy, vz), yaw_rad=sp.yaw_rad)
        elif self.main_mode == MAIN_AUTO and self.sub_mode == SUB_LAND:
            self._enter_land("")
        else:
            self._target = Target("fly", self._pos, yaw_rad=self._yaw)

    def _set_mode(self, main: int, sub: int) -> None:
        if (main, sub) != (self.main_mode, self.sub_mode):
            self.main_mode, self.sub_mode = main, sub
            self.emit(SEV_INFO, f"Mode: {mode_name(main, sub)}")

    def _disarm(self, text: str) -> None:
        self.armed = False
        self.flying = False
        self._touchdown_s = None
        self._target = OFF
        self.emit(SEV_INFO, text)

    def _deny(self, text: str) -> Reply:
        self.emit(SEV_WARNING, text)
        return CommandResult.DENIED, text
