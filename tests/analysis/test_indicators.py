"""HV, IGD+ and GD+ against hand-computed values and against pymoo's implementations."""

import moocore
import numpy as np
import pytest
from pymoo.indicators.gd_plus import GDPlus
from pymoo.indicators.hv import HV
from pymoo.indicators.igd_plus import IGDPlus
from pymoo.problems import get_problem

from omopso_rl.analysis.indicators import (
    HVBounds,
    bounded_hypervolume,
    compute_indicators,
    diverged_rows,
    gd_plus,
    hv_bounds,
    hypervolume,
    igd_plus,
    non_dominated_points,
    normalise,
    reference_front,
)
from omopso_rl.evaluation import DIVERGED_RETURN

STAIRCASE = np.array([[1.0, 3.0], [2.0, 2.0], [3.0, 1.0]])  # reward units, maximised


def zdt1_front(n: int = 400) -> np.ndarray:
    """ZDT1's true front (f2 = 1 - sqrt(f1), minimised) in reward units: negated."""
    return -get_problem("zdt1").pareto_front(n)


def test_hypervolume_of_a_staircase_by_hand():
    # Normalised: (0, 1), (0.5, 0.5), (1, 0); only the middle point spans a box: 0.5 * 0.5.
    assert hypervolume(STAIRCASE, STAIRCASE) == pytest.approx(0.25)
    # (2, 3) maps to (0.5, 1): a box of 0.5; (3, 3) is the ideal: the whole unit square.
    assert hypervolume([[2.0, 3.0]], STAIRCASE) == pytest.approx(0.5)
    assert hypervolume([[3.0, 3.0]], STAIRCASE) == pytest.approx(1.0)
    # Beyond the ideal is clipped; at or below the nadir on one objective adds nothing.
    assert hypervolume([[10.0, 10.0]], STAIRCASE) == pytest.approx(1.0)
    assert hypervolume([[1.0, 3.0], [0.0, 5.0]], STAIRCASE) == pytest.approx(0.0)


def test_hypervolume_of_zdt1_true_front_is_two_thirds():
    # Normalised and maximised, ZDT1's front is v = sqrt(1 - u): the area under it is 2/3.
    front = zdt1_front(2000)
    value = hypervolume(front, front)
    assert value == pytest.approx(2.0 / 3.0, abs=2e-3)
    assert value < 2.0 / 3.0  # a finite sample lies under the curve


@pytest.mark.parametrize("m", [2, 3, 4])
def test_hypervolume_matches_pymoo(m):
    rng = np.random.default_rng(m)
    reference = non_dominated_points(rng.random((60, m)) * 10.0)
    points = rng.random((25, m)) * 12.0 - 1.0
    # pymoo minimises: 1 - normalised points, reference point (1, ..., 1).
    expected = HV(ref_point=np.ones(m)).do(1.0 - normalise(points, reference))
    assert hypervolume(points, reference) == pytest.approx(expected, rel=1e-12)


