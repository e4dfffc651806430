"""The flight scripts: one hover and one grasp-and-drop, written once against the vehicle protocol.

:func:`hover` and :func:`grasp` fly a :class:`~bench.trials.spec.TrialSpec` on any
:class:`~bench.devices.vehicle.base.Vehicle`, and nothing else: the MAVSDK link of a live trial
(:mod:`bench.trials.trial`, wall clock), the lockstep link of a batch flight
(:mod:`bench.trials.lockstep`, the simulation's own clock; the sweep flies this way) and a replay of
a recording. They tell the monitor where they are through :attr:`Flight.phase` (each change kept,
with its time, in :attr:`Flight.phase_log`), the take-off command through :attr:`Flight.takeoff_s`
and the gripper moments through :attr:`Flight.events`; what the flight measured is the monitor's
(:mod:`bench.trials.monitor`) and the summary's (:mod:`bench.trials.summary`).

A hover: arm, take off to ``takeoff_alt_m``, fly the waypoints, go to the hover point in OFFBOARD,
hold ``hover_s`` (the first ``settle_hold_s`` are the companion's to settle: the ``hold (settling)``
phase; the summary covers the ``hold`` phase), land. A grasp: the same climb, ``settle_s`` of hover,
grab (DO_GRIPPER), carry ``carry_s`` (its last :data:`CARRY_HOLD_S` at most half of it are the
``hold``), drop, ``after_s`` of hover, land. On any error or abort the vehicle's flight guard lands
(or cuts the motors), except after the flight link was lost: nothing can be commanded then, and the
autopilot's own failsafe takes over.
"""

from __future__ import annotations

import contextlib
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field
from typing import Any

from bench.devices.vehicle.base import MissionItem, Vehicle
from bench.trials.spec import TrialSpec
from bench.trials.summary import HoldSamples

#: grasp: the summary's hold is the carry's last seconds (at most half of it)
CARRY_HOLD_S = 4.0
#: an abort lands within this (from 10 m at 0.7 m/s, and the disarm), else the motors are cut
LAND_TIMEOUT_S = 25.0
#: the phases in which the vehicle is on its way down or down: nothing more to watch
LANDING_PHASES = ("landing", "landed")


@dataclass
class Flight:
    """What the script, the monitor and the summary share while a trial flies.

    ``clock()`` is the flight's time in s from its start: the wall clock on a live link, the
    simulated time in lockstep. Every time stamp below is on it.
    """

    spec: TrialSpec
    clock: Callable[[], float]
    phase: str = "connecting"
    hold: HoldSamples = field(default_factory=HoldSamples)
    aborted: str | None = None
    #: the gripper moments: {"event": "grab" | "drop", "t_s": ...}
    events: list[dict[str, Any]] = field(default_factory=list)
    #: the simulator's truth at every monitor sample: t_s, mass_kg, cog_xy_m, the measured arm
    #: angles theta_rad, the true pos_ned_m and tilt_rad (empty on a real vehicle)
    truth: list[dict[str, Any]] = field(default_factory=list)
    #: the flight link's telemetry stopped (set before the abort)
    link_lost: bool = False
    #: the simulator's last landed and armed state (None on a real vehicle)
    landed: bool | None = None
    armed: bool | None = None
    #: every phase the flight entered, with when: (phase, t_s), in order (kept by setting ``phase``)
    phase_log: list[tuple[str, float]] = field(default_factory=list)
    #: when the take-off was commanded (after the arming), None before
    takeoff_s: float | None = None
    #: the crash, when the simulator saw one: {"t_s": flight time, "phase": the script's phase, "reason": ...}
    crash: dict[str, Any] | None = None
    #: when ``aborted`` was first set (kept by setting it)
    aborted_s: float | None = None

    def __setattr__(self, name: str, value: Any) -> None:
        super().__setattr__(name, value)
        if name == "phase" and "phase_log" in self.__dict__:
            self.phase_log.append((value, self.clock()))
        elif name == "aborted" and value is not None and self.__dict__.get("aborted_s", 0.0) is None:
            super().__setattr__("aborted_s", self.clock())

    def __post_init__(self) -> None:
        self.phase_log.append((self.phase, self.clock()))

    def event(self, name: str) -> None:
        self.events.append({"event": name, "t_s": self.clock()})

    def phase_start_s(self, phase: str) -> float | None:
        """When the flight first entered ``phase`` (None if it never did)."""
        return next((t for p, t in self.phase_log if p == phase), None)


async def hover(v: Vehicle, f: Flight) -> None:
    """The hover trial (see the module docstring)."""
    spec = f.spec
    await v.wait_healthy()
    async with _guard(v, f):
        await _climb(v, f)
        f.phase = "hold (settling)"
        await v.sleep(spec.settle_hold_s)
        f.phase = "hold"
        await v.sleep(spec.hover_s - spec.settle_hold_s)
        await _land(v, f)
    f.phase = "landed"


