"""The companion's decision object alone: samples in, actions out, no I/O.

Hover thrusts come from the paper's equations written out here, not from the code under test:
eq (1) as printed (``bench/model/geometry.py``'s docstring) and eq (4)-(6): in a steady hover the
thrusts carry the weight and give no moment about the CoG,

    sum f_i = m g,   sum f_i (y_i - y_G) = 0,   sum f_i (x_i - x_G) = 0,   sum k_i f_i = 0.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from bench.companion.decision import Companion, Policy
from bench.companion.estimator import Gates, HoverEstimator
from bench.companion.samples import ArmsSample
from bench.devices.vehicle.flight_sample import FlightSample
from bench.vehicles import load_vehicle

SPEC = load_vehicle()
D, L = SPEC.body.width_m, SPEC.arm.length_m
G = SPEC.gravity_m_s2
X_RAD = np.radians([45.0, 45.0, 45.0, 45.0])
DT_S = 0.02


def rotors_eq1(theta_rad) -> np.ndarray:
    """Eq (1) as printed (theta_3 in r_3)."""
    t1, t2, t3, t4 = theta_rad
    h = D / 2
    return np.array(
        [
            [h + L * math.cos(t1), h + L * math.sin(t1)],
            [-h - L * math.sin(t2), h + L * math.cos(t2)],
            [-h - L * math.cos(t3), -h - L * math.sin(t3)],
            [h + L * math.sin(t4), -h - L * math.cos(t4)],
        ]
    )


def hover_thrusts(theta_rad, mass_kg: float, cog_xy_m) -> np.ndarray:
    """Eq (4)-(6): the thrusts that hover ``mass_kg`` with its CoG at ``cog_xy_m``."""
    r = rotors_eq1(theta_rad) - np.asarray(cog_xy_m)
    a = np.vstack([np.ones(4), r[:, 1], r[:, 0], np.asarray(SPEC.rotor.yaw_coeff_m)])
    return np.linalg.solve(a, [mass_kg * G, 0.0, 0.0, 0.0])


def flight(t: float, f, *, tilt_deg: float = 0.0, rates=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0), airborne=True):
    return FlightSample(t, tuple(float(x) for x in f), math.radians(tilt_deg), 0.0, rates, vel, airborne)


def arms(t: float, theta, moving: bool = False, faulted=()):
    return ArmsSample(t, tuple(float(x) for x in theta), moving, tuple(faulted))


def test_the_yaw_coefficients_alternate():
    k = np.asarray(SPEC.rotor.yaw_coeff_m)
    assert k.shape == (4,) and k[0] == -k[1] == k[2] == -k[3] != 0


@pytest.mark.parametrize(
    ("theta_deg", "mass_kg", "cog_xy_m"),
    [
        ((45, 45, 45, 45), 2.0, (0.0, 0.0)),
        ((70, 20, 10, 80), 3.0, (0.004, 0.051)),
        ((30, 60, 50, 40), 2.4, (-0.02, 0.03)),
    ],
)
def test_estimate_is_exact_on_noiseless_hover_thrusts(theta_deg, mass_kg, cog_xy_m):
    theta = np.radians(theta_deg)
    f = hover_thrusts(theta, mass_kg, cog_xy_m)
    est = HoverEstimator(SPEC)
    est.on_arms(arms(0.0, theta))
    for k in range(100):
        est.on_arms(arms(k * DT_S, theta))
        assert est.on_flight(flight(1.0 + k * DT_S, f)), est.last_rejection
    out = est.estimate(3.0)
    assert out is not None and out.valid and out.confident
    assert out.estimate.mass_kg == pytest.approx(mass_kg, rel=1e-12)  # eq (11)
    assert out.estimate.cog_body_m[:2] == pytest.approx(cog_xy_m, abs=1e-12)  # eq (12)


@pytest.mark.parametrize(
    ("change", "reason"),
    [
        ({"tilt_deg": 8.0}, "tilted"),
        ({"rates": (0.0, 0.5, 0.0)}, "rotating"),
        ({"vel": (0.0, 0.0, 0.4)}, "climbing or sinking"),
        ({"vel": (0.6, 0.0, 0.0)}, "moving horizontally"),
        ({"airborne": False}, "not in the air"),
    ],
)
def test_gates_reject_manoeuvres(change, reason):
    f = hover_thrusts(X_RAD, 2.0, (0.0, 0.0))
    est = HoverEstimator(SPEC)
    for k in range(60):
        est.on_arms(arms(k * DT_S, X_RAD))
        est.on_flight(flight(k * DT_S, f, **change))
    assert est.samples == 0 and est.last_rejection == reason


def test_gates_reject_moving_and_settling_arms_and_acceleration():
    f = hover_thrusts(X_RAD, 2.0, (0.0, 0.0))
    est = HoverEstimator(SPEC)
    est.on_arms(arms(0.0, X_RAD, moving=True))
    assert not est.on_flight(flight(0.0, f)) and est.last_rejection == "arms moving"
    est.on_arms(arms(0.1, X_RAD))
    assert not est.on_flight(flight(0.2, f)) and est.last_rejection == "arms settling"
    for k in range(40):  # the vertical speed ramps at 1 m/s^2 (within the speed gate)
        est.on_arms(arms(1.0 + k * DT_S, X_RAD))
        est.on_flight(flight(1.0 + k * DT_S, f, vel=(0.0, 0.0, -0.1 + k * DT_S * 1.0 if k < 10 else 0.1)))
        if k == 9:
            assert est.last_rejection == "accelerating"


def _drive(companion: Companion, thrust_at, seconds: float, *, noise_n=0.0, seed=0, t0=0.0, faulted=()):
    """Hover samples at 50 Hz; the arms arrive at once where they are sent. Returns the moves."""
    rng = np.random.default_rng(seed)
    theta = np.asarray(companion.theta_meas_rad)
    moves = []
    for k in range(int(seconds / DT_S)):
        t = t0 + k * DT_S
        companion.on_arms(arms(t, theta, faulted=faulted))
        f = thrust_at(t, theta) + rng.normal(0.0, noise_n, 4)
        companion.on_flight(flight(t, f))
        step = companion.step(t)
        if step.move_rad is not None:
            moves.append((t, step.decision))
            theta = np.asarray(step.move_rad)
    return moves, theta


def _payload_world(mass_kg: float, at_xy_m):
    """The thrusts of the vehicle carrying ``mass_kg`` at ``at_xy_m`` (mass model: eq 13 via the solver's
    own module would be the code under test; here the total CoG is the mass-weighted mean of the two)."""
    from bench.model.mass import drone_only

    def thrust_at(_t: float, theta) -> np.ndarray:
        drone = drone_only(SPEC, theta)
        m = float(drone.mass_kg) + mass_kg
        cog = (float(drone.mass_kg) * np.asarray(drone.cog_body_m[:2]) + mass_kg * np.asarray(at_xy_m)) / m
        return hover_thrusts(theta, m, cog)

    return thrust_at


def test_hysteresis_stops_chatter_on_a_noisy_estimate():
    world = _payload_world(1.0, (0.0, 0.15))
    calm = Companion(SPEC)
    moves, _ = _drive(calm, world, 60.0, noise_n=0.3, seed=1)
    assert 1 <= len(moves) <= 2, [d.reason for _t, d in moves]
    # the same noise without hysteresis moves the arms again and again (the test can fail)
    jumpy = Companion(SPEC, policy=Policy(noise_sigmas=0.0, min_mass_change_kg=0.0, min_cog_change_m=0.0))
    jumpy_moves, _ = _drive(jumpy, world, 60.0, noise_n=0.3, seed=1)
    assert len(jumpy_moves) > 5 * len(moves)


def test_a_grab_restarts_the_window_and_the_arms_follow():
    empty, loaded = _payload_world(0.0, (0.0, 0.0)), _payload_world(0.5, (0.0, 0.2))

    def world(t: float, theta):
        return loaded(t, theta) if t >= 20.0 else empty(t, theta)

    c = Companion(SPEC)
    moves, _theta = _drive(c, world, 40.0, noise_n=0.1, seed=2)
    assert c.estimator.restarts >= 1
    after = [d for t, d in moves if t >= 20.0]
    assert after and after[0].reason.startswith("estimate changed: mass")
    assert c.last_good is not None
    assert c.last_good.estimate.payload_mass_kg == pytest.approx(0.5, abs=0.02)
    assert c.last_good.estimate.payload_pos_body_m == pytest.approx((0.0, 0.2), abs=0.01)


def test_an_estimate_out_of_bounds_is_flagged_and_not_used():
    c = Companion(SPEC)
    heavy = _payload_world(6.0, (0.0, 0.0))  # 8 kg: beyond 2.5x the bare vehicle
    moves, _ = _drive(c, heavy, 5.0)
    assert moves == [] and c.last_good is None


def test_a_servo_fault_holds_the_arms_and_pushes_the_geometry_that_is_there():
    c = Companion(SPEC)
    world = _payload_world(1.0, (0.0, 0.15))
    moves, theta = _drive(c, world, 6.0)
    assert moves
    half = (theta + X_RAD) / 2  # arm 2 stuck half way
    c.on_arms(arms(6.0, half, faulted=(2,)))
    step = c.step(6.0)
    assert step.hold and step.decision is not None and "faulted" in step.decision.reason
    assert step.push is not None and step.push["MQ_ARM2_DEG"] == pytest.approx(math.degrees(half[1]))
    more, _ = _drive(c, world, 4.0, t0=6.02, faulted=(2,))
    assert more == []


def test_link_loss_during_a_move_holds_the_arms():
    c = Companion(SPEC)
    world = _payload_world(1.0, (0.0, 0.15))
    theta = X_RAD
    for k in range(300):
        t = k * DT_S
        c.on_arms(arms(t, theta, moving=False))
        c.on_flight(flight(t, world(t, theta)))
        if c.step(t).move_rad is not None:
            break
    c.on_arms(arms(t + DT_S, theta, moving=True))
    c.on_link(False)
    step = c.step(t + DT_S)
    assert step.hold and step.push is None and any("link lost" in line for line in step.log)


def test_gates_have_sane_units():
    g = Gates()
    assert 0 < g.tilt_max_rad < math.radians(10) and g.window_s > 1.0 and g.min_samples > 10


@pytest.mark.parametrize("mode", ["estimate-only", "fixed"])
def test_estimate_only_and_fixed_estimate_but_move_and_push_nothing(mode):
    c = Companion(SPEC, mode)
    world = _payload_world(1.0, (0.0, 0.15))
    estimates, actions = 0, 0
    for k in range(300):
        t = k * DT_S
        if mode != "fixed":  # the fixed X has no servos to report
            c.on_arms(arms(t, X_RAD))
        c.on_flight(flight(t, world(t, X_RAD)))
        step = c.step(t)
        estimates += step.estimate is not None
        actions += step.move_rad is not None or step.push is not None or step.hold
    assert estimates > 0 and actions == 0
    assert c.last_good is not None and c.last_good.estimate.mass_kg == pytest.approx(3.0, rel=1e-6)


def test_a_diverging_estimate_keeps_the_last_good_one():
    c = Companion(SPEC)
    world = _payload_world(1.0, (0.0, 0.15))
    _drive(c, world, 5.0)
    good = c.last_good
    assert good is not None
    # a 1.5 kg jump that the step detector did not see (fed straight into the window's tail)
    est = c.estimator.estimate(5.0)
    assert est is not None
    jumped = dataclasses.replace(est, estimate=dataclasses.replace(est.estimate, mass_kg=est.estimate.mass_kg + 1.5))
    c.estimator.estimate = lambda _now: jumped  # type: ignore[method-assign]
    c.estimator.accepted += 1
    step = c.step(5.6)
    assert step.estimate is not None and not step.estimate.valid and "diverged" in step.estimate.note
    assert c.last_good is good


def test_morph_mode_moves_the_arms_but_pushes_no_model():
    """The paper's middle vehicle: the arms follow the estimate, the controller keeps its nominal X."""
    c = Companion(SPEC, "morph")
    moves, theta = _drive(c, _payload_world(1.0, (0.0, 0.15)), 10.0)
    assert moves and np.max(np.abs(np.degrees(theta) - 45.0)) > 20.0
    pushed = []
    for k in range(100):  # the arms have arrived: an adaptive companion would push its model now
        t = 10.0 + k * DT_S
        c.on_arms(arms(t, theta))
        c.on_flight(flight(t, _payload_world(1.0, (0.0, 0.15))(t, theta)))
        pushed.append(c.step(t).push)
    assert pushed == [None] * 100
    # the adaptive companion, on the same flight, pushes its model (so the check above can fail)
    adaptive = Companion(SPEC)
    theta, pushes = X_RAD, 0
    for k in range(1000):
        t = k * DT_S
        adaptive.on_arms(arms(t, theta))
        adaptive.on_flight(flight(t, _payload_world(1.0, (0.0, 0.15))(t, theta)))
        step = adaptive.step(t)
        theta = np.asarray(step.move_rad) if step.move_rad is not None else theta
        pushes += step.push is not None and "MQ_MASS" in step.push
    assert pushes >= 1


