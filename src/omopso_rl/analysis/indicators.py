"""Quality indicators of a front: normalised hypervolume (HV), IGD+ and GD+.

Every input is in reward units, higher is better on each objective, as fronts are stored in run
folders. The reference front of an environment is the non-dominated union of the fronts of every
run (all algorithms and trials), as in the paper.

- ``hv`` with ``bounds`` (:class:`HVBounds`, the report's default): each objective normalised
  with the best and worst values that any final front of the environment reaches (best -> 0,
  worst -> 1, minimised), the reference point ``r = 1.1`` in every normalised objective (10 % of
  the range beyond the worst bound, the usual rule of the field), and the hypervolume divided
  by the volume ``1.1 ** m`` of the box from the ideal to ``r``: 1 is the ideal, and every front
  that lies within the bounds scores above 0. Values better than the best bound are clipped to
  it; points beyond ``r`` add nothing. An objective without range (best == worst) maps to 0.
- ``hv`` without ``bounds`` (the earlier definition): each objective mapped to [0, 1] with the
  reference front's ideal at 1 and its nadir at 0, points clipped to that box, hypervolume of
  this maximisation problem with reference point 0. An objective on which ideal == nadir (no
  range) is mapped to 1 for every point, so that it does not weigh in the volume. A front that
  falls short of the reference front's nadir on any objective scores 0.
- ``igd_plus``: mean over the reference points of the distance to the nearest point of the front,
  counting only the components in which the reference point is better (Ishibuchi et al. 2015).
- ``gd_plus``: mean over the front's points of the same distance to the nearest reference point.
  IGD+ and GD+ are in reward units, lower is better, 0 for the reference front itself.

The MORL literature's two further numbers (:data:`UTILITY_NAMES`), reported beside them:

- ``eum``: the expected utility metric (Zintgraf et al. 2015), the mean over the weight vectors
  ``W`` of :func:`utility_weights` of the best weighted-sum return on the front,
  ``mean_w max_p w . p``, in reward units (raw returns, higher is better). ``W`` is
  morl-baselines' ``equally_spaced_weights(m, 50)``: pymoo's Riesz s-energy directions, 50 of
  them, seed 42, so that a value compares with the MORL papers that use it. That optimisation
  and a BLAS matrix product can differ in their last bits between CPUs, so the sets for 2 to 8
  objectives are shipped (``data/eum_weights_<m>.csv``, made by pymoo with that seed) and
  ``w . p`` is summed one objective at a time: EUM is the same number on every machine;
- ``cardinality``: the number of distinct points on the non-dominated front.

- ``hv_abs`` (:func:`absolute_hypervolume`): the hypervolume at a declared reference point in
  reward units, no normalisation: morl-baselines' and pymoo's HV. The report takes the point
  from ``data/reference_points.csv`` (:mod:`omopso_rl.analysis.reference_points`) for its
  protocol, so that the same run has the same value in every study.

Rows holding a non-finite value are left out; an empty front scores HV 0 and IGD+/GD+ NaN
(EUM NaN, cardinality 0).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import moocore
import numpy as np
from pymoo.util.ref_dirs import get_reference_directions

from ..evaluation import DIVERGED_RETURN

EUM_WEIGHTS = 50  # morl-baselines' equally_spaced_weights(m, 50)
EUM_SEED = 42  # its seed of the Riesz s-energy directions
HV_REFERENCE_POINT = 1.1  # in normalised objectives: worst bound + 0.1 x range


def _as_points(points: np.ndarray, n_objectives: int | None = None) -> np.ndarray:
    """A (k, m) float array without its non-finite rows."""
    points = np.asarray(points, dtype=float)
    if points.ndim == 1:
        points = points.reshape(1, -1) if points.size else points.reshape(0, n_objectives or 0)
    if n_objectives is not None and points.shape[1] != n_objectives:
        raise ValueError(f"expected {n_objectives} objectives, got {points.shape[1]}")
    return points[np.isfinite(points).all(axis=1)]


def non_dominated_points(points: np.ndarray) -> np.ndarray:
    """The non-dominated rows of ``points`` (maximisation), duplicates removed, sorted."""
    points = _as_points(points)
    if len(points) == 0:
        return points
    points = np.unique(points, axis=0)
    return points[moocore.is_nondominated(points, maximise=True)]


def reference_front(fronts: Iterable[np.ndarray]) -> np.ndarray:
    """The non-dominated union of several fronts (maximisation)."""
    fronts = [_as_points(f) for f in fronts]
    fronts = [f for f in fronts if len(f)]
    if not fronts:
        raise ValueError("no points to build a reference front from")
    return non_dominated_points(np.vstack(fronts))


def normalisation_bounds(reference: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ideal (best value of each objective) and nadir (worst) of the reference front."""
    reference = _as_points(reference)
    if len(reference) == 0:
        raise ValueError("the reference front is empty")
    return reference.max(axis=0), reference.min(axis=0)


