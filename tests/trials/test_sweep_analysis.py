"""The model's expectation for the grid (docs/results.md): X against the optimum, and 1 + 3/4 (r_c/R)^2."""

from __future__ import annotations

import math

import pytest

from bench.model.vehicle import Payload
from bench.trials.sweep.analysis import expected, formula_flight_time_ratio
from bench.vehicles import load_vehicle

SPEC = load_vehicle()
GAMMA = SPEC.rotor.gamma_w_per_n1_5
#: rotor 1 at X sits at (h, h): h = d/2 + l cos 45 deg (eq 1)
H = SPEC.body.width_m / 2 + SPEC.arm.length_m * math.cos(math.radians(45))


def _on(direction: str, s_m: float) -> Payload:
    u = {"+x": (1.0, 0.0), "+y": (0.0, 1.0), "diagonal": (math.sqrt(0.5), math.sqrt(0.5))}[direction]
    return Payload(1.0, (s_m * u[0], s_m * u[1]))


def test_the_x_thrusts_and_power_are_the_statics_written_out() -> None:
    """1 kg at 15 cm on +x: rotors 1 and 4 at x = +h, 2 and 3 at x = -h; moments about y and the weight."""
    e = expected(SPEC, _on("+x", 0.15))
    m = SPEC.total_mass_kg + 1.0
    w = m * SPEC.gravity_m_s2
    r_c = 0.15 / m  # the arms' masses are symmetric at X: only the payload moves the CoG
    front, back = w / 4 * (1 + r_c / H), w / 4 * (1 - r_c / H)
    assert e.cog_offset_m == pytest.approx(r_c, rel=1e-9)
    assert e.rotor_radius_m == pytest.approx(math.sqrt(2) * H)
    assert e.thrust_x_n == pytest.approx((front, back, back, front), rel=1e-9)
    assert e.power_x_w == pytest.approx(GAMMA * 2 * (front**1.5 + back**1.5), rel=1e-9)
    assert e.power_equal_w == pytest.approx(GAMMA * 4 * (w / 4) ** 1.5, rel=1e-12)


def test_the_formula_gives_four_and_seven_percent_at_15_and_20_cm() -> None:
    """The issue's figures for 1 kg on this vehicle: about +4 % at 15 cm and +7 % at 20 cm."""
    assert expected(SPEC, _on("+y", 0.15)).formula_power_ratio == pytest.approx(1.0391, abs=1e-4)
    assert expected(SPEC, _on("+y", 0.20)).formula_power_ratio == pytest.approx(1.0696, abs=1e-4)


@pytest.mark.parametrize(("direction", "s_m"), [("+x", 0.05), ("+x", 0.10), ("+y", 0.15), ("diagonal", 0.10)])
def test_where_equal_thrusts_are_reachable_the_model_is_the_formula(direction: str, s_m: float) -> None:
    e = expected(SPEC, _on(direction, s_m))
    assert e.equal_thrust_reachable
    assert e.power_opt_w == pytest.approx(e.power_equal_w, rel=1e-6)  # the optimum: four equal thrusts
    assert e.power_ratio == pytest.approx(e.formula_power_ratio, rel=5e-4)  # its fourth-order term
    assert e.flight_time_ratio == pytest.approx(formula_flight_time_ratio(SPEC, e), rel=5e-4)
    assert e.flight_time_ratio < e.power_ratio  # the avionics' 12 W dilute the gain


@pytest.mark.parametrize(("direction", "s_m"), [("+x", 0.20), ("diagonal", 0.15), ("diagonal", 0.20)])
def test_where_they_are_not_the_optimum_keeps_a_spread_and_gains_less(direction: str, s_m: float) -> None:
    e = expected(SPEC, _on(direction, s_m))
    assert not e.equal_thrust_reachable
    assert e.power_opt_w > e.power_equal_w * (1 + 1e-4)
    assert 1.0 < e.power_ratio < e.formula_power_ratio
