"""Dominance, crowding distance, ε-dominance, the ε-archive and the leaders on hand-made fronts."""

import numpy as np
import pytest

from omopso_rl.algorithms.omopso.archive_updates import (
    auto_epsilon,
    box_epsilon_dominates,
    epsilon_boxes,
    epsilon_dominates,
    resolve_epsilon,
    update_epsilon_archive,
    update_leaders,
)
from omopso_rl.core.dominance import (
    crowding_distance,
    dominates,
    non_dominated_mask,
    sanitize_objectives,
    truncate_by_crowding,
)


def test_dominates_needs_one_strict_improvement():
    assert dominates([1, 2], [1, 3])
    assert not dominates([1, 3], [1, 2])
    assert not dominates([1, 2], [1, 2])
    assert not dominates([0, 3], [1, 2])
    np.testing.assert_array_equal(dominates([[0, 0], [2, 2]], [1, 1]), [True, False])


def test_non_dominated_mask():
    F = np.array([[0, 4], [1, 2], [2, 2], [4, 0], [3, 3]])
    np.testing.assert_array_equal(non_dominated_mask(F), [True, True, False, True, False])


def test_crowding_distance_hand_computed():
    # obj 1: 0,1,2,4 (range 4); obj 2: 4,2,1,0 (range 4)
    F = np.array([[0.0, 4.0], [1.0, 2.0], [2.0, 1.0], [4.0, 0.0]])
    # row 1: (2-0)/4 + (4-1)/4 = 1.25; row 2: (4-1)/4 + (2-0)/4 = 1.25
    np.testing.assert_allclose(crowding_distance(F), [np.inf, 1.25, 1.25, np.inf])
    # the distance belongs to the row, whatever the input order
    order = [2, 0, 3, 1]
    np.testing.assert_allclose(crowding_distance(F[order]), crowding_distance(F)[order])


def test_crowding_distance_uneven_gaps_and_constant_objective():
    # obj 1: 0, 1, 3 -> middle (3 - 0) / 3 = 1; obj 2 constant: adds nothing, no infinities
    F = np.array([[0.0, 5.0], [1.0, 5.0], [3.0, 5.0]])
    np.testing.assert_allclose(crowding_distance(F), [np.inf, 1.0, np.inf])
    F = np.array([[0.0, 1.0, 0.0], [0.5, 0.5, 0.25], [0.6, 0.4, 0.5], [1.0, 0.0, 1.0]])
    # row 1: 0.6 + 0.6 + 0.5; row 2: 0.5 + 0.5 + 0.75
    np.testing.assert_allclose(crowding_distance(F), [np.inf, 1.7, 1.75, np.inf])


def test_crowding_distance_small_sets_are_infinite():
    assert crowding_distance(np.zeros((0, 2))).shape == (0,)
    np.testing.assert_array_equal(crowding_distance([[1.0, 2.0], [2.0, 1.0]]), [np.inf, np.inf])


def test_truncate_removes_most_crowded_and_recomputes():
    F = np.array([[0.0, 4.0], [1.0, 3.0], [1.1, 2.9], [2.0, 2.0], [4.0, 0.0]])
    # distances: row 1 0.55, row 2 0.5, row 3 1.45 -> row 2 goes first
    np.testing.assert_array_equal(truncate_by_crowding(F, 4), [0, 1, 3, 4])
    # then row 1: (2-0)/4 * 2 = 1.0 against row 3: (4-1)/4 * 2 = 1.5
    np.testing.assert_array_equal(truncate_by_crowding(F, 3), [0, 3, 4])
    np.testing.assert_array_equal(truncate_by_crowding(F, np.inf), np.arange(5))


def test_additive_epsilon_dominance():
    assert epsilon_dominates([1.0, 1.0], [0.995, 2.0], 0.01)
    assert not epsilon_dominates([1.0, 1.0], [0.995, 2.0], 0.001)
    # one ε per objective
    assert epsilon_dominates([1.0, 1.0], [0.9, 0.999], [0.1, 0.001])
    assert not epsilon_dominates([1.0, 1.0], [0.9, 0.998], [0.1, 0.001])
    # a point ε-dominates itself
    assert epsilon_dominates([0.3, 0.7], [0.3, 0.7], 0.0)


def test_box_epsilon_dominance():
    np.testing.assert_array_equal(epsilon_boxes([0.12, 0.35], 0.1), [1.0, 3.0])
    # box (1, 3) dominates box (2, 3)
    assert box_epsilon_dominates([0.12, 0.35], [0.25, 0.38], 0.1)
    assert not box_epsilon_dominates([0.25, 0.38], [0.12, 0.35], 0.1)
    # same box (1, 3): nearer to the corner (0.1, 0.3) wins
    assert box_epsilon_dominates([0.11, 0.31], [0.15, 0.35], 0.1)
    assert not box_epsilon_dominates([0.15, 0.35], [0.11, 0.31], 0.1)
    # incomparable boxes
    assert not box_epsilon_dominates([0.05, 0.95], [0.95, 0.05], 0.1)
    assert not box_epsilon_dominates([0.95, 0.05], [0.05, 0.95], 0.1)
    # ε = 0 in an objective compares that objective exactly
    assert box_epsilon_dominates([0.12, 0.30], [0.18, 0.31], [0.1, 0.0])


def test_sanitize_makes_failed_rows_worst_everywhere():
    F = sanitize_objectives([[1.0, np.nan], [0.5, 0.5], [-np.inf, 2.0]])
    np.testing.assert_array_equal(F[0], [np.inf, np.inf])
    np.testing.assert_array_equal(F[1], [0.5, 0.5])
    np.testing.assert_array_equal(F[2], [np.inf, np.inf])


