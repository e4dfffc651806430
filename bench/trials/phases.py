"""The flight in phases: when the take-off, the morph and the hold began and ended, and a crash's phase.

The script (:mod:`bench.trials.script`) logs every phase it enters (:attr:`Flight.phase_log`) and the
take-off command (:attr:`Flight.takeoff_s`); the monitor the truth at every sample and the crash
(:attr:`Flight.crash`); the companion its estimates and decisions. From these, after the flight:

* ``takeoff``: from the take-off command to the hold's start, or to the morph's start when the arms
  moved, or to the grab (a grasp), whichever is first: the largest true tilt, the altitude's
  overshoot above the target, the time to the hover point and to the hold, whether it crashed;
* ``morph`` (a vehicle whose companion moves the arms; None otherwise): from the companion's first
  usable estimate (in a grasp: the first after the grab) to the arms at rest at the last goal
  decided before the hold's end (within the companion's own ``arrived_tol_rad``; at rest where they
  stopped when they never reached it), and those moves;
* ``hold``: the script's ``hold`` phase, but starting no earlier than the morph's end, so the hold's
  figures never average over the arms' move; ``window_s`` is the hold the script flew,
  ``duration_s`` what is left of it.

Times are the flight's clock (s); :func:`moments` lists them as the trial's moments (recorded on
``/log`` as the part ``trial.phases`` and marked by the dashboards).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from bench.companion.decision import MORPHING_MODES, Policy

if TYPE_CHECKING:
    from bench.companion.decision import Companion
    from bench.trials.script import Flight

#: the arms are at rest at a goal when every measured angle stays this close to it (the companion's own)
ARMS_AT_REST_TOL_RAD = Policy().arrived_tol_rad
#: the script's phase its hold is, and the phase it lands in
HOLD_PHASE = "hold"
LANDING_PHASE = "landing"
#: the phases a crash can be in
PHASES = ("takeoff", "morph", "hold", "landing")
#: the part name of the trial's moments on ``/log``
MOMENTS_LOG_NAME = "trial.phases"


@dataclass(frozen=True)
class Windows:
    """When each phase began and ended on the flight's clock (s); None where there was none."""

    takeoff_s: float | None
    takeoff_end_s: float | None
    #: the hover point reached (the script's climb done)
    hover_point_s: float | None
    morph_start_s: float | None
    morph_end_s: float | None
    moves: int
    #: the script's hold, and the summary's hold inside it
    window_start_s: float | None
    window_end_s: float | None
    hold_start_s: float | None
    landing_s: float | None
    morphs: bool


def windows(f: Flight, companion: Companion | None, t0_s: float = 0.0) -> Windows:
    """The phases of ``f`` (``t0_s``: the companion's clock at the flight's t = 0)."""
    log = f.phase_log
    window_start = _start(log, HOLD_PHASE)
    window_end = _end(log, HOLD_PHASE)
    landing = _start(log, LANDING_PHASE)
    hover_point = _end(log, "to the hover point")
    morphs = companion is not None and companion.mode in MORPHING_MODES and f.spec.variant.airframe == "morphing"
    morph_start = morph_end = None
    moves = 0
    if morphs and companion is not None:
        # the moves that shape the hold: those before its end (a grasp's arms move again after the drop)
        until = next((t for t in (window_end, landing) if t is not None), math.inf)
        goals = [(d.time_s - t0_s, d.theta_rad) for d in companion.decisions if d.move and d.time_s - t0_s < until]
        moves = len(goals)
        # it starts with the first usable estimate, after the gripper event (a grab) that led to the moves
        since = max((e["t_s"] for e in f.events if goals and e["t_s"] <= goals[0][0]), default=-math.inf)
        morph_start = next((h.time_s - t0_s for h in companion.history if h.time_s - t0_s >= since), None)
        if goals:
            last_s, goal = goals[-1]
            morph_end = arms_at_rest_s([(t, th) for t, th in _theta_series(f) if t < until], last_s, goal)
    hold_start = window_start
    if window_start is not None and moves:
        hold_start = None if morph_end is None else max(window_start, morph_end)
        if hold_start is not None and window_end is not None and hold_start >= window_end:
            hold_start = None
    ends = [hold_start if hold_start is not None else window_start, landing]
    if moves:
        ends.append(morph_start)
    ends += [e["t_s"] for e in f.events[:1]]
    if f.crash is not None:
        ends.append(f.crash["t_s"])
    ends.append(f.aborted_s)
    known = [t for t in ends if t is not None]
    takeoff_end = min(known) if known else (f.truth[-1]["t_s"] if f.truth else None)
    if f.takeoff_s is None:
        takeoff_end = None
    return Windows(
        f.takeoff_s,
        takeoff_end,
        hover_point,
        morph_start,
        morph_end,
        moves,
        window_start,
        window_end,
        hold_start,
        landing,
        morphs,
    )


def arms_at_rest_s(
    series: Sequence[tuple[float, Sequence[float]]], after_s: float, goal: Sequence[float]
) -> float | None:
    """The first time at or after ``after_s`` from which every sample of ``series`` ((t s, arm angles
    rad), in order) stays within :data:`ARMS_AT_REST_TOL_RAD` of ``goal``, or of where the arms
    stopped if the last sample is not at ``goal``; None without samples or when they never settle."""
    points = [(t, theta) for t, theta in series if t >= after_s]
    if not points:
        return None
    target = goal if _near(points[-1][1], goal) else points[-1][1]
    i = len(points)
    while i > 0 and _near(points[i - 1][1], target):
        i -= 1
    return points[i][0] if i < len(points) else None