def test_the_paper_solver_steps_from_its_previous_answer_to_eq_10s_fixed_point():
    """Eq (10) in time: the first move is a few steps from X, later ones continue to where eq (10) stops."""
    from bench.model.morphology import optimal_morphology
    from bench.model.vehicle import Payload

    payload = Payload(1.0, (0.0, 0.15))
    policy = Policy(paper_steps=1, min_saving_rel=0.0005)
    c = Companion(SPEC, solver="paper", policy=policy)
    moves, theta = _drive(c, _payload_world(1.0, (0.0, 0.15)), 30.0)
    first = np.asarray(moves[0][1].theta_rad)
    converged = optimal_morphology(SPEC, c.payload_of(c.last_good), method="paper").theta_rad
    one_step = optimal_morphology(SPEC, payload, method="paper", max_iter=1).theta_rad
    assert np.degrees(np.max(np.abs(first - one_step))) < 2.0  # one step of eq (10) from X
    assert np.degrees(np.max(np.abs(first - converged))) > 5.0  # ... which is not yet its answer
    assert len(moves) >= 2 and np.degrees(np.max(np.abs(theta - converged))) < 1.0
    # the exact solver's answer is elsewhere on the diagonal, where eq (10) stops short (docs/results.md)
    diag = Payload(1.0, (0.15 / math.sqrt(2), 0.15 / math.sqrt(2)))
    gap = optimal_morphology(SPEC, diag, method="paper").theta_rad - optimal_morphology(SPEC, diag).theta_rad
    assert np.degrees(np.max(np.abs(gap))) > 10.0


