"""The fits of P against f: eq (3) through the origin, the free exponent, the offset model."""

from __future__ import annotations

import numpy as np
import pytest

from bench.errors import CalibrationError
from bench.trials.calibration.fit import fit_power_law

F = np.linspace(2.0, 20.0, 10)


def test_exact_data_gives_the_exact_law() -> None:
    fit = fit_power_law(F, 8.9 * F**1.5)
    assert fit.gamma_w_per_n1_5 == pytest.approx(8.9, rel=1e-12)
    assert fit.r2 == pytest.approx(1.0) and fit.rmse_w == pytest.approx(0.0, abs=1e-9)
    assert fit.exponent is not None and fit.exponent.b == pytest.approx(1.5, abs=1e-6)
    assert fit.offset.c_w == pytest.approx(0.0, abs=1e-8)
    assert fit.n_points == 10 and fit.n_excluded == 0


def test_gamma_standard_error_matches_an_independent_regression() -> None:
    rng = np.random.default_rng(1)
    p = 9.1 * F**1.5 + rng.normal(0, 3.0, F.size)
    fit = fit_power_law(F, p)
    x = (F**1.5)[:, None]
    coef, ss_res, *_ = np.linalg.lstsq(x, p, rcond=None)
    cov = ss_res[0] / (F.size - 1) * np.linalg.inv(x.T @ x)
    assert fit.gamma_w_per_n1_5 == pytest.approx(coef[0], rel=1e-12)
    assert fit.gamma_se == pytest.approx(np.sqrt(cov[0, 0]), rel=1e-9)
    from scipy import stats  # here: scipy.stats is a second of every worker's collection

    half = stats.t.ppf(0.975, F.size - 1) * fit.gamma_se
    assert fit.gamma_ci95 == pytest.approx((coef[0] - half, coef[0] + half))
    assert fit.residuals_w == pytest.approx(tuple(p - coef[0] * F**1.5))


def test_the_95_percent_interval_covers_the_truth_about_95_percent_of_the_time() -> None:
    rng = np.random.default_rng(7)
    hits = 0
    runs = 400
    for _ in range(runs):
        fit = fit_power_law(F, 8.9 * F**1.5 + rng.normal(0, 5.0, F.size))
        hits += fit.gamma_ci95[0] <= 8.9 <= fit.gamma_ci95[1]
    assert 0.91 <= hits / runs <= 0.985


def test_offset_model_absorbs_the_idle_draw_and_min_thrust_drops_points() -> None:
    f = np.concatenate([[0.2, 0.5, 1.0], F])
    p = 3.0 + 8.9 * f**1.5
    fit = fit_power_law(f, p, min_thrust_n=1.5)
    assert fit.n_points == 10 and fit.n_excluded == 3 and min(fit.thrust_n) >= 1.5
    assert fit.offset.c_w == pytest.approx(3.0, rel=1e-9)
    assert fit.offset.gamma_w_per_n1_5 == pytest.approx(8.9, rel=1e-12)
    assert fit.gamma_w_per_n1_5 > 8.9  # the through-origin fit is biased up by the idle draw
    assert fit.exponent is not None and fit.exponent.b < 1.5


def test_free_exponent_finds_another_law() -> None:
    fit = fit_power_law(F, 12.0 * F**1.4)
    assert fit.exponent is not None
    assert fit.exponent.a == pytest.approx(12.0, rel=1e-6) and fit.exponent.b == pytest.approx(1.4, rel=1e-6)
    assert fit.exponent.b_ci95[1] < 1.5 or fit.exponent.b_se == 0
    assert fit.exponent.r2 > fit.r2


def test_too_few_points_or_no_spread_is_a_calibration_error() -> None:
    with pytest.raises(CalibrationError, match="min_thrust_n") as err:
        fit_power_law([0.5, 1.0, 5.0, 6.0], [5, 10, 100, 130], min_thrust_n=4.0)
    assert err.value.field == "min_thrust_n"
    with pytest.raises(CalibrationError, match="same thrust"):
        fit_power_law([5.0, 5.0, 5.0], [100, 101, 99])
    with pytest.raises(CalibrationError, match="length"):
        fit_power_law([1, 2, 3], [1, 2])


def test_summary_has_the_json_fields() -> None:
    s = fit_power_law(F, 8.9 * F**1.5 + 1.0).summary()
    assert set(s) >= {"gamma", "gamma_ci95", "r2", "n_points", "exponent_fit", "offset_fit"}
    assert set(s["exponent_fit"]) >= {"a", "b"} and set(s["offset_fit"]) >= {"c", "gamma"}  # type: ignore[arg-type]
