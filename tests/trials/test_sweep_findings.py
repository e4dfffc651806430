"""What docs/results.md reports of the paper's experiment, pinned on flights of the grid's own settings.

* Which vehicle crashes where, at which gains: with 1 kg at 20 cm on an axis and the rate loop's
  roll/pitch integral at its earlier 50 (``bench-i50``) the fixed X, the morphing vehicle with the
  conventional controller and the morphing vehicle with the adaptive one all tip over on their feet
  at take-off, before lift-off (nothing can see the payload until the feet leave the ground), and
  at 15 cm none does; on the ``bench`` gains (integral 150) nothing crashes.
* With the payload carried over from a first flight (``Companion.prime``) the adaptive vehicle takes
  off on ``bench-i50`` at 20 cm on every seed and holds within 1 % of the true optimum's power.
* The three-way ordering of the hold's position error at 15 cm on +y, seeds 0-2.
* Where the dynamic estimator changes the picture: at 20 cm on the diagonal the X rocks in a limit
  cycle from its model (not from thrust); the morphing vehicle now estimates through the rocking,
  morphs, and holds still.
* The grasp: the estimate settles on the new mass after the grab and after the release.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from bench.companion.decision import controller_params
from bench.model.geometry import X_CONFIG_RAD
from bench.model.morphology import optimal_morphology
from bench.model.vehicle import Payload
from bench.sim.build import build_sim, sim_spec
from bench.sim.lockstep import run_lockstep
from bench.sim.vehicle.vehicle import SimVehicle
from bench.trials.sweep.carry_over import fly_carried_over
from bench.trials.sweep.flights import fly_grasp, fly_hover, tilt_deg
from bench.trials.sweep.grid import HoverGrid, RunKey
from bench.vehicles import load_vehicle

SPEC = load_vehicle()
SEEDS = (0, 1, 2)


def _fly(variant: str, direction: str, distance_m: float, seed: int, gains: str) -> dict[str, Any]:
    return fly_hover(RunKey(variant, direction, distance_m, seed, "exact", gains), HoverGrid().hover)


@pytest.mark.slow
@pytest.mark.parametrize("direction", ["+x", "+y"])
def test_on_the_soft_gains_every_vehicle_at_x_tips_over_at_take_off_at_20_cm(direction: str) -> None:
    """The paper's crash of the conventional quadrotor at 20 cm, and why morphing alone does not help."""
    for variant in ("fixed", "morphing-conventional", "morphing"):
        for seed in SEEDS:
            r = _fly(variant, direction, 0.20, seed, "bench-i50")
            assert r["outcome"] == "crashed" and "tilt" in r["crashed"], (variant, seed)
            assert r["crash_phase"] == "takeoff" and r["crashed_at_s"] < 1.0, (variant, seed, r["crashed_at_s"])
            # before lift-off: no estimate, no move (the feet carry the load until the vehicle leaves the ground)
            assert r["companion"]["first_estimate_s"] is None and r["companion"]["arm_moves"] == 0


@pytest.mark.slow
def test_at_15_cm_the_soft_gains_fly_and_at_20_cm_the_bench_gains_do() -> None:
    for direction in ("+x", "+y"):
        r = _fly("fixed", direction, 0.15, 0, "bench-i50")
        assert r["outcome"] == "ok", (direction, r["crashed"])
        assert 20.0 < r["phases"]["takeoff"]["tilt_max_deg"] < 60.0  # it tilts, and recovers
    r = _fly("fixed", "+y", 0.20, 0, "bench")
    assert r["outcome"] == "ok" and 30.0 < r["phases"]["takeoff"]["tilt_max_deg"] < 45.0


@pytest.mark.slow
def test_the_payload_carried_over_lets_the_adaptive_vehicle_take_off_on_the_soft_gains() -> None:
    """20 cm on +y, bench-i50: a first flight on the bench gains finds the payload, the second starts from it."""
    for seed in SEEDS:
        r = fly_carried_over("+y", 0.20, seed)
        assert r.fixed_crash is not None and r.morphing_crash is not None  # without the prior: over
        assert r.first_crash is None and r.estimate_mass_kg == pytest.approx(3.0, rel=0.02)
        assert r.second_crash is None and r.second_takeoff_tilt_deg is not None and r.second_takeoff_tilt_deg < 5.0
        assert r.power_over_optimum is not None and abs(r.power_over_optimum - 1.0) < 0.01, r.power_over_optimum
        assert r.second_morphed_after_s == 0.0  # morphed on the ground
        assert r.first_morphed_after_s is not None and r.first_morphed_after_s < 8.0  # in flight: in the climb


#: docs/results.md: the RMS 3-D hold error at 15 cm on +y, bench gains, from the smallest (seeds 0, 1, 2)
ORDER_15_CM_Y = {
    0: ("morphing", "fixed", "morphing-conventional"),
    1: ("morphing-conventional", "morphing", "fixed"),
    2: ("morphing-conventional", "fixed", "morphing"),
}


