"""The companion's MCAP records: ``/companion/estimate``, ``/companion/morphology``, ``/companion/params``."""

from __future__ import annotations

import math

from google.protobuf.message import Message

from bench.companion.decision import Decision, Step
from bench.companion.estimator import WindowEstimate
from bench.telemetry import messages as m

ESTIMATE_TOPIC = "/companion/estimate"
MORPHOLOGY_TOPIC = "/companion/morphology"
PARAMS_TOPIC = "/companion/params"
LOG_TOPIC = "/log"
#: foxglove.Log levels
INFO: m.Log.Level.ValueType = m.Log.INFO
WARNING: m.Log.Level.ValueType = m.Log.WARNING


def estimate_message(est: WindowEstimate, t_ns: int) -> m.MassEstimate:
    """``/companion/estimate`` (source "estimate"): eq (11)-(14) on the window, with what stands behind it."""
    e = est.estimate
    msg = m.MassEstimate(
        mass_kg=e.mass_kg,
        inertia_body_kg_m2=[float(v) for v in e.mass.inertia_body_kg_m2.ravel()],
        payload_mass_kg=e.payload_mass_kg,
        source="estimate",
        samples=est.samples,
        confident=est.confident,
        valid=est.valid,
        note=est.note,
        mass_sigma_kg=est.mass_sigma_kg if math.isfinite(est.mass_sigma_kg) else 0.0,
        cog_sigma_m=est.cog_sigma_m if math.isfinite(est.cog_sigma_m) else 0.0,
    )
    msg.timestamp.FromNanoseconds(t_ns)
    msg.cog_body_m.x, msg.cog_body_m.y, msg.cog_body_m.z = (float(v) for v in e.cog_body_m)
    msg.payload_pos_body_m.x, msg.payload_pos_body_m.y = (float(v) for v in e.payload_pos_body_m)
    return msg


def decision_message(d: Decision, t_ns: int) -> m.MorphologyDecision:
    """``/companion/morphology``: every decision, with why it moved or held."""
    msg = m.MorphologyDecision(
        theta_deg=[math.degrees(t) for t in d.theta_rad],
        move=d.move,
        reason=d.reason,
        theta_measured_deg=[math.degrees(t) for t in d.theta_meas_rad],
        saving_w=d.saving_w,
    )
    if d.result is not None:
        fig = d.result.figures
        msg.thrust_n.extend(float(f) for f in fig.thrust_n)
        msg.efficiency_n_per_w = float(fig.efficiency)
        msg.controllability_rad_s2_per_n = float(fig.controllability)
        msg.efficiency_rel = float(fig.efficiency_rel)
        msg.power_w = float(fig.power_w)
        msg.method = d.result.method
        msg.equal_thrust_reachable = bool(d.result.equal_thrust_reachable)
    msg.timestamp.FromNanoseconds(t_ns)
    return msg


def param_message(name: str, value: float, result: str, t_ns: int) -> m.VehicleCommand:
    """``/companion/params``: one parameter push ("sent") or its echo ("ok", "failed: ...")."""
    msg = m.VehicleCommand(name="set_param", args=[value], text=name, result=result)
    msg.timestamp.FromNanoseconds(t_ns)
    return msg


def step_messages(step: Step, t_ns: int, push_result: str) -> list[tuple[str, Message]]:
    """What one :class:`Step` records on the companion's topics: its estimate, its decision and each
    parameter it pushes (with ``push_result``: "sent" when an echo will follow, "ok" when applied)."""
    out: list[tuple[str, Message]] = []
    if step.estimate is not None:
        out.append((ESTIMATE_TOPIC, estimate_message(step.estimate, t_ns)))
    if step.decision is not None:
        out.append((MORPHOLOGY_TOPIC, decision_message(step.decision, t_ns)))
    for name, value in (step.push or {}).items():
        out.append((PARAMS_TOPIC, param_message(name, value, push_result, t_ns)))
    return out


def log_message(text: str, t_ns: int, level: m.Log.Level.ValueType = WARNING) -> m.Log:
    """``/log`` from the companion (:data:`INFO` or :data:`WARNING`)."""
    msg = m.Log(level=level, message=text, name="companion")
    msg.timestamp.FromNanoseconds(t_ns)
    return msg
