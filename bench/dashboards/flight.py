"""The flight dashboard's data: a recorded flight as Rerun entities (paths in :mod:`.layout`).

Each ``_section`` reads one or two topics, column-wise, and adds what it draws to the
conversion; a topic the recording lacks leaves its section out with a note (a real vehicle has
no /sim/truth, older recordings no companion topics). What is drawn:

- the vehicle in 3-D from /vehicle/state: the body box, the four arms at their *measured* angles
  (/arms/state; rotor centres from the model's eq (1), ``bench.model.geometry``), the rotor
  discs, one thrust arrow per rotor scaled by its thrust (/vehicle/rotors), the payload box and
  the CoG (truth /sim/truth, estimate /companion/estimate), the whole trajectory, the setpoint;
- series: rotor thrusts, arm angles commanded / measured / decided, mass and CoG estimate vs
  truth, position error per axis (/vehicle/controller), the rotors' electrical power by eq (3);
- state lanes of the flight mode, the landed state, the trial's moments (grab, drop, abort ...,
  and the phases: take-off, morph start / end, hold start / end, crash, from /log's ``trial.phases`` lines)
  and the payload carried; the commands, /log and the companion's decisions as text.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import rerun as rr
from google.protobuf.message import Message

from bench.dashboards import layout as L
from bench.dashboards import style
from bench.dashboards.columns import Columns, Conversion, Static, Times
from bench.dashboards.events import ROUTINE_COMMANDS, command_event_name, trial_moment
from bench.dashboards.run_loader import Run
from bench.dashboards.style import RunStyle
from bench.model.geometry import X_CONFIG_RAD, pivot_positions_body_m, rotor_positions_body_m
from bench.model.rotor import power_w
from bench.telemetry import messages as m

FloatArray = npt.NDArray[np.float64]

#: topics the flight dashboard draws
TOPICS = frozenset(
    {
        "/vehicle/state",
        "/vehicle/rotors",
        "/vehicle/controller",
        "/vehicle/setpoint",
        "/vehicle/mode",
        "/vehicle/command",
        "/arms/state",
        "/arms/command",
        "/sim/truth",
        "/companion/estimate",
        "/companion/morphology",
        "/log",
    }
)
#: thrust arrow length per newton of thrust, m/N (a hovering 2 kg quad: ~5 N per rotor, 10 cm)
THRUST_ARROW_M_PER_N = 0.02
#: rotor disc thickness drawn, m
ROTOR_DISC_THICKNESS_M = 0.004
#: a decision that turns no arm by more than this holds the morphology, deg
HOLD_TOLERANCE_DEG = 0.5
#: MAV_LANDED_STATE names
LANDED_STATE_NAMES = {0: "undefined", 1: "on ground", 2: "in air", 3: "taking off", 4: "landing"}
#: foxglove.Log level -> Rerun text-log level
LOG_LEVELS = {1: "DEBUG", 2: "INFO", 3: "WARN", 4: "ERROR", 5: "CRITICAL"}


def convert_flight(run: Run, run_style: RunStyle | None = None) -> Conversion:
    """Every flight entity the recording has data for."""
    s = run_style or RunStyle()
    out = Conversion()
    _body(run, s, out)
    _pose(run, s, out)
    _arms(run, s, out)
    _rotors(run, s, out)
    _mass_properties(run, s, out)
    _position_error(run, s, out)
    _setpoint(run, s, out)
    _events(run, s, out)
    _companion(run, s, out)
    return out


def _table(msgs: Sequence[Message], *fields: str) -> FloatArray:
    """(N, len(fields)) of the messages' scalar fields, dotted into sub-messages (``pos_ned_m.x``)."""
    get = operator.attrgetter(*fields)  # one C-level call per message
    return np.array(list(map(get, msgs)), dtype=np.float64).reshape(len(msgs), len(fields))


def _xyz(vector: str) -> tuple[str, str, str]:
    """The field names of a Vector3 field's components."""
    return (f"{vector}.x", f"{vector}.y", f"{vector}.z")


