"""Every method's answer goes through one feasibility test (issue 16, item 2).

A morphology whose hover thrusts leave [0, 20 N] cannot fly the payload: no method may print it
as a result, and the X-configuration column flags it instead of showing its numbers.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from bench.cli import app
from bench.errors import InfeasiblePayload, InfeasibleResult
from bench.model.metrics import evaluate
from bench.model.morphology import METHODS, evaluate_morphology, optimal_morphology
from bench.model.morphology.result import thrust_violation
from bench.model.vehicle import Payload
from bench.vehicles import load_vehicle

SPEC = load_vehicle()
MAX_N = 20.0  # paper.toml: the F90's static thrust
runner = CliRunner()


def test_thrust_violation_names_the_rotors_and_tolerates_rounding() -> None:
    low = thrust_violation([15.281, -0.566, -0.566, 15.281], MAX_N)
    assert low is not None and low.rotors == (2, 3) and low.brief() == "rotors 2, 3 < 0 N"
    assert "would need -0.566, -0.566 N" in str(low)
    high = thrust_violation([21.0, 1.0, 1.0, 1.0], MAX_N)
    assert high is not None and high.brief() == "rotor 1 > 20 N"
    assert thrust_violation([math.nan, 5, 5, 5], MAX_N) is not None
    assert thrust_violation([-1e-12, 20.0 + 1e-12, 5, 5], MAX_N) is None  # the solvers' constraint tolerance
    assert thrust_violation([-1e-6, 5, 5, 5], MAX_N) is not None


@pytest.mark.parametrize("method", METHODS)
def test_every_method_refuses_a_payload_no_morphology_carries(method: str) -> None:
    with pytest.raises(InfeasiblePayload, match="at every morphology"):
        optimal_morphology(SPEC, Payload(1.0, (0.7, 0.0)), method=method)


def test_the_papers_answer_that_cannot_fly_is_refused_though_another_can() -> None:
    payload = Payload(5.0, (0.0626, 0.0626))
    with pytest.raises(InfeasibleResult, match=r"paper method.*rotor 1 would need 20\.\d+ N"):
        optimal_morphology(SPEC, payload, method="paper")
    best = optimal_morphology(SPEC, payload)  # the exact solver finds one that flies
    f = evaluate(SPEC, best.theta_rad, payload).thrust_n
    assert np.all(f >= -1e-9) and np.all(f <= MAX_N + 1e-9)


def test_given_angles_that_cannot_fly_are_refused() -> None:
    with pytest.raises(InfeasiblePayload, match="rotors 2, 3 would need"):
        evaluate_morphology(SPEC, np.radians([45.0] * 4), Payload(1.0, (0.5, 0.0)))


def test_the_x_column_says_it_cannot_hover_instead_of_showing_numbers() -> None:
    args = ["morphology", "--payload-mass", "1", "--payload-at", "0.3", "0.3"]
    shown = runner.invoke(app, args, env={"COLUMNS": "200"})
    assert shown.exit_code == 0, shown.output
    assert "cannot hover: rotor 3 < 0 N" in shown.output and "-2.151" not in shown.output
    doc = json.loads(runner.invoke(app, [*args, "--json"]).output)
    x = doc["x_config"]
    assert x["feasible"] is False and "rotor 3 would need -2.15 N" in x["infeasible"]
    assert x["power_w"] is None and x["flight_time_min"] is None and x["efficiency"] is None
    assert min(doc["thrust_n"]) >= 0.0  # the answer itself flies


def test_demo_refuses_a_grid_it_cannot_carry_and_shows_one_it_can() -> None:
    refused = runner.invoke(app, ["paper-grid", "--payload-mass", "3"])
    assert refused.exit_code == 1 and isinstance(refused.exception, InfeasiblePayload)  # main(): status 2
    assert "1 of 15 cases" in str(refused.exception) and "(diag 20 cm)" in str(refused.exception)
    assert refused.output == ""
    shown = runner.invoke(app, ["paper-grid", "--payload-mass", "1"], env={"COLUMNS": "200"})
    assert shown.exit_code == 0 and "X cannot hover" not in shown.output
