"""The design of a sensitivity analysis: its size, checked before it is drawn, and its points.

Morris trajectories (``SALib.sample.morris``, ``trajectories`` of them on ``levels`` grid
levels, ``(k + 1) · trajectories`` points) or Saltelli's extension of the Sobol' sequence
(``SALib.sample.sobol``, first and total order, ``(k + 2) · samples`` points), both seeded from
the analysis seed ``derive_seed(seed, "design")``.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from SALib.sample import morris, sobol

from ..core.errors import UserError
from ..core.seeding import derive_seed
from .model import Sensitivity

# The largest design and the most jobs an analysis may have: each design point is a whole run
# (per algorithm, problem and replicate), and the design is drawn and checked before any runs.
MAX_DESIGN_POINTS = 20_000
MAX_JOBS = 200_000


def design_points(sensitivity: Sensitivity) -> int:
    """Rows of the design, known before drawing it: ``(k + 1) · trajectories`` (Morris) or
    ``(k + 2) · samples`` (Sobol', first and total order) for ``k`` parameters."""
    k = len(sensitivity.parameters)
    if sensitivity.method == "morris":
        return (k + 1) * sensitivity.trajectories
    return (k + 2) * sensitivity.samples


def check_design_size(sensitivity: Sensitivity, source: str) -> None:
    """Refuse, naming the file and the key, a design or a set of jobs too large to draw, check
    and run (before anything is drawn)."""
    k = len(sensitivity.parameters)
    points = design_points(sensitivity)
    key, per = (
        ("trajectories", f"{k + 1} per trajectory")
        if sensitivity.method == "morris"
        else ("samples", f"{k + 2} per sample")
    )
    if points > MAX_DESIGN_POINTS:
        raise UserError(
            f"{source}: sensitivity.{key} = {getattr(sensitivity, key)} makes a design of "
            f"{points:,} points ({per} for {k} parameters), more than the "
            f"{MAX_DESIGN_POINTS:,} an analysis may have; use fewer {key}"
        )
    counts = (len(sensitivity.algorithms), len(sensitivity.problems), sensitivity.replicates)
    jobs = points * math.prod(counts)
    if jobs > MAX_JOBS:
        raise UserError(
            f"{source}: sensitivity.replicates = {sensitivity.replicates} makes {jobs:,} runs "
            f"({points:,} design points × {counts[0]} algorithms × {counts[1]} problems × "
            f"{counts[2]} replicates), more than the {MAX_JOBS:,} an analysis may have; use "
            f"fewer replicates, problems or {key}"
        )


def draw_design(sensitivity: Sensitivity, source: str = "sensitivity file") -> np.ndarray:
    """The design matrix (points × parameters) of the analysis's method, seeded, once its size
    is checked (:func:`check_design_size`, ``source`` naming the file)."""
    check_design_size(sensitivity, source)
    problem = sensitivity.salib_problem
    seed = derive_seed(sensitivity.seed, "design")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if sensitivity.method == "morris":
            design = morris.sample(
                problem, sensitivity.trajectories, num_levels=sensitivity.levels, seed=seed
            )
        else:
            design = sobol.sample(problem, sensitivity.samples, calc_second_order=False, seed=seed)
    return np.asarray(design, dtype=np.float64)