def _per_arm(
    run: Run, topic: str, fields: dict[str, list[list[float]]], out: Conversion
) -> tuple[Times, list[FloatArray], npt.NDArray[np.bool_]]:
    """Times and (N, 4) arrays of per-arm / per-rotor repeated fields of ``topic``.

    A message whose fields do not all hold 4 values is left out (with a note); the mask says
    which messages were kept.
    """
    keep = np.ones(len(run.times(topic)), dtype=np.bool_)
    for rows in fields.values():
        keep &= np.fromiter(map(len, rows), dtype=np.int64, count=len(rows)) == 4
    times = run.times(topic)
    if not keep.all():
        out.notes.append(f"{topic}: {int((~keep).sum())} messages without 4 values of {', '.join(fields)} left out")
        times = times.take(keep)
        fields = {name: [r for r, k in zip(rows, keep, strict=True) if k] for name, rows in fields.items()}
    return times, [np.array(rows, dtype=np.float64).reshape(-1, 4) for rows in fields.values()], keep


def _series(
    entity: str, names: list[str], colors: list[style.Rgb], s: RunStyle, points: bool = False, width: float = 1.5
) -> Static:
    """The legend names and colours of a plot entity (one per scalar of its rows)."""
    tagged = [s.name(n) for n in names]
    if points:
        return Static(entity, rr.SeriesPoints(names=tagged, colors=s.colors(colors), marker_sizes=[4.0] * len(names)))
    return Static(entity, rr.SeriesLines(names=tagged, colors=s.colors(colors), widths=[width] * len(names)))


def _missing(out: Conversion, topic: str, what: str) -> None:
    out.notes.append(f"no {topic}: {what} left out")


# --- the vehicle in 3-D ----------------------------------------------------------------------
def _body(run: Run, s: RunStyle, out: Conversion) -> None:
    """The body box (static), centred on the body origin."""
    body = run.vehicle.body
    out.add(
        Static(
            L.BODY,
            rr.Boxes3D(
                half_sizes=[(body.width_m / 2, body.width_m / 2, body.height_m / 2)],
                colors=[s.color(style.BODY)],
                fill_mode="solid",
                labels=[s.tag] if s.tag else None,
            ),
        )
    )


def _pose(run: Run, s: RunStyle, out: Conversion) -> None:
    """world <- body from the vehicle's state estimate, and the whole path flown."""
    if not run.has("/vehicle/state"):
        _missing(out, "/vehicle/state", "the vehicle's motion (it stays at the origin) and its trajectory are")
        return
    state = _table(
        run.messages("/vehicle/state", m.VehicleState),
        *_xyz("pos_ned_m"),
        "q_wxyz.x",
        "q_wxyz.y",
        "q_wxyz.z",
        "q_wxyz.w",
    )
    pos, q_xyzw = state[:, :3], state[:, 3:]  # Rerun's quaternions are x, y, z, w
    out.add(
        Columns(
            L.VEHICLE,
            rr.Transform3D,
            run.times("/vehicle/state"),
            {"translation": pos, "quaternion": q_xyzw},
            source="/vehicle/state",
        ),
        Static(L.TRAJECTORY, rr.LineStrips3D([pos], colors=[s.color(style.TRAJECTORY)], radii=[0.002])),
    )


