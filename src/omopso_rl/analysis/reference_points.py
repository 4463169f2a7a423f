"""Declared HV reference points in reward units, per environment and protocol.

``data/reference_points.csv`` holds one row per environment id the tool knows (those of
:data:`~omopso_rl.core.envs.OBJECTIVE_NAMES` and the test problems) and reference-point
family, with its source:

- ``morl-baselines``: for the γ = 0.99 discounted returns of the morl-baselines protocol:
  -100 per objective (morl-baselines / openrlbenchmark on mo-halfcheetah and mo-hopper-2d, -100
  per objective for three objectives; C-MORL applies it to every MuJoCo task), (0, -25) on
  deep-sea-treasure (morl-baselines' examples);
- ``pgmorl``: for undiscounted returns (the paper's and PGMORL's protocols): PGMORL's origin as
  this tool's PGMORL takes it (docs/pgmorl.md): the return of the worst per-step rewards over
  the registered horizon, energy at ``-sum(max(|low|, |high|)^2)`` per step and every other
  objective at -10 per step, so that no policy falls below it;
- ``any``: a test problem (no episodes, no discount): 1.1 times the nadir of its Pareto
  front (for ``bnh`` and ``srn``, whose ideal is not at 0, the nadir + 0.1 × the front's
  range), negated as its objectives are.

The rule for an environment id the table does not hold (:func:`rule_point`): -100 per
objective for discounted returns (the morl-baselines rule), and -10 per step per objective over
its registered horizon for undiscounted ones; an id with no horizon has no rule (give its point
with ``report --ref-point``).
"""

from __future__ import annotations

import csv
import io
from functools import lru_cache
from importlib import resources

import gymnasium as gym
import numpy as np

from ..core.envs import episode_limit
from ..core.errors import UserError
from ..core.testproblems import is_test_problem
from .indicators import check_reference_point

TABLE = "data/reference_points.csv"
FAMILIES = ("morl-baselines", "pgmorl", "any")
RULE_DISCOUNTED = -100.0  # per objective, the morl-baselines rule
RULE_PER_STEP = -10.0  # per objective and step of the horizon, undiscounted


@lru_cache(maxsize=1)
def table() -> dict[tuple[str, str], tuple[tuple[float, ...], str]]:
    """(env_id, family) -> (reference point, source), as shipped."""
    text = resources.files("omopso_rl").joinpath(TABLE).read_text(encoding="utf-8")
    rows = {}
    for row in csv.DictReader(io.StringIO(text)):
        point = tuple(float(v) for v in row["reference_point"].split())
        rows[(row["env_id"], row["protocol"])] = (point, row["source"])
    return rows


def known_environment(env_id: str) -> bool:
    """Whether ``env_id`` is an id a reference point can be given for: one of the table's, a
    test problem or a registered environment."""
    return (
        any(env == env_id for env, _ in table())
        or is_test_problem(env_id)
        or (env_id in gym.registry)
    )


def rule_point(env_id: str, family: str, n_objectives: int) -> tuple[np.ndarray, str]:
    """The reference point of an id that the table does not hold (the module's rule)."""
    if family == "morl-baselines":
        return np.full(n_objectives, RULE_DISCOUNTED), "rule: -100 per objective (morl-baselines)"
    limit = episode_limit(env_id) if env_id in gym.registry else None
    if limit is None:
        raise UserError(
            f"no reference point for {env_id} (not in {TABLE}, and no episode limit for the "
            f"rule); give one with --ref-point {env_id}=v1,v2,..."
        )
    return (
        np.full(n_objectives, RULE_PER_STEP * limit),
        f"rule: -10 per step per objective over {limit} steps",
    )


def declared_point(env_id: str, family: str, n_objectives: int) -> tuple[np.ndarray, str]:
    """(reference point, source) of ``env_id`` for the reference-point ``family`` of a protocol
    (``morl-baselines`` or ``pgmorl``; a test problem's ``any`` row serves every family)."""
    rows = table()
    for key in ((env_id, family), (env_id, "any")):
        if key in rows:
            point, source = rows[key]
            if len(point) == n_objectives:
                return np.array(point), source
    return rule_point(env_id, family, n_objectives)


def parse_ref_point(text: str) -> tuple[str, np.ndarray]:
    """``ENV=v1,v2[,...]`` as (env id, point); a one-line UserError for any other text, an
    unknown environment id, or a value that is not a finite number."""
    env_id, sep, values = str(text).partition("=")
    env_id = env_id.strip()
    if not sep or not env_id or not values.strip():
        raise UserError(f"--ref-point takes ENV=v1,v2[,...], got {text!r}")
    if not known_environment(env_id):
        raise UserError(f"--ref-point {text!r}: unknown environment id {env_id!r}")
    try:
        point = np.array([float(v) for v in values.split(",")])
    except ValueError:
        raise UserError(f"--ref-point {text!r}: its values must be numbers") from None
    try:
        return env_id, check_reference_point(point)
    except ValueError as error:
        raise UserError(f"--ref-point {text!r}: {error}") from None
