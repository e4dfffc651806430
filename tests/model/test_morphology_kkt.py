"""The warm path's KKT Newton (bench.model.morphology.kkt) on small problems with known answers:
it must find the KKT point of the guessed active set, and certify only strict local minima."""

from __future__ import annotations

import math

import pytest

from bench.model.morphology.kkt import ActiveSet, solve_active_set


def _kink(x):
    """Two bowls centred at x = +-1: max is smallest at (0, 0.25), where both equal 1."""
    a, b = x
    return ((a - 1.0) ** 2 + (b - 0.25) ** 2, (a + 1.0) ** 2 + (b - 0.25) ** 2), [10.0 - a]


def test_a_kink_of_two_pieces_is_found_and_certified():
    point = solve_active_set(_kink, [0.3, -0.1], ActiveSet(pieces=(0, 1), rows=()))
    assert point is not None
    assert point.x == pytest.approx([0.0, 0.25], abs=1e-9)
    assert point.objective == pytest.approx(1.0, rel=1e-9)


def test_one_piece_alone_is_not_certified_at_a_kink():
    # minimising piece 0 alone goes to (1, 0.25), where piece 1 is far above it
    assert solve_active_set(_kink, [0.3, -0.1], ActiveSet(pieces=(0,), rows=())) is None


def test_a_saddle_is_not_certified():
    def saddle(x):
        return (x[0] ** 2 - x[1] ** 2 + 5.0,), [1.0]

    assert solve_active_set(saddle, [0.05, 0.04], ActiveSet(pieces=(0,), rows=())) is None


def test_a_smooth_minimum_is_certified():
    def bowl(x):
        return ((x[0] - 0.3) ** 2 + 2.0 * (x[1] + 0.1) ** 2 + 1.0,), [1.0 - x[0]]

    point = solve_active_set(bowl, [0.25, 0.0], ActiveSet(pieces=(0,), rows=()))
    assert point is not None and point.x == pytest.approx([0.3, -0.1], abs=1e-9)


def _line(x):
    """minimise x0 + x1 (+ 10) subject to x0 >= 1, x1 >= 2, x0 <= 3."""
    return (x[0] + x[1] + 10.0,), [x[0] - 1.0, x[1] - 2.0, 3.0 - x[0]]


def test_a_vertex_with_positive_multipliers_is_certified():
    point = solve_active_set(_line, [1.05, 2.02], ActiveSet(pieces=(0,), rows=(0, 1)))
    assert point is not None and point.x == pytest.approx([1.0, 2.0], abs=1e-9)


def test_a_vertex_the_objective_pulls_away_from_is_not_certified():
    # x0 <= 3 active: the objective decreases away from it (negative multiplier)
    assert solve_active_set(_line, [2.9, 2.02], ActiveSet(pieces=(0,), rows=(2, 1))) is None


def test_a_point_violating_an_unguessed_constraint_is_not_certified():
    def bowl(x):
        return ((x[0] - 0.3) ** 2 + x[1] ** 2 + 1.0,), [x[0] - 0.5]  # the minimum is infeasible

    assert solve_active_set(bowl, [0.6, 0.0], ActiveSet(pieces=(0,), rows=())) is None
    point = solve_active_set(bowl, [0.6, 0.0], ActiveSet(pieces=(0,), rows=(0,)))
    assert point is not None and point.x == pytest.approx([0.5, 0.0], abs=1e-9)


@pytest.mark.parametrize("sign, certified", [(-1.0, True), (1.0, False)])
def test_a_fixed_variable_needs_the_right_multiplier_sign(sign, certified):
    # minimise (x0 - 2)^2 + x1^2 with x0 held at 1: fine as an upper stop (x0 <= 1), not as a
    # lower stop (x0 >= 1: the objective wants x0 larger, so the stop would not hold it)
    def fn(x):
        return ((x[0] - 2.0) ** 2 + x[1] ** 2,), [1.0]

    point = solve_active_set(fn, [1.0, 0.2], ActiveSet(pieces=(0,), rows=(), fixed=(0,), fixed_sign=(sign,)))
    assert (point is not None) is certified
    if certified:
        assert point.x == pytest.approx([1.0, 0.0], abs=1e-9)
        assert math.isclose(point.objective, 1.0, rel_tol=1e-9)


def test_undefined_points_and_far_moves_give_none():
    def undefined(x):
        return None if x[0] > 0.5 else (((x[0] - 1.0) ** 2 + x[1] ** 2 + 1.0,), [1.0])

    assert solve_active_set(undefined, [0.4, 0.0], ActiveSet(pieces=(0,), rows=())) is None

    def far(x):
        return ((x[0] - 5.0) ** 2 + x[1] ** 2 + 1.0,), [1.0]

    assert solve_active_set(far, [0.0, 0.0], ActiveSet(pieces=(0,), rows=())) is None  # beyond far_rad