def _arms(run: Run, s: RunStyle, out: Conversion) -> None:
    """Arms, rotor discs and thrust-arrow origins at the measured arm angles; the angle series."""
    vehicle = run.vehicle
    width_m, arm_m = vehicle.body.width_m, vehicle.arm.length_m
    radius = vehicle.rotor.disk_radius_m
    colors = s.colors(list(style.ARM_COLORS))
    out.add(
        Static(
            L.ROTORS,
            rr.Cylinders3D.from_fields(
                lengths=[ROTOR_DISC_THICKNESS_M] * 4,
                radii=[radius] * 4,
                colors=[(*c, 90) for c in colors],
                fill_mode="solid",
            ),
        ),
        Static(L.ARMS, rr.LineStrips3D.from_fields(colors=colors, radii=[0.008] * 4)),
        Static(L.THRUST, rr.Arrows3D.from_fields(colors=colors, radii=[0.005] * 4)),
    )
    if not run.has("/arms/state") and run.live:  # the servos' first state may be on its way
        return
    if not run.has("/arms/state"):
        _missing(out, "/arms/state", "the arm angle series are; the arms are drawn in the X configuration")
        rotors = rotor_positions_body_m(X_CONFIG_RAD, width_m, arm_m)
        strips = np.stack([pivot_positions_body_m(width_m), rotors], axis=1)
        out.add(
            Static(L.ARMS, rr.LineStrips3D(list(strips), colors=colors, radii=[0.008] * 4)),
            Static(L.ROTORS, rr.Cylinders3D.from_fields(centers=rotors)),
            Static(L.THRUST, rr.Arrows3D.from_fields(origins=rotors)),
        )
        return
    msgs = run.messages("/arms/state", m.ArmState)
    times, (commanded, measured), _ = _per_arm(
        run,
        "/arms/state",
        {"theta_cmd_rad": [m.theta_cmd_rad[:] for m in msgs], "theta_meas_rad": [m.theta_meas_rad[:] for m in msgs]},
        out,
    )
    rotors = rotor_positions_body_m(measured, width_m, arm_m)  # (N, 4, 3), eq (1)
    n = len(rotors)
    pivots = np.broadcast_to(pivot_positions_body_m(width_m), rotors.shape)
    strips = np.stack([pivots, rotors], axis=2).reshape(n * 4, 2, 3)
    four = np.full(n, 4, dtype=np.int64)
    centers = rotors.reshape(n * 4, 3)
    names = [f"arm {i}" for i in range(1, 5)]
    out.add(
        Columns(L.ARMS, rr.LineStrips3D, times, {"strips": strips}, four, "/arms/state"),
        Columns(L.ROTORS, rr.Cylinders3D, times, {"centers": centers}, four, "/arms/state"),
        Columns(L.THRUST, rr.Arrows3D, times, {"origins": centers}, four, "/arms/state"),
        Columns(L.ARM_THETA_MEASURED, rr.Scalars, times, {"scalars": np.degrees(measured)}, source="/arms/state"),
        Columns(L.ARM_THETA_COMMANDED, rr.Scalars, times, {"scalars": np.degrees(commanded)}, source="/arms/state"),
        _series(L.ARM_THETA_MEASURED, [f"{a} measured" for a in names], list(style.ARM_COLORS), s, width=2.0),
        _series(
            L.ARM_THETA_COMMANDED,
            [f"{a} commanded" for a in names],
            [style.lighter(c) for c in style.ARM_COLORS],
            s,
            width=1.0,
        ),
    )


def _rotors(run: Run, s: RunStyle, out: Conversion) -> None:
    """Thrust per rotor (series and arrows) and the electrical power P = gamma f^1.5 summed (eq 3)."""
    if not run.has("/vehicle/rotors"):
        _missing(out, "/vehicle/rotors", "rotor thrusts, thrust arrows and electrical power are")
        return
    times, thrust, from_outputs = _rotor_thrust(run, out)
    n = len(thrust)
    vectors = np.zeros((n, 4, 3))
    vectors[:, :, 2] = -THRUST_ARROW_M_PER_N * thrust  # thrust acts along -z body (up)
    total_w = power_w(thrust, run.gamma_w_per_n1_5).sum(axis=1)  # eq (3), per rotor, summed
    how = " (CT u^2)" if from_outputs else ""
    out.add(
        Columns(L.THRUST_N, rr.Scalars, times, {"scalars": thrust}, source="/vehicle/rotors"),
        Columns(
            L.THRUST,
            rr.Arrows3D,
            times,
            {"vectors": vectors.reshape(n * 4, 3)},
            np.full(n, 4, np.int64),
            "/vehicle/rotors",
        ),
        Columns(L.POWER_MODEL, rr.Scalars, times, {"scalars": total_w}, source="/vehicle/rotors"),
        _series(L.THRUST_N, [f"rotor {i}{how}" for i in range(1, 5)], list(style.ARM_COLORS), s),
        _series(L.POWER_MODEL, [f"rotors, P = {run.gamma_w_per_n1_5:.3g} f^1.5 summed"], [style.TRUTH], s),
    )


