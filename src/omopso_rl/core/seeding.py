"""How one integer seed fixes every random draw of an evaluation.

A run with seed ``s`` evaluates through a problem with seed ``evaluation_seed(s)``; the
problem's ``k``-th evaluation call has the seed ``call_seed(evaluation_seed(s), k)``.
An evaluation call has a ``seed``; episode ``j`` of that call (for every policy of the call,
so that policies evaluated together meet the same start states) is reset with
``episode_reset_seed(seed, j)`` and, for discrete policies, samples its actions from the
stream ``action_generator(seed, j)``: at step ``t`` the ``t``-th uniform number of that stream
picks the action by inverse CDF. Nothing depends on batching or on the number of workers.
"""

from __future__ import annotations

import hashlib

import numpy as np


def episode_reset_seed(seed: int, episode: int) -> int:
    """The seed passed to ``env.reset`` for episode ``episode`` of an evaluation call."""
    return int(np.random.SeedSequence([int(seed), int(episode), 0]).generate_state(1)[0])


def action_generator(seed: int, episode: int) -> np.random.Generator:
    """The generator of the uniform numbers that sample discrete actions in one episode."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(episode), 1]))


def derive_seed(*keys: int | str) -> int:
    """A 32-bit seed derived from a tuple of integers and strings (e.g. run seed, call index)."""
    words = [
        int.from_bytes(hashlib.sha256(k.encode()).digest()[:8], "little")
        if isinstance(k, str)
        else int(k)
        for k in keys
    ]
    return int(np.random.SeedSequence(words).generate_state(1)[0])


def evaluation_seed(run_seed: int) -> int:
    """The seed of a run's problem, from which every training evaluation call draws its own."""
    return derive_seed(run_seed, "evaluation")


def call_seed(problem_seed: int, call: int) -> int:
    """The seed of the ``call``-th evaluation call (from 0) of a problem seeded ``problem_seed``."""
    return derive_seed(problem_seed, call)
