"""The swarm operators against their definitions: bounds, rates, distributions, rules."""

import numpy as np
import pytest

from omopso_rl.algorithms.omopso.operators import (
    binary_tournament,
    confine_to_bounds,
    inertia_schedule,
    mutation_thirds,
    non_uniform_mutation,
    polynomial_mutation,
    uniform_mutation,
    update_personal_best,
    update_velocity,
)

XL, XU = np.array([-1.0, 0.0, 2.0]), np.array([1.0, 10.0, 2.5])


def _swarm(n, rng):
    return XL + rng.random((n, 3)) * (XU - XL)


def test_polynomial_mutation_stays_within_bounds():
    rng = np.random.default_rng(0)
    X = np.vstack([np.tile(XL, (100, 1)), np.tile(XU, (100, 1)), _swarm(800, rng)])
    for eta in (0.0, 1.0, 15.0):
        Y = polynomial_mutation(X, XL, XU, 1.0, eta, rng)
        assert np.all(Y >= XL) and np.all(Y <= XU)
        # a variable on a bound stays there when the step points outwards (half the time)
        assert np.mean(Y != X) > 0.85


def test_polynomial_mutation_rate_is_the_probability():
    rng = np.random.default_rng(1)
    X = np.full((4000, 50), 0.5)
    Y = polynomial_mutation(X, 0.0, 1.0, 0.1, 15.0, rng)
    assert np.mean(Y != X) == pytest.approx(0.1, abs=0.005)


def test_polynomial_mutation_step_distribution():
    # away from the bounds, |step| / range has P(|step| <= s) = 1 - (1 - s) ** (eta + 1),
    # so its median is 1 - 0.5 ** (1 / (eta + 1)); steps are symmetric around zero
    rng = np.random.default_rng(2)
    X = np.full((20000, 5), 0.5)
    for eta in (15.0, 40.0):
        step = polynomial_mutation(X, 0.0, 1.0, 1.0, eta, rng) - X
        assert np.median(np.abs(step)) == pytest.approx(1 - 0.5 ** (1 / (eta + 1)), rel=0.03)
        assert abs(np.mean(step)) < 0.002
        assert np.mean(step > 0) == pytest.approx(0.5, abs=0.01)


def test_uniform_mutation_bounds_rate_and_spread():
    rng = np.random.default_rng(3)
    X = np.full((5000, 20), 2.0)
    Y = uniform_mutation(X, 0.0, 4.0, 0.05, 0.5, rng)
    changed = Y != X
    assert np.mean(changed) == pytest.approx(0.05, abs=0.005)
    step = (Y - X)[changed]
    # U(-perturbation / 2, perturbation / 2) times the range: within ±1, mean |step| 0.5
    assert np.all(np.abs(step) <= 1.0)
    assert np.mean(np.abs(step)) == pytest.approx(0.5, rel=0.05)
    Y = uniform_mutation(np.tile(XU, (500, 1)), XL, XU, 1.0, 2.0, rng)
    assert np.all(Y >= XL) and np.all(Y <= XU)


def test_non_uniform_mutation_shrinks_over_the_run():
    rng = np.random.default_rng(4)
    X = np.full((20000, 2), 0.5)
    # t = 0: the fraction of the distance to the bound is U(0, 1), so mean |step| = 0.5 * 0.5
    step = non_uniform_mutation(X, 0.0, 1.0, 1.0, 0.5, 0, 100, rng) - X
    assert np.mean(np.abs(step)) == pytest.approx(0.25, rel=0.03)
    # t/T = 0.75, b = 0.5: fraction 1 - u ** 0.5, mean 1/3, so mean |step| = 1/6
    step = non_uniform_mutation(X, 0.0, 1.0, 1.0, 0.5, 75, 100, rng) - X
    assert np.mean(np.abs(step)) == pytest.approx(1 / 6, rel=0.03)
    assert np.mean(step > 0) == pytest.approx(0.5, abs=0.02)
    # the last iteration leaves every variable where it was
    np.testing.assert_array_equal(non_uniform_mutation(X, 0.0, 1.0, 1.0, 0.5, 100, 100, rng), X)
    Y = non_uniform_mutation(_swarm(1000, rng), XL, XU, 1.0, 0.5, 0, 10, rng)
    assert np.all(Y >= XL) and np.all(Y <= XU)