def _rotor_thrust(run: Run, out: Conversion) -> tuple[Times, FloatArray, bool]:
    """Times and (N, 4) thrusts, N: ``thrust_n`` where the messages carry it, else the actuator
    outputs u through PX4's rotor model thrust = CA_ROTORn_CT u^2 (a vehicle link records only u).
    Also whether any thrust came from the outputs."""
    msgs = run.messages("/vehicle/rotors", m.RotorState)
    if all(len(m.thrust_n) == 4 for m in msgs):
        times, (thrust,), _ = _per_arm(run, "/vehicle/rotors", {"thrust_n": [m.thrust_n[:] for m in msgs]}, out)
        return times, thrust, False
    rows = [m.thrust_n[:] if len(m.thrust_n) == 4 else None for m in msgs]
    ct_n = np.array([run.params.get(f"CA_ROTOR{n}_CT", math.nan) for n in range(4)])
    if not np.isfinite(ct_n).all():
        ct_n = np.full(4, run.vehicle.rotor.max_thrust_n)
        out.notes.append(
            f"/vehicle/rotors carries actuator outputs only and no CA_ROTORn_CT is attached: thrust = "
            f"{ct_n[0]:g} N u^2 (the vehicle's max thrust)"
        )
    else:
        out.notes.append("/vehicle/rotors carries actuator outputs only: thrust = CA_ROTORn_CT u^2 (attached params)")
    for i, msg in enumerate(msgs):
        if rows[i] is None and len(msg.actuator_output) == 4:
            rows[i] = list(ct_n * np.square(msg.actuator_output[:]))
    times, (thrust,), _ = _per_arm(run, "/vehicle/rotors", {"thrust_n": [r or [] for r in rows]}, out)
    return times, thrust, True


def _usable_estimates(times: Times, msgs: Sequence[m.MassEstimate]) -> tuple[Times, list[m.MassEstimate]]:
    """The estimates the companion marked confident and valid; a recording from before it marked them
    (no ``samples`` on any message) is kept whole."""
    if not any(msg.samples for msg in msgs):
        return times, list(msgs)
    keep = np.array([msg.confident and msg.valid for msg in msgs], dtype=bool)
    return times.take(keep), [msg for msg, k in zip(msgs, keep, strict=True) if k]