def test_a_prior_estimate_morphs_and_pushes_on_the_ground():
    flown = Companion(SPEC)
    _drive(flown, _payload_world(1.0, (0.0, 0.15)), 10.0)
    prior = flown.last_good
    assert prior is not None
    c = Companion(SPEC)
    step = c.prime(prior, 0.0)
    assert step.move_rad is not None and c.settling
    goal = np.asarray(step.move_rad)
    assert np.degrees(np.max(np.abs(goal - np.asarray(flown.decisions[-1].theta_rad)))) < 1.0
    c.on_arms(arms(0.5, goal))
    c.on_flight(flight(0.5, np.zeros(4), airborne=False))
    pushed = c.step(0.5).push
    assert pushed is not None and pushed["MQ_MASS"] == pytest.approx(prior.estimate.mass_kg, rel=1e-3)
    assert not c.settling


def test_the_arms_wait_for_a_calm_vehicle():
    world = _payload_world(1.0, (0.0, 0.15))
    c = Companion(SPEC)
    for k in range(300):  # a good estimate, but the vehicle rolls 25 deg (a take-off's transient)
        t = k * DT_S
        c.on_arms(arms(t, X_RAD))
        c.on_flight(flight(t, world(t, X_RAD), tilt_deg=25.0))
        assert c.step(t).move_rad is None
    assert c.last_good is not None
    moves, _ = _drive(c, world, 2.0, t0=6.0)  # level again: the move comes
    assert moves


