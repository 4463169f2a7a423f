"""Observation normalisation of a run: ARS's running mean and standard deviation of states.

With ``observation_filter = "mean-std"`` (ARS V2's ``MeanStdFilter``, Mania, Guy and Recht
2018) a policy sees ``(s - mu) / sigma`` instead of ``s``. The rule, the same for every
algorithm (docs/algorithm.md, "Policy set-ups"):

- ``mu`` and ``sigma`` are estimated from every state a policy acted on in the run's
  training episodes so far (the reset state and each later state until the episode ends),
  over all of its evaluation calls; an episode that diverged adds none of its states;
- they are updated once per generation, after it: the generation's states are summed in a
  fixed order (its calls in order; in a call, policy by policy, episode by episode, each
  episode's states in step order), then merged into the running estimate (Chan et al.'s
  pairwise update). During a generation the statistics in force stay fixed, so every
  evaluation of a generation sees the same normalisation and a run remains a function of its
  seed: no evaluation order, worker count or engine changes them;
- the first generation is evaluated with ``mu = 0``, ``sigma = 1`` (ARS starts so too);
- ``sigma`` is the sample standard deviation, at least ``obs_std_floor``; a coordinate with
  ``sigma = 0`` (a floor of 0 and a state that never changed) is only centred (``sigma = 1``).

Each policy keeps the statistics of its evaluation (its last one, when it was evaluated again):
they are written in front of its weights in ``policies.npz`` (the layout of
:class:`~omopso_rl.policies.PolicySpec` with ``obs_normalisation``), so that a policy
evaluated later acts exactly as it did in training.
"""

from __future__ import annotations

import numpy as np

from .errors import UserError

# observation_filter's names
FILTERS = ("none", "mean-std")


def check_filter(name: str) -> None:
    """A one-line UserError unless ``name`` is an observation filter."""
    if name not in FILTERS:
        raise UserError(f"unknown observation_filter {name!r}; choose one of {', '.join(FILTERS)}")


class RunningStates:
    """The running count, mean and sum of squared deviations of states of ``dim`` entries."""

    def __init__(self, dim: int) -> None:
        self.count = 0
        self.mean = np.zeros(dim)
        self.m2 = np.zeros(dim)

    def add(self, count: int, total: np.ndarray, squares: np.ndarray) -> None:
        """Merge a batch of ``count`` states with entry-wise sum ``total`` and sum of squares
        ``squares``."""
        if count <= 0:
            return
        batch_mean = total / count
        batch_m2 = np.maximum(squares - total * batch_mean, 0.0)
        n = self.count + count
        delta = batch_mean - self.mean
        self.mean = self.mean + delta * (count / n)
        self.m2 = self.m2 + batch_m2 + delta * delta * (self.count * count / n)
        self.count = n

    def normaliser(self, floor: float) -> tuple[np.ndarray, np.ndarray]:
        """``(mu, sigma)`` in force after the states so far: ``(0, 1)`` before any."""
        if self.count == 0:
            return np.zeros_like(self.mean), np.ones_like(self.mean)
        variance = self.m2 / (self.count - 1) if self.count > 1 else np.zeros_like(self.m2)
        sigma = np.maximum(np.sqrt(variance), floor)
        return self.mean.copy(), np.where(sigma > 0, sigma, 1.0)