@pytest.mark.slow
def test_at_15_cm_on_y_the_three_vehicles_hold_alike_and_no_order_holds_seed_by_seed() -> None:
    means = dict.fromkeys(ORDER_15_CM_Y[0], 0.0)
    for seed, order in ORDER_15_CM_Y.items():
        err = {v: _fly(v, "+y", 0.15, seed, "bench")["hold"]["position_error_rms_3d_m"] for v in order}
        assert tuple(sorted(err, key=err.__getitem__)) == order, (seed, err)
        assert max(err.values()) / min(err.values()) < 1.10  # within 10 % of each other, seed by seed
        for v in order:
            means[v] += err[v] / len(ORDER_15_CM_Y)
    # in the mean over the seeds the paper's order, by less than 1 %
    assert means["morphing"] < means["morphing-conventional"] < means["fixed"] < 1.01 * means["morphing"]


def _rock(true_model: bool) -> tuple[float, float, float]:
    """Largest tilt (deg) and the rotor thrusts' range (N) from 20 to 40 s: 1 kg at 20 cm on the diagonal,
    arms at X, no noise; with ``true_model`` the controller is given the true mass properties."""
    payload = Payload(1.0, (0.2 * math.sqrt(0.5), 0.2 * math.sqrt(0.5)))
    vehicle = build_sim(
        sim_spec(controller="adaptive", payload_mass=1.0, payload_at=payload.pos_body_m, noise=False, links=())
    ).vehicle
    if true_model:
        for name, value in controller_params(SPEC, np.asarray(X_CONFIG_RAD), payload).items():
            vehicle.set_param(name, value)
    tilt, f_lo, f_hi = 0.0, math.inf, 0.0

    def script(t_s: float, v: SimVehicle) -> None:
        nonlocal tilt, f_lo, f_hi
        if t_s == 0.0:
            v.arm()
            v.takeoff(2.0)
        elif t_s >= 20.0:
            s = v.state
            tilt = max(tilt, tilt_deg(s.true_q_wxyz))
            f_lo, f_hi = min(f_lo, *s.rotor_thrust_n), max(f_hi, *s.rotor_thrust_n)

    assert run_lockstep(vehicle, 40.0, script=script).crashed is None
    return tilt, f_lo, f_hi


@pytest.mark.slow
def test_at_20_cm_on_the_diagonal_the_x_rocks_from_its_model_not_from_thrust() -> None:
    tilt, f_lo, f_hi = _rock(true_model=False)
    assert tilt > 8.0  # a limit cycle (docs/results.md: 15 deg without noise, 17-18 deg with it)
    assert f_lo > 0.5 and f_hi < 0.8 * SPEC.rotor.max_thrust_n  # no rotor near 0 or its 20 N
    tilt_true, _, _ = _rock(true_model=True)
    assert tilt_true < 0.5  # the same X with the true model in the controller holds still


@pytest.mark.slow
def test_there_the_dynamic_estimator_estimates_through_the_rocking_and_the_vehicle_morphs_still() -> None:
    rocking = _fly("morphing-at-x", "diagonal", 0.20, 0, "bench")  # the X, the companion estimating only
    assert rocking["outcome"] == "ok" and rocking["hold"]["tilt_max_deg"] > 10.0  # the hover gates' 5 deg
    assert rocking["companion"]["first_estimate_s"] is not None and rocking["companion"]["first_estimate_s"] < 5.0
    record = _fly("morphing", "diagonal", 0.20, 0, "bench")
    assert record["outcome"] == "ok" and record["companion"]["arm_moves"] >= 1
    hold = record["hold"]
    assert hold["tilt_max_deg"] < 3.0  # morphed, the model pushed: it holds still
    assert abs(hold["mass_error_rel"]) < 0.02
    # the optimum or its mirror twin (the same power, docs/model.md): the true optimum's power within 1 %
    optimum = optimal_morphology(SPEC, Payload(1.0, RunKey("morphing", "diagonal", 0.20, 0).payload_at_m))
    assert hold["mean_power_w"] == pytest.approx(float(optimum.figures.power_w), rel=0.01)


@pytest.mark.slow
def test_the_grasp_estimate_settles_after_the_grab_and_after_the_release(tmp_path: Path) -> None:
    grasp = HoverGrid().grasp
    record = fly_grasp(grasp)
    assert record["crashed"] is None
    assert record["settled_after_grab_s"] is not None and record["settled_after_grab_s"] < 15.0
    assert record["settled_after_release_s"] is not None and record["settled_after_release_s"] < 8.0
    t = np.asarray(record["series"]["t_s"])
    theta = np.asarray(record["series"]["theta_deg"])
    landing = record["release_s"] + grasp.after_s  # the drop, after_s of hover, then the landing
    before, carry, after = (
        theta[np.searchsorted(t, at)] for at in (record["grab_s"] - 1, record["release_s"] - 1, landing - 1)
    )
    assert np.max(np.abs(carry - before)) > 10.0  # the payload's optimum is another morphology
    assert np.max(np.abs(after - before)) < 1.0  # and back to the bare vehicle's after the release
    truth = np.asarray(record["series"]["true_mass_kg"])
    assert truth.max() == pytest.approx(SPEC.total_mass_kg + grasp.pickup_mass_kg)