def test_normalise_maps_ideal_to_one_and_nadir_to_zero_and_clips():
    scaled = normalise([[3.0, 1.0], [1.0, 3.0], [4.0, 0.0], [2.0, 2.0]], STAIRCASE)
    np.testing.assert_allclose(scaled, [[1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [0.5, 0.5]])


def test_degenerate_objective_maps_to_one():
    reference = np.array([[1.0, 5.0], [3.0, 5.0]])  # objective 2 has no range
    np.testing.assert_allclose(
        normalise([[2.0, 5.0], [2.0, -7.0]], reference), [[0.5, 1], [0.5, 1]]
    )
    assert hypervolume([[2.0, 0.0]], reference) == pytest.approx(0.5)


def test_igd_plus_and_gd_plus_by_hand():
    # Minimisation example (Ishibuchi et al.): reference {(0, 1), (1, 0)}; negated for rewards.
    reference = -np.array([[0.0, 1.0], [1.0, 0.0]])
    assert igd_plus(-np.array([[1.0, 1.0]]), reference) == pytest.approx(1.0)
    assert gd_plus(-np.array([[1.0, 1.0]]), reference) == pytest.approx(1.0)
    assert igd_plus(-np.array([[0.5, 0.5]]), reference) == pytest.approx(0.5)
    assert gd_plus(-np.array([[0.5, 0.5]]), reference) == pytest.approx(0.5)
    assert igd_plus(-np.array([[2.0, 2.0]]), reference) == pytest.approx(np.sqrt(5.0))
    assert gd_plus(-np.array([[2.0, 2.0]]), reference) == pytest.approx(np.sqrt(5.0))
    # A point better than the reference counts 0 in GD+.
    assert gd_plus([[1.0, 1.0]], reference) == pytest.approx(0.0)


@pytest.mark.parametrize("shift", [0.0, 0.05, 0.3])
def test_igd_plus_and_gd_plus_match_pymoo_on_zdt1(shift):
    reference = zdt1_front(300)
    rng = np.random.default_rng(1)
    points = reference[::9] - shift - 0.1 * rng.random((len(reference[::9]), 2))
    assert igd_plus(points, reference) == pytest.approx(IGDPlus(-reference).do(-points), rel=1e-12)
    assert gd_plus(points, reference) == pytest.approx(GDPlus(-reference).do(-points), rel=1e-12)


def test_reference_front_scores_best():
    reference = zdt1_front(100)
    values = compute_indicators(reference, reference)
    assert values["igd_plus"] == pytest.approx(0.0, abs=1e-12)
    assert values["gd_plus"] == pytest.approx(0.0, abs=1e-12)
    worse = compute_indicators(reference - 0.1, reference)
    assert worse["hv"] < values["hv"]
    assert worse["igd_plus"] > 0.09 and worse["gd_plus"] > 0.09


def test_reference_front_is_the_non_dominated_union():
    a = np.array([[1.0, 3.0], [2.0, 1.0], [0.5, 0.5]])  # (0.5, 0.5) dominated by (2, 1)
    b = np.array([[3.0, 0.0], [1.0, 3.0], [1.5, 2.0]])  # (1, 3) repeats a point of a
    union = reference_front([a, b])
    expected = {(1.0, 3.0), (2.0, 1.0), (3.0, 0.0), (1.5, 2.0)}
    assert {tuple(p) for p in union} == expected
    assert len(union) == len(expected)


def test_non_finite_rows_are_left_out_and_empty_fronts_score_worst():
    reference = STAIRCASE
    with_nan = np.array([[2.0, 2.0], [np.nan, 9.0], [np.inf, 9.0]])
    assert hypervolume(with_nan, reference) == pytest.approx(hypervolume([[2.0, 2.0]], reference))
    empty = np.empty((0, 2))
    assert hypervolume(empty, reference) == 0.0
    assert np.isnan(igd_plus(empty, reference)) and np.isnan(gd_plus(empty, reference))
    with pytest.raises(ValueError):
        reference_front([empty])


# --- HV normalised to the bounds of every final front, reference point 1.1 --------------------

BOX = HVBounds(best=np.array([3.0, 3.0]), worst=np.array([1.0, 1.0]))


def test_bounded_hypervolume_by_hand():
    # (2, 2) -> (0.5, 0.5) minimised: a box of 0.6 x 0.6 up to r = (1.1, 1.1), over 1.1².
    assert bounded_hypervolume([[2.0, 2.0]], BOX) == pytest.approx(0.36 / 1.21)
    # the best bound is the ideal: 1; beyond it is clipped; the worst bound keeps 0.1 x 0.1
    assert bounded_hypervolume([[3.0, 3.0]], BOX) == pytest.approx(1.0)
    assert bounded_hypervolume([[4.0, 9.0]], BOX) == pytest.approx(1.0)
    assert bounded_hypervolume([[1.0, 1.0]], BOX) == pytest.approx(0.01 / 1.21)
    # beyond the reference point (worst - 0.1 x range = 0.8) adds nothing
    assert bounded_hypervolume([[3.0, 0.8]], BOX) == 0.0
    # the staircase: (0, 1), (0.5, 0.5), (1, 0) minimised; slabs 0.05 + 0.3 + 0.11
    assert bounded_hypervolume(STAIRCASE, BOX) == pytest.approx(0.46 / 1.21)
    np.testing.assert_allclose(BOX.reference_point, [0.8, 0.8])
    # no range on an objective: it maps to the ideal and does not weigh (0.6 x 1.1 / 1.21)
    flat = HVBounds(best=np.array([3.0, 5.0]), worst=np.array([1.0, 5.0]))
    assert bounded_hypervolume([[2.0, -7.0]], flat) == pytest.approx(0.6 / 1.1)
    assert bounded_hypervolume(np.empty((0, 2)), BOX) == 0.0


def test_a_front_beyond_the_reference_fronts_nadir_scores_above_zero():
    short = np.array([[0.5, 0.9], [0.9, 0.5]])  # below the staircase's nadir (1, 1) on both
    assert hypervolume(short, STAIRCASE) == 0.0  # the earlier definition: exactly 0
    bounds = hv_bounds([STAIRCASE, short])
    np.testing.assert_allclose(bounds.best, [3.0, 3.0])
    np.testing.assert_allclose(bounds.worst, [0.5, 0.5])
    # normalised by 2.5: (0.5, 0.9) -> (1, 0.84), (0.9, 0.5) -> (0.84, 1); r = 1.1
    expected = (0.1 * 0.26 + 0.26 * 0.1 - 0.1 * 0.1) / 1.21
    assert bounded_hypervolume(short, bounds) == pytest.approx(expected)
    assert bounded_hypervolume(short, bounds) < bounded_hypervolume(STAIRCASE, bounds)
    values = compute_indicators(short, STAIRCASE, bounds=bounds)
    assert values["hv"] == pytest.approx(expected)
    assert values["igd_plus"] == pytest.approx(igd_plus(short, STAIRCASE))


def test_bounds_come_from_the_non_dominated_points_of_each_front():
    dominated = np.array([[2.0, 2.0], [0.0, 0.0]])  # (0, 0) is dominated within its front
    bounds = hv_bounds([STAIRCASE, dominated])
    np.testing.assert_allclose(bounds.worst, [1.0, 1.0])
    with pytest.raises(ValueError):
        hv_bounds([np.empty((0, 2))])


@pytest.mark.parametrize("m", [2, 3, 4])
def test_bounded_hypervolume_matches_pymoo_and_moocore(m):
    rng = np.random.default_rng(10 + m)
    fronts = [non_dominated_points(rng.random((30, m)) * 10.0) for _ in range(3)]
    bounds = hv_bounds(fronts)
    points = fronts[1]
    scaled = (bounds.best - points) / (bounds.best - bounds.worst)
    expected = HV(ref_point=np.full(m, 1.1)).do(scaled) / 1.1**m
    assert bounded_hypervolume(points, bounds) == pytest.approx(expected, rel=1e-12)
    # the same HV in reward units, maximised, with the reference point of the bounds
    volume = moocore.hypervolume(points, ref=bounds.reference_point, maximise=True)
    box = np.prod(bounds.best - bounds.reference_point)
    assert bounded_hypervolume(points, bounds) == pytest.approx(volume / box, rel=1e-12)


def test_diverged_rows_by_the_sentinel():
    # E = 5: a point is diverged at or below -1e6 / 10 = -1e5 on any objective
    points = np.array([[-99_999.0, 0.0], [-1e5, 3.0], [(-1e6 + 4 * 3000.0) / 5, -20.0], [1, 2]])
    np.testing.assert_array_equal(diverged_rows(points, 5), [False, True, True, False])
    np.testing.assert_array_equal(diverged_rows(np.full((1, 2), DIVERGED_RETURN), 1), [True])