async def grasp(v: Vehicle, f: Flight) -> None:
    """The grasp-and-drop trial (see the module docstring)."""
    spec = f.spec
    await v.wait_healthy()
    async with _guard(v, f):
        await _climb(v, f)
        f.phase = "hover before the grab"
        await v.sleep(spec.settle_s)
        f.event("grab")
        await v.gripper(True)
        f.phase = "carry (settling)"  # the companion estimates and morphs (docs/companion.md: ~9 s)
        hold_s = min(CARRY_HOLD_S, spec.carry_s / 2)
        await v.sleep(spec.carry_s - hold_s)
        f.phase = "hold"  # the carry's last seconds: the summary's hold
        await v.sleep(hold_s)
        f.event("drop")
        f.phase = "after the drop"
        await v.gripper(False)
        await v.sleep(spec.after_s)
        await _land(v, f)
    f.phase = "landed"


async def fly(vehicle: Vehicle, f: Flight) -> None:
    """Fly ``f.spec`` (hover or grasp) on ``vehicle``, in offboard or as a mission (``spec.flown_as``)."""
    if f.spec.flown_as == "mission":
        await fly_mission(vehicle, f)
        return
    await (hover if f.spec.kind == "hover" else grasp)(vehicle, f)


#: hold items at the hover point accept this far off (m): their hold counts from when they become
#: current, as the offboard script's sleeps do, even while the vehicle sags after a grab
HOLD_ACCEPT_M = 1.0
#: what a mission item starts, once it is the current item: (the phase or None, the event or None)
Mark = tuple[str | None, str | None]


def mission_items(spec: TrialSpec) -> tuple[list[MissionItem], list[Mark]]:
    """The trial as a mission and, per item, the phase and event that start when it becomes current.

    The same flight as :func:`hover` / :func:`grasp`: take-off to ``takeoff_alt_m``, the waypoints, the
    hover point (reached within 0.2 m, as the offboard script waits), then the holds as waypoints with a
    hold time at the hover point, DO_GRIPPER grab and release for a grasp, and a landing.
    """
    hover = spec.hover_ned_m
    items: list[MissionItem] = [MissionItem("takeoff", hover)]
    marks: list[Mark] = [("takeoff", None)]

    def hold(seconds: float, phase: str | None) -> None:
        items.append(MissionItem("waypoint", hover, hold_s=seconds, acceptance_m=HOLD_ACCEPT_M))
        marks.append((phase, None))

    for i, point in enumerate(spec.waypoints_ned_m):
        items.append(MissionItem("waypoint", point, acceptance_m=0.2))
        marks.append((f"waypoint {i + 1}", None))
    items.append(MissionItem("waypoint", hover, acceptance_m=0.2))
    marks.append(("to the hover point", None))
    if spec.kind == "hover":
        hold(spec.settle_hold_s, "hold (settling)")
        hold(spec.hover_s - spec.settle_hold_s, "hold")
    else:
        hold(spec.settle_s, "hover before the grab")
        items.append(MissionItem("gripper", grab=True))
        marks.append((None, "grab"))
        hold_s = min(CARRY_HOLD_S, spec.carry_s / 2)
        hold(spec.carry_s - hold_s, "carry (settling)")
        hold(hold_s, "hold")
        items.append(MissionItem("gripper", grab=False))
        marks.append(("after the drop", "drop"))
        hold(spec.after_s, None)
    items.append(MissionItem("land"))
    marks.append(("landing", None))
    return items, marks


async def fly_mission(v: Vehicle, f: Flight) -> None:
    """The trial flown as a mission: upload, arm, start, and follow the current item to set the phases
    (and the grab / drop events) the offboard script sets, so the summary and the companion see the same."""
    spec = f.spec
    items, marks = mission_items(spec)
    await v.wait_healthy()
    async with _guard(v, f):
        f.phase = "takeoff"
        await v.upload_mission(items)
        await v.arm()
        f.takeoff_s = f.clock()
        await v.start_mission()
        timeout_s = 60.0 + sum(item.hold_s for item in items)
        for seq, (phase, event) in enumerate(marks):
            if seq > 0:
                await v.wait_mission_current(seq, timeout_s=timeout_s)
            if event is not None:
                f.event(event)
            if phase is not None and phase != f.phase:
                f.phase = phase
        await v.wait_disarmed(timeout_s=LAND_TIMEOUT_S + 60.0)
    f.phase = "landed"


@contextlib.asynccontextmanager
async def _guard(v: Vehicle, f: Flight) -> AsyncIterator[None]:
    """The vehicle's flight guard, except after the flight link was lost (see the module docstring)."""
    try:
        yield
    except BaseException:
        if f.link_lost:
            raise
        async with v.flight_guard(land_timeout_s=LAND_TIMEOUT_S):
            raise


async def _climb(v: Vehicle, f: Flight) -> None:
    spec = f.spec
    f.phase = "takeoff"
    await v.arm()
    f.takeoff_s = f.clock()
    await v.takeoff(spec.takeoff_alt_m)
    points = [*spec.waypoints_ned_m, spec.hover_ned_m]
    for i, point in enumerate(points):
        f.phase = "to the hover point" if i == len(points) - 1 else f"waypoint {i + 1}"
        await (v.start_offboard(point) if i == 0 else v.set_position(point))
        await v.wait_position(point, tolerance_m=0.2)


async def _land(v: Vehicle, f: Flight) -> None:
    f.phase = "landing"
    await v.stop_offboard()
    await v.land()
