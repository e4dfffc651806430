"""What docs/results.md reports of the grid, pinned on the grid's own runs (the paper's flight settings).

* The paper's control claim, where it holds here: with 1 kg at 20 cm on +y the adaptive controller
  (morphing, the companion in the loop) holds position more tightly than the conventional one
  (``morphing-at-x``: the morphing frame held at X) on every seed; at 20 cm on +x only in the mean over the seeds.
* Where the simulation departs from the paper: at 20 cm on the diagonal the X configuration does
  not crash but rocks in a limit cycle; no rotor saturates; with the true mass model in the
  controller the same X holds still; and the companion, whose hover gates reject the rocking,
  never estimates, so the morphing vehicle stays at X.
* The grasp: the estimate settles on the new mass after the grab and after the release.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from bench.companion.decision import controller_params
from bench.model.geometry import X_CONFIG_RAD
from bench.model.vehicle import Payload
from bench.sim.build import build_sim, sim_spec
from bench.sim.lockstep import run_lockstep
from bench.sim.vehicle.vehicle import SimVehicle
from bench.trials.sweep.flights import fly_grasp, fly_hover, tilt_deg
from bench.trials.sweep.grid import HoverGrid, RunKey, parse_grid
from bench.trials.sweep.runner import run_sweep
from bench.trials.sweep.table import read_csv
from bench.vehicles import load_vehicle

SPEC = load_vehicle()
SEEDS = (0, 1, 2)


@pytest.fixture(scope="module")
def at_20_cm(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str, int], float]:
    """3-D RMS hold error (m) of the two controllers at 20 cm on +x and +y, seeds 0-2: (variant, direction, seed)."""
    grid = parse_grid(
        {
            "payload": {"distances_m": [0.20], "directions": ["+x", "+y"]},
            "runs": {
                "variants": ["morphing-at-x", "morphing"],
                "solvers": ["exact"],
                "gains": ["bench"],
                "seeds": list(SEEDS),
            },
            "grasp": {"enabled": False},
        }
    )
    assert grid.hover == HoverGrid().hover  # the paper grid's flights, so the doc's numbers are these
    out = tmp_path_factory.mktemp("claim")
    run_sweep(grid, out, workers=2, progress=lambda _line: None, figures=False)
    rows = read_csv(out / "results.csv")
    assert all(r["outcome"] == "ok" for r in rows)
    return {(r["variant"], r["direction"], r["seed"]): r["pos_err_rms_3d_m"] for r in rows}


@pytest.mark.slow
def test_the_adaptive_controller_holds_tighter_than_the_conventional_with_the_payload_on_y(at_20_cm) -> None:
    adaptive = [at_20_cm[("morphing", "+y", s)] for s in SEEDS]
    conventional = [at_20_cm[("morphing-at-x", "+y", s)] for s in SEEDS]
    assert all(a < c for a, c in zip(adaptive, conventional, strict=True)), (adaptive, conventional)
    margin = 1 - np.mean(adaptive) / np.mean(conventional)
    assert 0.02 < margin < 0.10  # docs/results.md: 5.7 %
    # the adaptive hold hardly feels where the payload is: on +x it is the same within 2 % on each seed
    assert adaptive == pytest.approx([at_20_cm[("morphing", "+x", s)] for s in SEEDS], rel=0.02)


@pytest.mark.slow
def test_with_the_payload_on_x_it_holds_in_the_mean_but_not_on_every_seed(at_20_cm) -> None:
    adaptive = [at_20_cm[("morphing", "+x", s)] for s in SEEDS]
    conventional = [at_20_cm[("morphing-at-x", "+x", s)] for s in SEEDS]
    assert np.mean(adaptive) < np.mean(conventional)
    assert 0.01 < 1 - np.mean(adaptive) / np.mean(conventional) < 0.08  # docs/results.md: 3.9 %
    # seed 0: the conventional controller is the tighter one, by less than a millimetre
    assert 0 < adaptive[0] - conventional[0] < 0.001
    assert all(a < c for a, c in zip(adaptive[1:], conventional[1:], strict=True))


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
def test_there_the_companion_never_estimates_and_the_morphing_vehicle_stays_at_x() -> None:
    record = fly_hover(RunKey("morphing", "diagonal", 0.20, 0), HoverGrid().hover)
    assert record["outcome"] == "ok"
    hold = record["hold"]
    assert hold["tilt_max_deg"] > 10.0  # the companion's gate is 5 deg
    assert record["companion"]["first_estimate_s"] is None and record["companion"]["arm_moves"] == 0
    assert hold["theta_deg"] == pytest.approx([45.0] * 4)
    assert hold["mass_error_rel"] is None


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
