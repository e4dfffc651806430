"""The companion's estimator run offline on a recorded flight: ``bench estimate REC``.

::

    result = estimate_recording(Path("flight.mcap"))          # an imported ULog or a bench recording
    print(result.final.estimate.mass_kg, result.hte)

The recording's ``/vehicle/rotors`` (``thrust_n``), ``/vehicle/state`` (attitude, body rates, NED
velocity), ``/vehicle/mode`` (armed, landed state) and ``/arms/state`` (if there: else the arms are
taken as the X configuration, and the result says so) are sampled at the companion's rate,
:data:`RATE_HZ`, each value the latest at or before the tick, and fed to the very
:class:`~bench.companion.decision.Companion` the shell runs (estimate-only: nothing is decided), so the
estimate is eq (11)-(14) as in flight. Every usable estimate is kept (its window: the
estimator's :attr:`~bench.companion.dynamic_estimator.DynamicGates.window_s` before its time).

Where the recording holds PX4's ``/px4/hover_thrust_estimate`` (``hover_thrust``: the normalised
collective thrust that hovers, HoverThrustEstimate.msg), :func:`hte_mass_kg` gives the mass it
implies, beside ours, under the assumption it states (:data:`HTE_ASSUMPTION`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bench.companion.decision import Companion
from bench.companion.estimator import WindowEstimate
from bench.companion.samples import ArmsSample
from bench.devices.vehicle.flight_sample import FlightSample
from bench.errors import RecordingError
from bench.model.control import quat_to_euler
from bench.model.vehicle import VehicleSpec
from bench.telemetry.reader import open_recording
from bench.telemetry.topics import PX4_PREFIX
from bench.vehicles import load_vehicle

#: the companion's sample rate (Hz), as in flight (bench.companion.lockstep)
RATE_HZ = 50.0
#: MAV_LANDED_STATE_IN_AIR
_IN_AIR = 2
HTE_TOPIC = PX4_PREFIX + "hover_thrust_estimate"
HTE_ASSUMPTION = (
    "level hover with equal rotors: each motor's normalised thrust = hover_thrust; PX4's thrust curve "
    "THR_MDL_FAC k maps it to the output u (k u^2 + (1 - k) u = hover_thrust); the motor gives "
    "f = CA_ROTORn_CT u^2 (the bench's rotor model); m = sum(f) / g"
)


def hte_mass_kg(hover_thrust: float, ct_n: Sequence[float], thr_mdl_fac: float, gravity_m_s2: float) -> float:
    """The mass PX4's hover thrust implies under :data:`HTE_ASSUMPTION`."""
    k = min(max(thr_mdl_fac, 0.0), 1.0)
    h = min(max(hover_thrust, 0.0), 1.0)
    u = h if k == 0.0 else (-(1.0 - k) + math.sqrt((1.0 - k) ** 2 + 4.0 * k * h)) / (2.0 * k)
    return sum(ct * u * u for ct in ct_n) / gravity_m_s2


@dataclass(frozen=True)
class HteMass:
    """PX4's hover thrust estimate at the time of our final estimate, and the mass it implies."""

    time_s: float
    hover_thrust: float
    hover_thrust_sigma: float
    mass_kg: float
    thr_mdl_fac: float
    assumption: str = HTE_ASSUMPTION


@dataclass
class OfflineEstimate:
    """What ``bench estimate`` reports."""

    path: Path
    #: the last usable estimate (None: the flight gave none), and every usable one in order
    final: WindowEstimate | None
    history: list[WindowEstimate]
    #: samples fed, of them in the air, of them taken by the estimator
    samples: int
    airborne: int
    accepted: int
    window_s: float
    #: where the arm angles came from
    arms: str
    hte: HteMass | None
    notes: list[str] = field(default_factory=list)


_TOPICS = ("/vehicle/rotors", "/vehicle/state", "/vehicle/mode", "/arms/state", HTE_TOPIC)