def test_inertia_schedule_falls_linearly():
    assert inertia_schedule(1, 100) == pytest.approx(0.5)
    assert inertia_schedule(100, 100) == pytest.approx(0.1)
    assert inertia_schedule(2, 3) == pytest.approx(0.3)
    assert inertia_schedule(3, 5, start=1.0, end=0.0) == pytest.approx(0.5)
    assert inertia_schedule(500, 100) == pytest.approx(0.1)
    assert inertia_schedule(1, 1) == pytest.approx(0.5)
    weights = [inertia_schedule(g, 50) for g in range(1, 51)]
    assert np.all(np.diff(weights) < 0)


def test_velocity_update_terms():
    rng = np.random.default_rng(5)
    X, V = rng.random((6, 4)), rng.random((6, 4))
    # pBest = leader = x: only inertia remains
    np.testing.assert_allclose(update_velocity(V, X, X, X, 0.4, 1.5, 1.5, rng), 0.4 * V)
    # per-particle inertia
    w = np.linspace(0.1, 0.5, 6)
    np.testing.assert_allclose(update_velocity(V, X, X, X, w, 1.5, 1.5, rng), w[:, None] * V)
    # cognitive term alone: c1 * r1 * (pBest - x) with r1 in [0, 1], one r1 per particle
    delta = np.ones((6, 4))
    cognitive = update_velocity(np.zeros_like(V), X, X + delta, X, 0.0, 1.5, 1.5, rng)
    assert np.all((cognitive >= 0) & (cognitive <= 1.5))
    assert np.allclose(cognitive, cognitive[:, :1])
    # social term alone, one r2 per particle and variable
    social = update_velocity(np.zeros_like(V), X, X, X - delta, 0.0, 1.5, 2.0, rng, True)
    assert np.all((social <= 0) & (social >= -2.0))
    assert not np.allclose(social, social[:, :1])


def test_confine_to_bounds_reverses_or_zeroes_the_crossing_component():
    X = np.array([[-1.5, 5.0, 2.7]])
    V = np.array([[-0.8, 1.0, 0.4]])
    Y, W = confine_to_bounds(X, V, XL, XU, "reverse")
    np.testing.assert_allclose(Y, [[-1.0, 5.0, 2.5]])
    np.testing.assert_allclose(W, [[0.8, 1.0, -0.4]])
    Y, W = confine_to_bounds(X, V, XL, XU, "zero")
    np.testing.assert_allclose(Y, [[-1.0, 5.0, 2.5]])
    np.testing.assert_allclose(W, [[0.0, 1.0, 0.0]])
    with pytest.raises(ValueError):
        confine_to_bounds(X, V, XL, XU, "wrap")


def test_personal_best_rule():
    F_best = np.array([[1.0, 1.0], [1.0, 1.0], [1.0, 1.0], [1.0, 1.0]])
    F_new = np.array([[0.5, 0.5], [2.0, 2.0], [0.5, 2.0], [1.0, 1.0]])
    # new dominates: replace; pBest dominates: keep; neither dominates (or equal): replace
    np.testing.assert_array_equal(update_personal_best(F_new, F_best), [True, False, True, True])


def test_binary_tournament_prefers_larger_crowding():
    rng = np.random.default_rng(6)
    winners = binary_tournament(np.array([0.1, 0.2, np.inf]), 30000, rng)
    counts = np.bincount(winners, minlength=3) / len(winners)
    # two distinct rows of three: the least crowded wins whenever drawn (2/3), the most
    # crowded never
    assert counts[0] == 0
    assert counts[2] == pytest.approx(2 / 3, abs=0.01)
    assert counts[1] == pytest.approx(1 / 3, abs=0.01)
    np.testing.assert_array_equal(binary_tournament(np.array([np.inf]), 5, rng), np.zeros(5))
    assert set(binary_tournament(np.array([1.0, 1.0]), 200, rng)) == {0, 1}


def test_mutation_thirds():
    non_uniform, uniform = mutation_thirds(7)
    np.testing.assert_array_equal(np.flatnonzero(non_uniform), [0, 3, 6])
    np.testing.assert_array_equal(np.flatnonzero(uniform), [1, 4])
