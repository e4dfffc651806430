"""The hold summary against figures worked out by hand."""

from __future__ import annotations

import math

import pytest

from bench.trials.summary import HoldSamples, hold_summary
from bench.vehicles import load_vehicle

SPEC = load_vehicle()


def test_summary_of_a_known_hold():
    s = HoldSamples(true_mass_kg=3.0, true_cog_xy_m=(0.0, 0.05), est_mass_kg=2.97, est_cog_xy_m=(0.003, 0.054))
    s.add((0.1, 0.0, -2.0), (0.0, 0.0, -2.0), (8.0, 8.0, 6.0, 6.0), (0.0, 0.0, 0.0, 0.0))
    s.add((-0.1, 0.0, -2.2), (0.0, 0.0, -2.0), (6.0, 6.0, 8.0, 8.0), (0.0, 0.0, math.pi / 2, math.pi / 2))
    out = hold_summary(SPEC, s)
    assert out["position_error_rms_m"] == pytest.approx({"x": 0.1, "y": 0.0, "z": math.sqrt(0.02)})
    assert out["position_error_max_m"] == pytest.approx({"x": 0.1, "y": 0.0, "z": 0.2})
    assert out["thrust_spread"] == pytest.approx(1.0)  # each rotor averages 7 N
    gamma = SPEC.rotor.gamma_w_per_n1_5
    assert out["mean_power_w"] == pytest.approx(gamma * 2 * (8.0**1.5 + 6.0**1.5))  # eq (3), two rotors each
    usable_wh = 22.2 * 4.2 * 0.85  # 6S nominal 3.7 V per cell, 4200 mAh, 85 % usable
    assert out["flight_time_min"] == pytest.approx(60 * usable_wh / (out["mean_power_w"] + 12.0), rel=0.02)
    assert out["theta_deg"] == pytest.approx([0.0, 0.0, 45.0, 45.0])
    assert out["mass_error_rel"] == pytest.approx(-0.01)
    assert out["cog_error_m"] == pytest.approx(0.005)


def test_summary_without_samples_or_truth():
    with pytest.raises(ValueError, match="no samples"):
        hold_summary(SPEC, HoldSamples())
    s = HoldSamples()
    s.add((0, 0, -2), (0, 0, -2), (7, 7, 7, 7), (0.7, 0.7, 0.7, 0.7))
    out = hold_summary(SPEC, s)
    assert out["mass_error_rel"] is None and out["cog_error_m"] is None


def test_samples_since_a_time_keep_the_later_instants():
    s = HoldSamples()
    for k in range(4):
        thrust = (7.0 + k,) * 4 if k >= 1 else None  # a real vehicle: no thrusts at the first instant
        s.add((0, 0, -2), (0, 0, -2), thrust, (0.7,) * 4, t_s=float(k))
    later = s.since(2.0)
    assert later.t_s == [2.0, 3.0] and len(later.true_pos_ned_m) == 2
    assert later.rotor_thrust_n == [(9.0,) * 4, (10.0,) * 4]
    assert HoldSamples().since(1.0).t_s == []