def estimate_recording(path: Path, spec: VehicleSpec | None = None, *, shown: Path | None = None) -> OfflineEstimate:
    """Run the companion's estimator over the recording at ``path`` (``RecordingError`` naming ``shown``,
    default ``path``, if it has no rotor thrusts or no vehicle state)."""
    spec = spec or load_vehicle()
    name = shown or path
    rec = open_recording(path)
    topics = rec.by_topic(_TOPICS)
    notes: list[str] = []
    rotors = topics.get("/vehicle/rotors")
    state = topics.get("/vehicle/state")
    if rotors is None or state is None:
        missing = " and ".join(t for t in ("/vehicle/rotors", "/vehicle/state") if t not in topics)
        raise RecordingError(f"{name}: no {missing}, nothing to estimate from")
    thrust_t = np.asarray(rotors.log_time_ns)
    thrusts = [tuple(r.thrust_n) for r in rotors.messages]  # type: ignore[attr-defined]
    if not any(len(f) >= 4 for f in thrusts):
        raise RecordingError(
            f"{name}: /vehicle/rotors has no thrust_n (a ULog without CA_ROTORn_CT parameters?), nothing to estimate"
        )
    state_t = np.asarray(state.log_time_ns)
    mode = topics.get("/vehicle/mode")
    arms = topics.get("/arms/state")
    companion = Companion(spec, "estimate-only" if arms is not None else "fixed")
    arms_from = "/arms/state" if arms is not None else "none recorded: the X configuration (45 deg) assumed"
    t0 = int(min(thrust_t[0], state_t[0]))
    start, end = max(thrust_t[0], state_t[0]), min(thrust_t[-1], state_t[-1])
    ticks = np.arange(start, end + 1, round(1e9 / RATE_HZ), dtype=np.int64)
    fed = airborne = 0
    for t_ns in ticks:
        i = int(np.searchsorted(thrust_t, t_ns, side="right")) - 1
        j = int(np.searchsorted(state_t, t_ns, side="right")) - 1
        f = thrusts[i]
        if len(f) < 4:
            continue
        s = state.messages[j]
        in_air = _in_air(mode, int(t_ns), s)
        t_s = (int(t_ns) - t0) * 1e-9
        q = s.q_wxyz  # type: ignore[attr-defined]
        roll, pitch, _ = quat_to_euler((q.w, q.x, q.y, q.z))
        r, v = s.rates_body_rad_s, s.vel_ned_m_s  # type: ignore[attr-defined]
        sample = FlightSample(
            time_s=t_s,
            rotor_thrust_n=(f[0], f[1], f[2], f[3]),
            roll_rad=roll,
            pitch_rad=pitch,
            rates_body_rad_s=(r.x, r.y, r.z),
            vel_ned_m_s=(v.x, v.y, v.z),
            airborne=in_air,
        )
        companion.on_flight(sample)
        if arms is not None:
            k = int(np.searchsorted(np.asarray(arms.log_time_ns), t_ns, side="right")) - 1
            if k >= 0:
                a = arms.messages[k]
                th = tuple(a.theta_meas_rad)  # type: ignore[attr-defined]
                companion.on_arms(ArmsSample(t_s, (th[0], th[1], th[2], th[3]), bool(a.moving)))  # type: ignore[attr-defined]
        companion.step(t_s)
        fed += 1
        airborne += in_air
    if airborne == 0:
        notes.append("never in the air (armed and not landed): no hover to estimate from")
    history = list(companion.history)
    final = history[-1] if history else None
    hte = None
    hte_topic = topics.get(HTE_TOPIC)
    if hte_topic is None:
        notes.append("no hover_thrust_estimate in the recording: no PX4 mass to compare")
    elif final is not None:
        hte = _hte(hte_topic.log_time_ns, hte_topic.messages, t0, final.time_s, rec.metadata, spec, notes)
    window_s = float(getattr(companion.estimator.gates, "window_s", math.nan))
    return OfflineEstimate(
        path, final, history, fed, airborne, companion.estimator.accepted, window_s, arms_from, hte, notes
    )


def _in_air(mode: object, t_ns: int, s: object) -> bool:
    """Armed and in the air at ``t_ns``: /vehicle/mode's landed state if recorded, else /vehicle/state's flags."""
    if mode is not None:
        times = mode.log_time_ns  # type: ignore[attr-defined]
        k = int(np.searchsorted(np.asarray(times), t_ns, side="right")) - 1
        if k >= 0:
            msg = mode.messages[k]  # type: ignore[attr-defined]
            return bool(msg.armed) and int(msg.landed_state) == _IN_AIR
    return bool(s.armed) and not bool(s.landed)  # type: ignore[attr-defined]


def _hte(
    times_ns: Sequence[int],
    messages: Sequence[object],
    t0_ns: int,
    at_s: float,
    metadata: Mapping[str, Mapping[str, str]],
    spec: VehicleSpec,
    notes: list[str],
) -> HteMass | None:
    params = metadata.get("ulog_parameters", {})
    try:
        ct = [float(params[f"CA_ROTOR{i}_CT"]) for i in range(4)]
    except (KeyError, ValueError):
        notes.append("no CA_ROTORn_CT parameters in the recording's metadata: no mass from hover_thrust_estimate")
        return None
    fac = float(params.get("THR_MDL_FAC", "0") or 0.0)
    at_ns = t0_ns + round(at_s * 1e9)
    best = None
    for t_ns, msg in zip(times_ns, messages, strict=True):
        fields = msg.fields  # type: ignore[attr-defined]
        if t_ns > at_ns:
            break
        if "hover_thrust" in fields and fields.get("valid", 1.0) != 0.0:
            best = (t_ns, fields)
    if best is None:
        notes.append("no valid hover_thrust_estimate before our estimate")
        return None
    t_ns, fields = best
    h = float(fields["hover_thrust"])
    sigma = math.sqrt(max(float(fields.get("hover_thrust_var", math.nan)), 0.0))
    mass = hte_mass_kg(h, ct, fac, spec.gravity_m_s2)
    return HteMass((t_ns - t0_ns) * 1e-9, h, sigma, mass, fac)