def test_auto_epsilon_is_a_fraction_of_each_range():
    F = np.array([[0.0, -300.0], [1.0, -100.0], [np.nan, 5.0]])
    np.testing.assert_allclose(auto_epsilon(F, 0.01), [0.01, 2.0])
    np.testing.assert_allclose(resolve_epsilon("auto", 0.01, F), [0.01, 2.0])
    np.testing.assert_allclose(resolve_epsilon(0.5, 0.01, F), [0.5, 0.5])


def _offer(archive_F, candidate_F, epsilon, capacity=np.inf, rule="box", candidate_X=None):
    archive_F = np.asarray(archive_F, float).reshape(-1, 2)
    candidate_F = np.asarray(candidate_F, float).reshape(-1, 2)
    archive_X = np.arange(len(archive_F), dtype=float)[:, None]
    if candidate_X is None:
        candidate_X = len(archive_F) + np.arange(len(candidate_F), dtype=float)[:, None]
    return update_epsilon_archive(
        archive_F, archive_X, candidate_F, candidate_X, epsilon, capacity, rule
    )


def test_epsilon_archive_rejects_epsilon_dominated_and_replaces_beaten():
    # member in box (1, 3); a candidate in box (2, 3) is rejected
    np.testing.assert_array_equal(_offer([[0.12, 0.35]], [[0.25, 0.38]], 0.1), [0])
    # a candidate in an incomparable box joins
    np.testing.assert_array_equal(_offer([[0.12, 0.35]], [[0.05, 0.9]], 0.1), [0, 1])
    # a candidate in a dominating box replaces the member
    np.testing.assert_array_equal(_offer([[0.12, 0.35]], [[0.02, 0.25]], 0.1), [1])
    # the same box: nearer the corner replaces, farther (or equally near) is rejected
    np.testing.assert_array_equal(_offer([[0.15, 0.35]], [[0.11, 0.31]], 0.1), [1])
    np.testing.assert_array_equal(_offer([[0.11, 0.31]], [[0.15, 0.35]], 0.1), [0])
    np.testing.assert_array_equal(_offer([[0.11, 0.31]], [[0.11, 0.31]], 0.1), [0])


def test_epsilon_archive_additive_rule():
    # (0.499, 0.499) dominates the member but improves by less than ε: rejected
    np.testing.assert_array_equal(
        _offer([[0.5, 0.5]], [[0.499, 0.499]], 0.01, rule="additive"), [0]
    )
    # better by more than ε in one objective: joins; the member is not dominated, so it stays
    np.testing.assert_array_equal(
        _offer([[0.5, 0.5]], [[0.48, 0.6]], 0.01, rule="additive"), [0, 1]
    )
    # a candidate dominating the member by more than ε replaces it
    np.testing.assert_array_equal(_offer([[0.5, 0.5]], [[0.4, 0.4]], 0.01, rule="additive"), [1])


def test_epsilon_archive_ignores_identical_weights_and_failed_rows():
    # same weight vector as the member (a noisy re-evaluation): ignored even though it is better
    kept = _offer([[0.5, 0.5]], [[0.1, 0.1]], 0.01, candidate_X=np.array([[0.0]]))
    np.testing.assert_array_equal(kept, [0])
    kept = _offer([], [[np.nan, 0.0], [0.5, np.inf], [0.5, 0.5]], 0.01)
    np.testing.assert_array_equal(kept, [2])


def test_epsilon_archive_capacity_by_crowding():
    line = np.array([[0.0, 4.0], [1.0, 3.0], [1.1, 2.9], [2.0, 2.0], [4.0, 0.0]])
    np.testing.assert_array_equal(_offer([], line, 0.001, capacity=3), [0, 3, 4])


def test_epsilon_archive_members_never_beat_each_other():
    rng = np.random.default_rng(5)
    archive_F, archive_X = np.zeros((0, 2)), np.zeros((0, 3))
    for _ in range(10):
        X = rng.random((30, 3))
        F = np.column_stack([X[:, 0], 1 - np.sqrt(X[:, 0]) + X[:, 1:].sum(axis=1)])
        kept = update_epsilon_archive(archive_F, archive_X, F, X, 0.05)
        archive_F = np.concatenate([archive_F, F])[kept]
        archive_X = np.concatenate([archive_X, X])[kept]
    assert len(archive_F) > 3
    beats = box_epsilon_dominates(archive_F[:, None, :], archive_F[None, :, :], 0.05)
    assert not beats.any()
    assert non_dominated_mask(archive_F).all()
    # at most one member per ε-box
    assert len(np.unique(epsilon_boxes(archive_F, 0.05), axis=0)) == len(archive_F)


def test_update_leaders_keeps_distinct_non_dominated_cut_by_crowding():
    F = np.array(
        [[0.0, 4.0], [1.0, 3.0], [1.0, 3.0], [1.1, 2.9], [2.0, 2.0], [4.0, 0.0], [3.0, 3.0]]
    )
    leaders, non_dominated_rows = update_leaders(F, capacity=4)
    np.testing.assert_array_equal(non_dominated_rows, [0, 1, 3, 4, 5])
    np.testing.assert_array_equal(leaders, [0, 1, 4, 5])


def test_update_leaders_with_failed_evaluations():
    F = np.array([[np.nan, 0.0], [1.0, 1.0], [2.0, 0.5]])
    leaders, _ = update_leaders(F, capacity=10)
    np.testing.assert_array_equal(leaders, [1, 2])
    # nothing but failures: one leader remains so that the swarm can still move
    leaders, _ = update_leaders(np.full((3, 2), np.nan), capacity=10)
    assert len(leaders) == 1


def test_unknown_rule_is_refused():
    with pytest.raises(ValueError, match="rule"):
        _offer([], [[0.0, 1.0]], 0.1, rule="multiplicative")