def _mass_properties(run: Run, s: RunStyle, out: Conversion) -> None:
    """Mass and CoG, truth and estimate, as series and as markers on the vehicle; the payload box."""
    side_m = run.vehicle.payload.cube_side_m
    sources = (
        ("/sim/truth", "truth", L.MASS_TRUTH, L.COG_XY_TRUTH, L.COG_TRUTH, style.TRUTH),
        ("/companion/estimate", "estimate", L.MASS_ESTIMATE, L.COG_XY_ESTIMATE, L.COG_ESTIMATE, style.ESTIMATE),
    )
    payload_drawn = False
    for topic, what, mass_path, cog_path, marker_path, color in sources:
        if not run.has(topic):
            if run.live and topic in run.seen_topics:  # the batches that have it draw the payload from it
                payload_drawn = True
            else:
                _missing(out, topic, f"the {what} of mass, CoG and payload is")
            continue
        times, msgs = run.times(topic), run.messages(topic, m.MassEstimate)
        if what == "estimate":  # the companion's own verdict: plot what it could act on
            times, msgs = _usable_estimates(times, msgs)
        table = _table(
            msgs,
            "mass_kg",
            *_xyz("cog_body_m"),
            "payload_mass_kg",
            *_xyz("payload_pos_body_m"),
        )
        mass, cog, payload_kg, payload_at = table[:, 0], table[:, 1:4], table[:, 4], table[:, 5:8]
        out.add(
            Columns(mass_path, rr.Scalars, times, {"scalars": mass}, source=topic),
            Columns(cog_path, rr.Scalars, times, {"scalars": cog[:, :2]}, source=topic),
            Columns(marker_path, rr.Points3D, times, {"positions": cog}, source=topic),
            # the estimates are points, one per estimate: a line between two sparse estimates would
            # draw a ramp the companion never estimated; the truth is a line (it is sampled densely)
            _series(mass_path, [f"mass {what}"], [color], s, points=what == "estimate"),
            _series(
                cog_path,
                [f"CoG x {what}", f"CoG y {what}"],
                list(style.AXIS_COLORS[:2]) if what == "truth" else [style.lighter(c) for c in style.AXIS_COLORS[:2]],
                s,
                points=what == "estimate",
            ),
            # no text label: the truth and a good estimate sit a few mm apart and their labels would
            # overprint each other and the setpoint's; the 3-D view's title names the colours
            Static(marker_path, rr.Points3D.from_fields(colors=[s.color(color)], radii=[0.012])),
        )
        if payload_drawn:
            continue
        payload_drawn = True
        carried = payload_kg > 0
        centers = payload_at[carried]
        centers[:, 2] = 0.0  # the cube's centre lies in the body plane (bench.model.vehicle.Payload)
        out.add(
            Columns(
                L.PAYLOAD,
                rr.Boxes3D,
                times,
                {"centers": centers, "half_sizes": np.full((len(centers), 3), side_m / 2)},
                carried.astype(np.int64),
                topic,
            ),
            Static(L.PAYLOAD, rr.Boxes3D.from_fields(colors=[s.color(style.PAYLOAD)], fill_mode="solid")),
        )
        changes = np.flatnonzero(np.r_[True, np.abs(np.diff(payload_kg)) > 1e-6])
        states = [
            s.name(f"payload {payload_kg[i]:.2f} kg ({what})" if carried[i] else f"no payload ({what})")
            for i in changes
        ]
        out.add(Columns(L.PAYLOAD_STATE, rr.StateChange, times.take(changes), {"state": states}, source=topic))


def _position_error(run: Run, s: RunStyle, out: Conversion) -> None:
    if not run.has("/vehicle/controller"):
        _missing(out, "/vehicle/controller", "the position error is")
        return
    err = _table(run.messages("/vehicle/controller", m.ControllerState), *_xyz("pos_err_ned_m"))
    out.add(
        Columns(
            L.POSITION_ERROR,
            rr.Scalars,
            run.times("/vehicle/controller"),
            {"scalars": err},
            source="/vehicle/controller",
        ),
        _series(L.POSITION_ERROR, ["north", "east", "down"], list(style.AXIS_COLORS), s),
    )


def _setpoint(run: Run, s: RunStyle, out: Conversion) -> None:
    if not run.has("/vehicle/setpoint"):
        _missing(out, "/vehicle/setpoint", "the setpoint is")
        return
    pos = _table(run.messages("/vehicle/setpoint", m.PositionSetpoint), *_xyz("pos_ned_m"))
    out.add(
        Columns(
            L.SETPOINT, rr.Points3D, run.times("/vehicle/setpoint"), {"positions": pos}, source="/vehicle/setpoint"
        ),
        Static(
            L.SETPOINT,
            rr.Points3D.from_fields(colors=[s.color(style.SETPOINT)], radii=[0.015]),
        ),
    )


