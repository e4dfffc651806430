"""DynamicEstimator against the simulator's truth, in lockstep, beside HoverEstimator on the same samples.

Each flight steps :class:`SimVehicle` directly at 50 Hz (the lockstep companion's rate), makes the
:class:`FlightSample` the lockstep companion makes (:func:`bench.companion.lockstep.flight_sample`:
estimates and motor outputs only) and feeds both estimators. Expected values are the simulator's
true mass and CoG (its snapshot), never the estimator's. The per-rotor thrust spread of the noise
model is switched off: it is a calibration bias of CA_ROTORn_CT that no thrust-based estimator can
see (both estimators carry it alike); every other noise (estimates, gyro, gusts) is on.
``pytest -s`` prints the comparison figures.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pytest

from bench.companion.dynamic_estimator import DynamicEstimator, DynamicGates
from bench.companion.estimator import HoverEstimator, WindowEstimate
from bench.companion.lockstep import flight_sample
from bench.companion.samples import ArmsSample
from bench.devices.vehicle.flight_sample import FlightSample
from bench.model.geometry import X_CONFIG_RAD
from bench.model.mass import mass_properties
from bench.model.vehicle import Payload
from bench.sim.vehicle.noise import NoiseSpec
from bench.sim.vehicle.vehicle import SimVehicle
from bench.vehicles import load_vehicle

SPEC = load_vehicle()
NOISE = dataclasses.replace(NoiseSpec(), thrust_spread=0.0)
SIDE = 0.20 / math.sqrt(2.0)
ALT_M = 2.0
EVERY_TICKS = 20  # 50 Hz
ESTIMATE_EVERY = 5  # an estimate every 0.1 s


@dataclass
class Point:
    time_s: float
    usable: bool
    valid: bool
    mass_err_rel: float
    cog_err_m: float
    arms_moving: bool


@dataclass
class Flown:
    liftoff_s: float
    at_altitude_s: float
    dynamic: list[Point] = field(default_factory=list)
    hover: list[Point] = field(default_factory=list)
    dyn: DynamicEstimator | None = None
    hov: HoverEstimator | None = None
    ground_rejections: list[str] = field(default_factory=list)

    @staticmethod
    def first_usable(points: list[Point], after_s: float = 0.0) -> Point | None:
        return next((p for p in points if p.usable and p.time_s >= after_s), None)


def _point(e: WindowEstimate | None, mass_kg: float, cog: tuple[float, ...], moving: bool) -> Point | None:
    if e is None:
        return None
    dm = (e.estimate.mass_kg - mass_kg) / mass_kg
    dc = float(np.hypot(*(np.asarray(e.estimate.cog_body_m[:2]) - np.asarray(cog[:2]))))
    return Point(e.time_s, e.usable, e.valid, dm, dc, moving)


def fly(
    payload: Payload | None,
    fly_s: float,
    *,
    vehicle: str = "morphing",
    controller: str | None = None,
    seed: int = 3,
    script: Callable[[SimVehicle, float], None] | None = None,
) -> Flown:
    """Arm, take off to ALT_M and hold until ``fly_s``; ``script(vehicle, t)`` runs at 50 Hz."""
    veh = SimVehicle(vehicle=vehicle, controller=controller, payload=payload, seed=seed, noise=NOISE)  # type: ignore[arg-type]
    dyn, hov = DynamicEstimator(SPEC), HoverEstimator(SPEC)
    ct = tuple(float(veh.params[f"CA_ROTOR{n}_CT"]) for n in range(4))
    veh.step(500)
    assert veh.arm()[0].name == "ACCEPTED"
    assert veh.takeoff(ALT_M)[0].name == "ACCEPTED"
    liftoff = at_alt = math.nan
    flown = Flown(math.nan, math.nan, dyn=dyn, hov=hov)
    k = 0
    while veh.time_s < fly_s:
        veh.step(EVERY_TICKS)
        t = veh.time_s
        if script is not None:
            script(veh, t)
        st = veh.state
        assert st.crashed is None, st.crashed
        if math.isnan(liftoff) and not veh.body.in_contact:
            liftoff = t
        if math.isnan(at_alt) and -st.true_pos_ned_m[2] >= ALT_M - 0.1:
            at_alt = t
        th = st.theta_meas_rad
        moving = any(abs(a - b) > 1e-4 for a, b in zip(st.theta_goal_rad, th, strict=True))
        arms = ArmsSample(t, (th[0], th[1], th[2], th[3]), moving)
        fs = flight_sample(st, ct)
        for est in (dyn, hov):
            est.on_arms(arms)
            est.on_flight(fs)
        if veh.body.in_contact:
            flown.ground_rejections.append(dyn.last_rejection)
        k += 1
        if k % ESTIMATE_EVERY == 0:
            for est, points in ((dyn, flown.dynamic), (hov, flown.hover)):
                p = _point(est.estimate(t), st.mass_kg, st.cog_body_m, moving)
                if p is not None:
                    points.append(p)
    flown.liftoff_s, flown.at_altitude_s = liftoff, at_alt
    return flown


def _report(name: str, flown: Flown) -> None:
    for label, points in (("dynamic", flown.dynamic), ("hover", flown.hover)):
        first = Flown.first_usable(points)
        used = [p for p in points if p.usable]
        if first is None:
            print(f"[{name}] {label}: no usable estimate")
            continue
        worst_m = max(abs(p.mass_err_rel) for p in used)
        worst_c = max(p.cog_err_m for p in used)
        print(
            f"[{name}] {label}: first usable {first.time_s - flown.liftoff_s:.2f} s after liftoff "
            f"(altitude reached {flown.at_altitude_s - flown.liftoff_s:.2f} s after), error then "
            f"{first.mass_err_rel * 100:+.2f} % / {first.cog_err_m * 1000:.2f} mm; worst usable "
            f"{worst_m * 100:.2f} % / {worst_c * 1000:.2f} mm over {len(used)} estimates"
        )


@pytest.fixture(scope="module")
def hover_flight() -> Flown:
    return fly(Payload(1.0, (0.0, 0.15)), 10.0)


@pytest.fixture(scope="module")
def diagonal_flight() -> Flown:
    return fly(Payload(1.0, (SIDE, SIDE)), 16.0, vehicle="fixed", controller="conventional")


def test_steady_hover_matches_the_truth(hover_flight):
    """(a) 1 kg at (0, 0.15): within 1 % and 3 mm once settled, and as eq (13) of the true payload says."""
    f = hover_flight
    _report("a hover", f)
    truth = mass_properties(SPEC, X_CONFIG_RAD, Payload(1.0, (0.0, 0.15)))
    settled = [p for p in f.dynamic if p.time_s >= f.at_altitude_s + 2.0]
    assert settled and all(p.usable for p in settled)
    assert max(abs(p.mass_err_rel) for p in settled) < 0.01
    assert max(p.cog_err_m for p in settled) < 0.003
    last = f.dyn.estimate(f.dynamic[-1].time_s)
    assert last is not None
    assert last.estimate.mass_kg == pytest.approx(float(truth.mass_kg), rel=0.01)
    assert np.allclose(last.estimate.cog_body_m[:2], truth.cog_body_m[:2], atol=0.003)
    # the inertia of eq (13) for the estimated payload is close to the true one
    assert np.allclose(last.estimate.mass.inertia_body_kg_m2, truth.inertia_body_kg_m2, rtol=0.05, atol=2e-4)
    first_dyn, first_hov = Flown.first_usable(f.dynamic), Flown.first_usable(f.hover)
    assert first_dyn is not None and first_hov is not None
    assert first_dyn.time_s < first_hov.time_s


def test_confident_during_the_take_off(diagonal_flight):
    """(b) 1 kg at 20 cm on the diagonal, fixed X: confident and right before the hover point."""
    f = diagonal_flight
    _report("b/c diagonal", f)
    first = Flown.first_usable(f.dynamic)
    assert first is not None
    assert f.liftoff_s < first.time_s < f.at_altitude_s
    climb = [p for p in f.dynamic if p.usable and p.time_s < f.at_altitude_s]
    assert max(abs(p.mass_err_rel) for p in climb) < 0.03
    assert max(p.cog_err_m for p in climb) < 0.005
    assert Flown.first_usable(f.hover, 0.0) is None or Flown.first_usable(f.hover).time_s > f.at_altitude_s


def test_rocking_hold_stays_within_bounds(diagonal_flight):
    """(c) the rocking hold after the climb: every estimate valid, the usable ones right."""
    f = diagonal_flight
    hold = [p for p in f.dynamic if p.time_s >= f.at_altitude_s]
    assert len(hold) > 50
    assert all(p.valid for p in hold)
    used = [p for p in hold if p.usable]
    print(f"[c rocking] usable {len(used)} of {len(hold)} estimates in the hold (the rest: sigma over the limits)")
    assert len(used) > 0.5 * len(hold)
    assert max(abs(p.mass_err_rel) for p in used) < 0.03
    assert max(p.cog_err_m for p in used) < 0.005


def test_moving_arms_do_not_bias_the_estimate():
    """(d) the arms commanded through a wide move in flight; estimates while and after they move."""
    goal = (0.3, 1.2, 0.5, 0.9)

    def script(veh: SimVehicle, t: float) -> None:
        if round(t * 1000) == 7000:
            veh.command_arms(goal)

    f = fly(Payload(1.0, (0.0, 0.15)), 11.0, script=script)
    _report("d arms", f)
    moving = [p for p in f.dynamic if p.arms_moving]
    assert len(moving) >= 2  # the servos take ~0.3 s for the widest turn; the 2 s window spans it to 9 s
    window = [p for p in f.dynamic if p.time_s >= 6.0]
    assert all(p.usable for p in window)
    assert max(abs(p.mass_err_rel) for p in window) < 0.01
    assert max(p.cog_err_m for p in window) < 0.003


def test_a_grab_restarts_and_reconverges():
    """(e) 0.5 kg grabbed at (0, 0.2) in the hold (the grasp trial's object): a restart, then the new truth."""
    grab_s = 7.0
    obj = Payload(0.5, (0.0, 0.2))

    def script(veh: SimVehicle, t: float) -> None:
        if round(t * 1000) == round(grab_s * 1000):
            veh.set_pickup(obj)
            assert veh.gripper(True)[0].name == "ACCEPTED"

    f = fly(None, 11.0, script=script)
    assert f.dyn is not None and f.dyn.restarts >= 1
    before = [p for p in f.dynamic if p.usable and f.at_altitude_s <= p.time_s < grab_s]
    assert before and max(abs(p.mass_err_rel) for p in before) < 0.01
    again = Flown.first_usable(f.dynamic, grab_s + 0.05)
    assert again is not None and again.time_s < grab_s + 2.0
    after = [p for p in f.dynamic if p.usable and p.time_s >= again.time_s]
    assert max(abs(p.mass_err_rel) for p in after) < 0.015
    assert max(p.cog_err_m for p in after) < 0.003
    hov_again = Flown.first_usable(f.hover, grab_s + 0.05)
    print(
        f"[e grab] dynamic: usable again {again.time_s - grab_s:.2f} s after the grab "
        f"({again.mass_err_rel * 100:+.2f} % / {again.cog_err_m * 1000:.2f} mm), restarts {f.dyn.restarts}; "
        f"hover: {'none' if hov_again is None else f'{hov_again.time_s - grab_s:.2f} s'}"
    )


def test_ground_samples_are_rejected(hover_flight):
    """(f) on the ground (before the liftoff) no sample is taken: the feet carry load."""
    assert hover_flight.ground_rejections
    assert set(hover_flight.ground_rejections) == {"not in the air"}


def _sample(t: float, **over: object) -> FlightSample:
    base: dict[str, object] = dict(
        time_s=t,
        rotor_thrust_n=(7.0, 7.0, 7.0, 7.0),
        roll_rad=0.0,
        pitch_rad=0.0,
        rates_body_rad_s=(0.0, 0.0, 0.0),
        vel_ned_m_s=(0.0, 0.0, 0.0),
        airborne=True,
    )
    base.update(over)
    return FlightSample(**base)  # type: ignore[arg-type]


def test_gates_on_synthetic_samples():
    """Ground, saturated, nonfinite samples and missing arms are left out, and restart the filters."""
    est = DynamicEstimator(SPEC, DynamicGates(settle_s=0.1))
    assert not est.on_flight(_sample(0.0))
    assert est.last_rejection == "no arm angles"
    x = tuple(float(v) for v in X_CONFIG_RAD)
    est.on_arms(ArmsSample(0.0, (x[0], x[1], x[2], x[3]), False))
    assert not est.on_flight(_sample(0.02, airborne=False))
    assert est.last_rejection == "not in the air"
    assert not est.on_flight(_sample(0.04, rotor_thrust_n=(7.0, 7.0, 7.0, SPEC.rotor.max_thrust_n)))
    assert est.last_rejection == "rotor saturated"
    assert not est.on_flight(_sample(0.06, rotor_thrust_n=(7.0, 0.0, 7.0, 7.0)))
    assert est.last_rejection == "rotor saturated"
    assert not est.on_flight(_sample(0.08, vel_ned_m_s=(0.0, 0.0, math.nan)))
    assert est.last_rejection == "nonfinite value"
    taken = [est.on_flight(_sample(0.1 + 0.02 * i)) for i in range(40)]
    assert not taken[0] and est.last_rejection == ""  # settled: the last one was taken
    assert taken[-1] and est.accepted == sum(taken)
    e = est.estimate(0.9)
    assert e is not None
    # 28 N in a level, still hover: eq (11)
    assert e.estimate.mass_kg == pytest.approx(28.0 / SPEC.gravity_m_s2, rel=1e-6)
    assert e.valid
    est.reset()
    assert est.samples == 0 and est.estimate(1.0) is None


def test_the_innovation_in_floats_is_the_models_balance_residual():
    """The per-sample step check's residuals, written out in floats, against eq (11)+/(12)+ of the model."""
    from bench.model.dynamic_estimation import balance_residuals

    spec = load_vehicle()
    est = DynamicEstimator(spec)
    veh = SimVehicle(payload=Payload(1.0, (0.05, 0.12)), seed=3)
    veh.arm()
    veh.takeoff(2.0)
    theta = np.radians([70.0, 30.0, 20.0, 80.0])
    veh.command_arms(theta)
    ct = tuple(float(veh.params[f"CA_ROTOR{n}_CT"]) for n in range(4))
    checked = 0
    for k in range(600):  # 12 s at 50 Hz: the climb, the arms moving, the hover
        veh.step(20)
        s = veh.state
        est.on_arms(ArmsSample(s.time_s, tuple(s.theta_meas_rad), False))
        if est.on_flight(flight_sample(s, ct)) and est._fit is not None and k % 10 == 0:
            if k % 50 == 0:
                est.estimate(s.time_s)  # a new prior payload for J and c
            row, fit = est._window[-1], est._fit
            force, moment = balance_residuals(
                spec, est._samples([row]), est._prior, fit.mass_kg, fit.first_moment_kg_m, est.gates.drag_n_s_m
            )
            e_force, e_moment = est._innovation(row, fit)
            assert e_force == pytest.approx(abs(float(force[0])), rel=1e-9, abs=1e-12)
            assert e_moment == pytest.approx(float(np.linalg.norm(moment[0])), rel=1e-9, abs=1e-12)
            checked += 1
    assert checked >= 20 and est._prior is not None