def normalise(points: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Map each objective to [0, 1] (ideal -> 1, nadir -> 0) and clip; no range -> 1."""
    ideal, nadir = normalisation_bounds(reference)
    points = _as_points(points, len(ideal))
    span = ideal - nadir
    flat = span <= 0
    scaled = (points - nadir) / np.where(flat, 1.0, span)
    scaled[:, flat] = 1.0
    return np.clip(scaled, 0.0, 1.0)


def hypervolume(points: np.ndarray, reference: np.ndarray) -> float:
    """Normalised hypervolume in [0, 1] (see the module docstring) against the reference
    *front* ``reference``, a ``(r, m)`` array; a reference *point* (one vector) is refused:
    its ideal would equal its nadir and every front would score 1. The HV at a reference point
    in reward units is :func:`absolute_hypervolume`."""
    if np.ndim(reference) != 2:
        raise ValueError(
            "hypervolume(points, reference) takes a reference front, a (r, m) array, not a "
            "reference point; the HV at a reference point is absolute_hypervolume(points, "
            "ref_point)"
        )
    scaled = normalise(points, reference)
    if len(scaled) == 0:
        return 0.0
    origin = np.zeros(scaled.shape[1])
    return float(moocore.hypervolume(scaled, ref=origin, maximise=True))


def check_reference_point(ref_point: np.ndarray, n_objectives: int | None = None) -> np.ndarray:
    """``ref_point`` as a float vector; ValueError unless it is one finite vector of
    ``n_objectives`` values."""
    point = np.asarray(ref_point, dtype=float)
    if point.ndim != 1 or not len(point):
        raise ValueError(f"a reference point is one vector of values, got shape {point.shape}")
    if n_objectives is not None and len(point) != n_objectives:
        raise ValueError(f"the reference point has {len(point)} values, not {n_objectives}")
    if not np.isfinite(point).all():
        raise ValueError(f"the reference point {point.tolist()} is not finite")
    return point


def absolute_hypervolume(points: np.ndarray, ref_point: np.ndarray) -> float:
    """The hypervolume of ``points`` at ``ref_point``, both in reward units (higher is better),
    as morl-baselines' ``hypervolume(ref_point, points)`` and pymoo's ``HV(ref_point=...)``
    give it: the volume that the points dominate and that dominates the reference point, with
    no normalisation, so that the same front has the same value in every study. Points that
    do not strictly dominate ``ref_point`` add nothing; an empty front scores 0."""
    point = check_reference_point(ref_point)
    points = _as_points(points, len(point))
    points = points[(points > point).all(axis=1)]
    if len(points) == 0:
        return 0.0
    return float(moocore.hypervolume(points, ref=point, maximise=True))


def igd_plus(points: np.ndarray, reference: np.ndarray) -> float:
    """IGD+ of ``points`` against the reference front, in reward units."""
    reference = _as_points(reference)
    points = _as_points(points, reference.shape[1])
    if len(points) == 0 or len(reference) == 0:
        return float("nan")
    return float(moocore.igd_plus(points, ref=reference, maximise=True))


def gd_plus(points: np.ndarray, reference: np.ndarray) -> float:
    """GD+ of ``points`` against the reference front, in reward units.

    For a point ``a`` and a reference point ``z`` (maximisation) the distance is
    ``|| max(z - a, 0) ||``: only the objectives in which ``a`` falls short of ``z`` count.
    """
    reference = _as_points(reference)
    points = _as_points(points, reference.shape[1])
    if len(points) == 0 or len(reference) == 0:
        return float("nan")
    # Squared distances of every (point, reference point) pair, summed objective by objective
    # (a few objectives) so that no (k, r, m) array is built.
    squared = np.zeros((len(points), len(reference)))
    for j in range(points.shape[1]):
        shortfall = np.subtract.outer(points[:, j], reference[:, j])
        np.minimum(shortfall, 0.0, out=shortfall)
        squared += shortfall * shortfall
    return float(np.sqrt(squared.min(axis=1)).mean())


@dataclass(frozen=True)
class Indicator:
    """One number of a final set, as every reader takes it: its name in files, its label in
    tables and figures, its direction, its decimals, and how it is computed.

    ``decimals`` is fixed for an indicator in [0, 1] (HV); ``None`` gives four significant
    digits of its largest mean on each environment (``report/format.py``). ``function(points,
    reference)`` computes it against a reference front; the utility numbers have none, since
    :func:`utility_indicators` computes them together from the weight set.
    """

    name: str
    label: str
    higher_is_better: bool
    decimals: int | None = None
    function: Callable[[np.ndarray, np.ndarray], float] | None = None


# Every indicator, in the order of tables and figures: Table 1's three, then Table 2's two.
INDICATOR_RECORDS: dict[str, Indicator] = {
    record.name: record
    for record in (
        Indicator("hv", "HV", True, decimals=4, function=hypervolume),
        Indicator("igd_plus", "IGD+", False, function=igd_plus),
        Indicator("gd_plus", "GD+", False, function=gd_plus),
        Indicator("eum", "EUM", True),
        Indicator("cardinality", "Cardinality", True),
        Indicator("hv_abs", "HV at r", True),
    )
}
INDICATORS: dict[str, Callable[[np.ndarray, np.ndarray], float]] = {
    name: record.function for name, record in INDICATOR_RECORDS.items() if record.function
}
INDICATOR_NAMES: tuple[str, ...] = tuple(INDICATORS)  # Table 1's
# Table 2's own two (pooled in its overall ranks); the absolute HV has a column there too, at
# the protocol's reference point, but joins no pooled rank (:mod:`omopso_rl.report.utility_table`)
ABSOLUTE_HV = "hv_abs"
UTILITY_NAMES: tuple[str, ...] = tuple(
    n for n in INDICATOR_RECORDS if n not in INDICATORS and n != ABSOLUTE_HV
)
HIGHER_IS_BETTER: dict[str, bool] = {n: r.higher_is_better for n, r in INDICATOR_RECORDS.items()}
INDICATOR_LABELS: dict[str, str] = {n: r.label for n, r in INDICATOR_RECORDS.items()}


@dataclass(frozen=True)
class HVBounds:
    """Per-objective bounds of the HV normalisation (reward units, higher is better)."""

    best: np.ndarray  # (m,) the best value reached on each objective
    worst: np.ndarray  # (m,) the worst

    @property
    def reference_point(self) -> np.ndarray:
        """The HV reference point in reward units: the worst bound minus 0.1 x the range."""
        return self.worst - (HV_REFERENCE_POINT - 1.0) * (self.best - self.worst)


def diverged_rows(points: np.ndarray, episodes: int) -> np.ndarray:
    """Rows that a diverged episode pulled down: an objective at most ``DIVERGED_RETURN / (2 E)``.

    A diverged episode returns ``DIVERGED_RETURN`` (-1e6) on every objective, so the mean of
    ``E = episodes`` episodes of which one or more diverged lies near ``DIVERGED_RETURN / E`` or
    below on every objective; half of that is far below any return a MuJoCo task gives.
    """
    points = np.asarray(points, dtype=float).reshape(-1, np.shape(points)[-1])
    return np.asarray((points <= DIVERGED_RETURN / (2.0 * max(int(episodes), 1))).any(axis=1))


def hv_bounds(fronts: Iterable[np.ndarray]) -> HVBounds:
    """Best and worst value of each objective over the non-dominated points of every front."""
    fronts = [non_dominated_points(f) for f in fronts]
    fronts = [f for f in fronts if len(f)]
    if not fronts:
        raise ValueError("no points to take HV bounds from")
    points = np.vstack(fronts)
    return HVBounds(best=points.max(axis=0), worst=points.min(axis=0))


def normalise_to_bounds(points: np.ndarray, bounds: HVBounds) -> np.ndarray:
    """Minimised, normalised objectives: best bound -> 0, worst -> 1, better than best -> 0."""
    best, worst = np.asarray(bounds.best, dtype=float), np.asarray(bounds.worst, dtype=float)
    points = _as_points(points, len(best))
    span = best - worst
    flat = span <= 0
    scaled = (best - points) / np.where(flat, 1.0, span)
    scaled[:, flat] = 0.0
    return np.maximum(scaled, 0.0)


def bounded_hypervolume(points: np.ndarray, bounds: HVBounds) -> float:
    """HV in [0, 1] with bounds normalisation and reference point 1.1 (module docstring)."""
    scaled = normalise_to_bounds(points, bounds)
    if len(scaled) == 0:
        return 0.0
    m = scaled.shape[1]
    reference = np.full(m, HV_REFERENCE_POINT)
    volume = moocore.hypervolume(scaled, ref=reference)  # points beyond it add nothing
    return float(volume / HV_REFERENCE_POINT**m)


def compute_indicators(
    points: np.ndarray, reference: np.ndarray, *, bounds: HVBounds | None = None
) -> dict[str, float]:
    """Every indicator of ``points`` against ``reference``: {"hv": ..., "igd_plus": ..., ...}.

    With ``bounds`` HV is normalised with them (:func:`bounded_hypervolume`); without, with the
    reference front's ideal and nadir (:func:`hypervolume`).
    """
    functions = dict(INDICATORS)
    if bounds is not None:
        functions["hv"] = lambda p, _: bounded_hypervolume(p, bounds)
    return {name: function(points, reference) for name, function in functions.items()}


SHIPPED_WEIGHTS = range(2, 9)  # objectives whose EUM weight set is data/eum_weights_<m>.csv


@lru_cache(maxsize=16)
def _utility_weights(n_objectives: int, n_weights: int, seed: int) -> np.ndarray:
    if n_objectives in SHIPPED_WEIGHTS and (n_weights, seed) == (EUM_WEIGHTS, EUM_SEED):
        text = resources.files("omopso_rl").joinpath(f"data/eum_weights_{n_objectives}.csv")
        rows = text.read_text(encoding="utf-8").splitlines()[1:]
        return np.array([[float(x) for x in row.split(",")] for row in rows])
    return get_reference_directions("energy", n_objectives, n_weights, seed=seed)


def utility_weights(
    n_objectives: int, n_weights: int = EUM_WEIGHTS, seed: int = EUM_SEED
) -> np.ndarray:
    """The ``(n_weights, m)`` weight vectors of EUM: Riesz s-energy directions on the simplex."""
    return _utility_weights(int(n_objectives), int(n_weights), int(seed)).copy()


def weights_csv(weights: np.ndarray) -> str:
    """A weight set as CSV text: a header ``w1,w2,...``, one vector a row, each value as
    Python's ``repr`` so that the file reads back to the same bits."""
    weights = np.asarray(weights, dtype=float)
    header = [f"w{j + 1}" for j in range(weights.shape[1])]
    rows = [",".join(header)] + [",".join(repr(float(v)) for v in row) for row in weights]
    return "\n".join(rows) + "\n"


def make_shipped_weights(
    folder: str | Path, objectives: Iterable[int] = SHIPPED_WEIGHTS
) -> list[Path]:
    """Write ``eum_weights_<m>.csv`` for each ``m`` into ``folder``, computed by pymoo (as the
    files in ``data/`` were made): ``make eum-weights`` remakes the shipped sets with it."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for m in objectives:
        weights = get_reference_directions("energy", m, EUM_WEIGHTS, seed=EUM_SEED)
        path = folder / f"eum_weights_{m}.csv"
        path.write_text(weights_csv(weights), encoding="utf-8")
        paths.append(path)
    return paths


def expected_utility(points: np.ndarray, weights: np.ndarray | None = None) -> float:
    """EUM of ``points`` (reward units, higher is better): ``mean_w max_p w . p``."""
    points = _as_points(points)
    if len(points) == 0:
        return float("nan")
    weights = utility_weights(points.shape[1]) if weights is None else np.asarray(weights)
    # w . p one objective at a time, then an exact mean: no BLAS kernel picks the order
    utility = weights[:, :1] * points[:, 0]
    for j in range(1, points.shape[1]):
        utility = utility + weights[:, j : j + 1] * points[:, j]
    return math.fsum(utility.max(axis=1)) / len(weights)


def cardinality(points: np.ndarray) -> float:
    """The number of distinct non-dominated points of ``points``."""
    return float(len(non_dominated_points(points)))


def utility_indicators(points: np.ndarray) -> dict[str, float]:
    """{"eum": ..., "cardinality": ...} of ``points`` (reward units, higher is better)."""
    return {"eum": expected_utility(points), "cardinality": cardinality(points)}