# --- events ----------------------------------------------------------------------------------
def _events(run: Run, s: RunStyle, out: Conversion) -> None:
    """Lanes of mode, landed state and the trial's moments; the commands and /log as text."""
    if run.has("/vehicle/mode"):
        modes = run.messages("/vehicle/mode", m.FlightMode)
        times = run.times("/vehicle/mode")
        out.add(
            Columns(
                L.FLIGHT_MODE,
                rr.StateChange,
                times,
                {"state": [s.name(m.name or "UNKNOWN") for m in modes]},
                source="/vehicle/mode",
            ),
            Columns(
                L.LANDED_STATE,
                rr.StateChange,
                times,
                {"state": [s.name(LANDED_STATE_NAMES.get(m.landed_state, str(m.landed_state))) for m in modes]},
                source="/vehicle/mode",
            ),
        )
    else:
        _missing(out, "/vehicle/mode", "the flight mode and landed state lanes are")
    if run.has("/vehicle/command"):
        commands = run.messages("/vehicle/command", m.VehicleCommand)
        times = run.times("/vehicle/command")
        texts, levels, moments = [], [], []
        for cmd in commands:
            name = command_event_name(cmd.name, list(cmd.args))
            args = ", ".join(f"{a:.4g}" for a in cmd.args)
            label = f"{name} ({cmd.name})" if name != cmd.name else name
            texts.append(s.name(f"{label} {cmd.text} [{args}]: {cmd.result}".replace("  ", " ")))
            failed = not cmd.result.startswith("ok")
            levels.append("ERROR" if name == "abort" else "WARN" if failed else "INFO")
            moments.append(cmd.name not in ROUTINE_COMMANDS)
        keep = np.array(moments, dtype=np.bool_)
        trial = [s.name(command_event_name(c.name, list(c.args))) for c, k in zip(commands, keep, strict=True) if k]
        out.add(
            Columns(L.COMMANDS, rr.TextLog, times, {"text": texts, "level": levels}, source="/vehicle/command"),
            Columns(L.TRIAL, rr.StateChange, times.take(keep), {"state": trial}, source="/vehicle/command"),
        )
    else:
        _missing(out, "/vehicle/command", "the commands and the trial's moments (grab, drop, abort) are")
    if run.has("/arms/command"):
        goals = run.messages("/arms/command", m.ServoCommand)
        texts = [
            s.name(
                "arms -> ["
                + ", ".join(f"{np.degrees(g):.1f}" for g in m.goal_theta_rad)
                + "] deg"
                + (" (clamped)" if any(m.clamped) else "")
            )
            for m in goals
        ]
        out.add(
            Columns(
                L.COMMANDS,
                rr.TextLog,
                run.times("/arms/command"),
                {"text": texts, "level": ["INFO"] * len(texts)},
                source="/arms/command",
            )
        )
    if run.has("/log"):
        lines = run.messages("/log", m.Log)
        marks = [trial_moment(line) for line in lines]
        phase_rows = np.array([e is not None for e in marks], dtype=np.bool_)
        if phase_rows.any():
            out.add(
                Columns(
                    L.TRIAL,
                    rr.StateChange,
                    run.times("/log").take(phase_rows),
                    {"state": [s.name(e.name) for e in marks if e is not None]},
                    source="/log",
                )
            )
        out.add(
            Columns(
                L.LOG,
                rr.TextLog,
                run.times("/log"),
                {
                    "text": [s.name(f"{m.name}: {m.message}" if m.name else m.message) for m in lines],
                    "level": [LOG_LEVELS.get(int(m.level), "INFO") for m in lines],
                },
                source="/log",
            )
        )