def _near(a: Sequence[float], b: Sequence[float]) -> bool:
    return all(abs(x - y) <= ARMS_AT_REST_TOL_RAD for x, y in zip(a, b, strict=True))


def _theta_series(f: Flight) -> list[tuple[float, Sequence[float]]]:
    """The measured arm angles through the flight: the truth's, else the hold's samples (a real vehicle)."""
    if f.truth:
        return [(s["t_s"], s["theta_rad"]) for s in f.truth]
    return list(zip(f.hold.t_s, f.hold.theta_rad, strict=False))


def _start(log: Sequence[tuple[str, float]], phase: str) -> float | None:
    return next((t for p, t in log if p == phase), None)


def _end(log: Sequence[tuple[str, float]], phase: str) -> float | None:
    """When the flight left ``phase`` the first time (None if it never entered or never left it)."""
    for i, (p, _t) in enumerate(log):
        if p == phase:
            return log[i + 1][1] if i + 1 < len(log) else None
    return None


def crash_phase(w: Windows, crash: dict[str, Any]) -> str:
    """Which of :data:`PHASES` the crash happened in."""
    t = crash["t_s"]
    if w.landing_s is not None and t >= w.landing_s:
        return "landing"
    morphing = w.moves and w.morph_start_s is not None and t >= w.morph_start_s
    if morphing and (w.morph_end_s is None or t <= w.morph_end_s):
        return "morph"
    if w.hold_start_s is None or t < w.hold_start_s:
        return "takeoff"
    return "hold"


def takeoff_figures(f: Flight, w: Windows) -> dict[str, Any] | None:
    """The take-off's figures (see the module docstring); None if the take-off was never commanded."""
    if w.takeoff_s is None:
        return None
    t0, t1 = w.takeoff_s, w.takeoff_end_s if w.takeoff_end_s is not None else math.inf
    during = [s for s in f.truth if t0 <= s["t_s"] <= t1]
    crash = f.crash
    return {
        "start_s": t0,
        "end_s": w.takeoff_end_s,
        "duration_s": _minus(w.takeoff_end_s, t0),
        "to_hover_point_s": _minus(w.hover_point_s, t0),
        "to_hold_s": _minus(w.hold_start_s, t0),
        "tilt_max_deg": math.degrees(max(s["tilt_rad"] for s in during)) if during else None,
        "altitude_overshoot_m": (
            max(0.0, max(-s["pos_ned_m"][2] for s in during) - f.spec.takeoff_alt_m) if during else None
        ),
        "crashed": crash is not None and crash_phase(w, crash) == "takeoff",
    }


def morph_figures(w: Windows) -> dict[str, Any] | None:
    """The morph's figures (see the module docstring); None for a vehicle whose arms do not move."""
    if not w.morphs:
        return None
    return {
        "start_s": w.morph_start_s,
        "end_s": w.morph_end_s,
        "duration_s": _minus(w.morph_end_s, w.morph_start_s),
        "moves": w.moves,
    }


def morphed_after_s(phases: dict[str, Any]) -> float | None:
    """Seconds from the take-off command to the arms at rest at their last goal (the morphed hold),
    from a summary's ``phases``; 0 when they were there before it (morphed on the ground), None
    without a take-off or a finished morph."""
    takeoff, morph = phases.get("takeoff"), phases.get("morph")
    if takeoff is None or morph is None or morph["end_s"] is None:
        return None
    return max(0.0, morph["end_s"] - takeoff["start_s"])


def hold_window(w: Windows, samples: int) -> dict[str, Any]:
    """Where the hold's figures were taken: the script's hold and the part of it after the morph."""
    start, window_start = w.hold_start_s, w.window_start_s
    return {
        "start_s": start,
        "end_s": w.window_end_s,
        "window_s": _minus(w.window_end_s, w.window_start_s),
        "duration_s": _minus(w.window_end_s, w.hold_start_s),
        "after_morph": start is not None and window_start is not None and start > window_start,
        "samples": samples,
    }


def crash_outcome(f: Flight, w: Windows) -> dict[str, Any] | None:
    """The crash as an outcome: when (s from the take-off command, or from the flight's start before
    one) and in which phase; None without a crash."""
    if f.crash is None:
        return None
    t = f.crash["t_s"]
    return {
        "t_s": t - (w.takeoff_s or 0.0),
        "flight_t_s": t,
        "phase": crash_phase(w, f.crash),
        "reason": f.crash["reason"],
    }


def moments(f: Flight, w: Windows, crash: dict[str, Any] | None) -> list[dict[str, Any]]:
    """The trial's moments on the flight's clock, in time order: take-off, morph start and end, hold
    start and end, crash (or abort)."""
    moved_it = w.hold_start_s is not None and w.window_start_s is not None and w.hold_start_s > w.window_start_s
    found = [
        ("takeoff_start", w.takeoff_s, "take-off commanded"),
        ("morph_start", w.morph_start_s if w.moves else None, "the companion's first usable estimate"),
        ("morph_end", w.morph_end_s, f"the arms at rest after {w.moves} move(s)"),
        ("hold_start", w.hold_start_s, "the hold's figures start" + (" (after the morph)" if moved_it else "")),
        ("hold_end", w.window_end_s if w.hold_start_s is not None else None, "the hold's figures end"),
    ]
    out = [{"moment": name, "t_s": t, "detail": detail} for name, t, detail in found if t is not None]
    if crash is not None:
        out.append({"moment": "crash", "t_s": crash["flight_t_s"], "detail": f"{crash['phase']}: {crash['reason']}"})
    elif f.aborted is not None and f.aborted_s is not None:
        out.append({"moment": "abort", "t_s": f.aborted_s, "detail": f.aborted})
    return sorted(out, key=lambda m: m["t_s"])


def _minus(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None else a - b