def test_an_estimate_within_its_noise_at_the_optimum_is_not_solved_again(monkeypatch):
    import bench.companion.decision as decision
    from bench.model.morphology import optimal_morphology
    from bench.model.vehicle import Payload

    solves = []

    def counted(*args, **kwargs):
        solves.append(args[1])
        return optimal_morphology(*args, **kwargs)

    monkeypatch.setattr(decision, "optimal_morphology", counted)
    c = Companion(SPEC)
    moves, theta = _drive(c, _payload_world(1.0, (0.0, 0.15)), 30.0, noise_n=0.3, seed=1)
    held = [d for d in c.decisions if not d.move]
    assert 1 <= len(moves) <= 2 and len(held) >= 40  # an estimate every 0.5 s, nearly all held
    assert len(solves) <= len(moves) + 2  # the first estimate, the moves (and a hold before arriving)
    assert any("not re-solved" in d.reason for d in held)
    # the arms are at the solver's own (cold) answer for the estimate they last moved on, and that
    # estimate's noise (0.3 N per rotor) keeps them within a few degrees of the true payload's optimum
    assert c.basis is not None
    basis = optimal_morphology(SPEC, c.payload_of(c.basis) or Payload.none()).theta_rad
    assert np.degrees(np.abs(theta - basis)).max() < 0.5
    truth = optimal_morphology(SPEC, Payload(1.0, (0.0, 0.15))).theta_rad
    assert np.degrees(np.abs(theta - truth)).max() < 3.0