# --- the companion ---------------------------------------------------------------------------
def _companion(run: Run, s: RunStyle, out: Conversion) -> None:
    """Each morphology decision: what it chose, whether that moved the arms or held them, and the
    estimate it was based on (the latest /companion/estimate at the time)."""
    if not run.has("/companion/morphology"):
        _missing(out, "/companion/morphology", "the companion's decisions are")
        return
    msgs = run.messages("/companion/morphology", m.MorphologyDecision)
    times, (theta_deg,), keep = _per_arm(
        run, "/companion/morphology", {"theta_deg": [m.theta_deg[:] for m in msgs]}, out
    )
    kept = [m for m, ok in zip(msgs, keep, strict=True) if ok]
    reference = _arms_before(run, times)
    estimate = _estimate_before(run, times)
    texts = []
    for i, decision in enumerate(kept):
        before = theta_deg[i - 1] if i > 0 else reference[i]
        texts.append(s.name(_decision_text(decision, theta_deg[i], before, estimate[i])))
    power = np.array([m.power_w for m in kept], dtype=np.float64)
    out.add(
        Columns(
            L.DECISIONS,
            rr.TextLog,
            times,
            {"text": texts, "level": ["INFO"] * len(texts)},
            source="/companion/morphology",
        ),
        Columns(L.ARM_THETA_DECIDED, rr.Scalars, times, {"scalars": theta_deg}, source="/companion/morphology"),
        Columns(L.POWER_DECIDED, rr.Scalars, times, {"scalars": power}, source="/companion/morphology"),
        _series(L.ARM_THETA_DECIDED, [f"arm {i} decided" for i in range(1, 5)], list(style.ARM_COLORS), s, points=True),
        _series(L.POWER_DECIDED, ["hover power decided"], [style.DECIDED], s, points=True),
    )


def _decision_text(
    decision: m.MorphologyDecision, theta_deg: FloatArray, before_deg: FloatArray | None, estimate: str | None
) -> str:
    """One decision: moved or held (against the previous decision, or the arms before the first),
    on what estimate, and the figures of the chosen morphology. The companion says why itself
    (``move``, ``reason``); recordings from before it did are judged by the angles."""
    if decision.reason:
        verdict = f"moved the arms: {decision.reason}" if decision.move else decision.reason
    elif before_deg is None:
        verdict = "first decision"
    else:
        turn_deg = float(np.max(np.abs(theta_deg - before_deg)))
        verdict = (
            f"moved the arms by up to {turn_deg:.1f} deg"
            if turn_deg > HOLD_TOLERANCE_DEG
            else f"held (every arm within {HOLD_TOLERANCE_DEG} deg)"
        )
    theta = ", ".join(f"{v:.1f}" for v in theta_deg)
    reachable = "reachable" if decision.equal_thrust_reachable else "not reachable"
    return (
        f"{verdict}, for {estimate or 'no estimate yet'}: theta = [{theta}] deg, "
        f"eta = {decision.efficiency_n_per_w:.4g} N/W (x{decision.efficiency_rel:.3f} of equal thrusts), "
        f"C = {decision.controllability_rad_s2_per_n:.4g}, P = {decision.power_w:.1f} W, equal thrust {reachable}; "
        f"{decision.method or 'solver'} in {1e3 * decision.solve_time_s:.1f} ms"
    )


def _arms_before(run: Run, times: Times) -> list[FloatArray | None]:
    """The measured arm angles (deg) of the latest /arms/state before each time, if there is one."""
    if not run.has("/arms/state"):
        return [None] * len(times)
    msgs = run.messages("/arms/state", m.ArmState)
    at = np.searchsorted(run.times("/arms/state").sample_time_ns, times.sample_time_ns, side="right") - 1
    return [np.degrees(msgs[k].theta_meas_rad[:]) if k >= 0 and len(msgs[k].theta_meas_rad) == 4 else None for k in at]


def _estimate_before(run: Run, times: Times) -> list[str | None]:
    """The latest mass estimate before each time, as text."""
    if not run.has("/companion/estimate"):
        return [None] * len(times)
    msgs = run.messages("/companion/estimate", m.MassEstimate)
    at = np.searchsorted(run.times("/companion/estimate").sample_time_ns, times.sample_time_ns, side="right") - 1
    texts: list[str | None] = []
    for k in at:
        if k < 0:
            texts.append(None)
            continue
        e = msgs[k]
        texts.append(f"m = {e.mass_kg:.3f} kg, CoG ({e.cog_body_m.x:+.3f}, {e.cog_body_m.y:+.3f}) m")
    return texts
