"""Fully connected policies whose weights are one flat vector (a particle's position).

Flat layout of a weight vector ``theta`` (documented so that anyone can reload a policy):
for each layer ``l = 0 .. L`` in order from input to output, the weight matrix ``W_l`` of
shape ``(fan_in, fan_out)`` in row-major (C) order, then its bias ``b_l`` of length
``fan_out``. Layer sizes are ``[obs_dim, *hidden, out_dim]``. A hidden layer computes
``h = activation(h_prev @ W_l + b_l)``; the output layer is linear (``f_theta(s)``) and the
action head turns it into an action:

- discrete actions: ``Categorical(softmax(f_theta(s)))``, sampled by inverse CDF with a
  uniform number from a seeded stream (see :mod:`omopso_rl.core.seeding`);
- continuous actions: ``low + (high - low) * sigmoid(f_theta(s))``, deterministic (the
  ``sigmoid`` head, the paper's; a component without an upper bound, such as
  water-reservoir-v0's release, acts ``low + softplus(f_theta(s))``, one without a lower bound
  ``high - softplus(-f_theta(s))``, one without either ``f_theta(s)``); or ``clip(f_theta(s), low, high)`` (the ``clip`` head: a
  linear output clipped to the action bounds, as PPO-trained policies act).

A policy may also normalise its observations (``obs_normalisation``, for policies trained
elsewhere on normalised observations, e.g. PGMORL's): the flat vector then starts with
``obs_dim`` means and ``obs_dim`` standard deviations (each policy its own), and the network
sees ``clip((s - mean) / std, -obs_clip, obs_clip)`` (no clip when ``obs_clip`` is None).
Without these options (the defaults) a policy is exactly the paper's.

The default hidden activation is ``tanh``: it is bounded, so weights drawn from [-1, 1] give
neither saturated nor exploding hidden units, it is zero-centred, and it is the usual choice
in neuroevolution of small control policies. ``relu``, ``sigmoid`` and ``identity`` are the
alternatives.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from functools import cached_property

import gymnasium as gym
import numpy as np

from .errors import UserError
from .run_settings import DEFAULTS, SETTINGS

ACTIVATIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "tanh": np.tanh,
    "relu": lambda z: np.maximum(z, 0.0),
    "sigmoid": lambda z: 0.5 * (1.0 + np.tanh(0.5 * z)),
    "identity": lambda z: z,
}


HEADS = ("sigmoid", "clip")
# Fields that default to the paper's policy; written to disk only when they differ.
OPTIONAL_FIELDS = ("head", "obs_normalisation", "obs_clip")


def sigmoid(z: np.ndarray) -> np.ndarray:
    """The logistic function, in a form that never overflows."""
    return 0.5 * (1.0 + np.tanh(0.5 * z))


@dataclass(frozen=True)
class PolicySpec:
    """Architecture of an MLP policy: everything needed to rebuild it from a flat vector."""

    obs_dim: int
    action_type: str  # "discrete" or "continuous"
    action_dim: int  # number of actions (discrete) or action components (continuous)
    hidden: tuple[int, ...] = DEFAULTS.hidden
    activation: str = DEFAULTS.activation
    action_low: tuple[float, ...] = ()
    action_high: tuple[float, ...] = ()
    head: str = "sigmoid"  # continuous actions: "sigmoid" (the paper's) or "clip"
    obs_normalisation: bool = False  # the flat vector starts with per-policy mean and std
    obs_clip: float | None = None  # clip of the normalised observation (with obs_normalisation)

    def __post_init__(self) -> None:
        if self.action_type not in ("discrete", "continuous"):
            raise UserError(
                f"action_type must be 'discrete' or 'continuous', not {self.action_type!r}"
            )
        if self.activation not in ACTIVATIONS:
            raise UserError(
                f"unknown activation {self.activation!r}; choose one of {', '.join(ACTIVATIONS)}"
            )
        SETTINGS["hidden"].check(self.hidden)
        if self.head not in HEADS:
            raise UserError(f"unknown action head {self.head!r}; choose one of {', '.join(HEADS)}")
        if self.obs_clip is not None and not self.obs_clip > 0:
            raise UserError(f"obs_clip must be positive, got {self.obs_clip}")

    @classmethod
    def from_spaces(
        cls,
        observation_space: gym.Space,
        action_space: gym.Space,
        hidden: tuple[int, ...] = DEFAULTS.hidden,
        activation: str = DEFAULTS.activation,
    ) -> PolicySpec:
        """The spec for a Box observation space and a Discrete or Box action space."""
        if not isinstance(observation_space, gym.spaces.Box):
            raise UserError(f"observations must be a Box space, not {observation_space}")
        obs_dim = int(np.prod(observation_space.shape))
        hidden = tuple(int(h) for h in hidden)
        if isinstance(action_space, gym.spaces.Discrete):
            return cls(obs_dim, "discrete", int(action_space.n), hidden, activation)
        if isinstance(action_space, gym.spaces.Box):
            low = tuple(float(v) for v in np.ravel(action_space.low))
            high = tuple(float(v) for v in np.ravel(action_space.high))
            return cls(obs_dim, "continuous", len(low), hidden, activation, low, high)
        raise UserError(f"actions must be a Discrete or Box space, not {action_space}")

    def check_fits(self, env_policy: PolicySpec, env_id: str) -> None:
        """A one-line UserError unless these policies take the observations and give the
        actions of ``env_id``, whose own policies are ``env_policy``."""
        if (self.obs_dim, self.action_type, self.action_dim) != (
            env_policy.obs_dim,
            env_policy.action_type,
            env_policy.action_dim,
        ):
            raise UserError(
                f"the policies take {self.obs_dim} observations and give {self.action_dim} "
                f"{self.action_type} actions; {env_id} has {env_policy.obs_dim} and "
                f"{env_policy.action_dim} {env_policy.action_type}"
            )

    @property
    def layer_sizes(self) -> tuple[int, ...]:
        return (self.obs_dim, *self.hidden, self.action_dim)

    @property
    def n_normaliser(self) -> int:
        """Entries of the flat vector before the layers (the observation mean and std)."""
        return 2 * self.obs_dim if self.obs_normalisation else 0

    @property
    def n_weights(self) -> int:
        """Length of the flat weight vector."""
        sizes = self.layer_sizes
        return self.n_normaliser + sum(
            (fan_in + 1) * fan_out for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=True)
        )

    def to_dict(self) -> dict:
        """The fields; the optional ones only where they differ from the paper's policy.

        Strict JSON holds it: an unbounded action component (``Box(0, inf)``) is written as
        the text ``"inf"`` or ``"-inf"``, which :meth:`from_dict` reads back as the number.
        """
        data = asdict(self)
        for key in OPTIONAL_FIELDS:
            if data[key] == getattr(PolicySpec, key):
                del data[key]
        for key in ("action_low", "action_high"):
            if not all(math.isfinite(v) for v in data[key]):
                data[key] = [v if math.isfinite(v) else str(v) for v in data[key]]
        return data

    @classmethod
    def from_dict(cls, data: dict) -> PolicySpec:
        return cls(
            obs_dim=int(data["obs_dim"]),
            action_type=str(data["action_type"]),
            action_dim=int(data["action_dim"]),
            hidden=tuple(int(h) for h in data["hidden"]),
            activation=str(data["activation"]),
            action_low=tuple(float(v) for v in data.get("action_low", ())),
            action_high=tuple(float(v) for v in data.get("action_high", ())),
            head=str(data.get("head", "sigmoid")),
            obs_normalisation=bool(data.get("obs_normalisation", False)),
            obs_clip=None if data.get("obs_clip") is None else float(data["obs_clip"]),
        )

    def unflatten(self, weights: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """Layers ``(W, b)`` from weights of shape ``(n_weights,)`` or ``(P, n_weights)``.

        With a batch of ``P`` policies, ``W`` has shape ``(P, fan_in, fan_out)`` and ``b``
        ``(P, fan_out)``. The arrays are views into ``weights``.
        """
        weights = np.asarray(weights, dtype=np.float64)
        if weights.shape[-1] != self.n_weights:
            raise UserError(
                f"weight vector has {weights.shape[-1]} entries, the architecture needs {self.n_weights}"
            )
        batch = weights.shape[:-1]
        layers, start = [], self.n_normaliser
        sizes = self.layer_sizes
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=True):
            w = weights[..., start : start + fan_in * fan_out].reshape(*batch, fan_in, fan_out)
            start += fan_in * fan_out
            b = weights[..., start : start + fan_out]
            start += fan_out
            layers.append((w, b))
        return layers

    @cached_property
    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``low`` and ``high - low`` as arrays (continuous actions)."""
        low, high = np.asarray(self.action_low), np.asarray(self.action_high)
        return low, high - low

    def normaliser(self, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """The observation ``(mean, std)`` of weights ``(..., n_weights)``; None without one."""
        if not self.obs_normalisation:
            return None
        weights = np.asarray(weights, dtype=np.float64)
        n = self.obs_dim
        return weights[..., :n], weights[..., n : 2 * n]

    def normalise(self, obs: np.ndarray, normaliser) -> np.ndarray:
        """Observations as the network sees them (``obs`` unchanged without a normaliser)."""
        if normaliser is None:
            return obs
        mean, std = normaliser
        z = (obs - mean) / std
        if self.obs_clip is not None:
            z = np.clip(z, -self.obs_clip, self.obs_clip)
        return z

    @cached_property
    def _unbounded(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Which action components have no lower and which no upper bound (None: all have
        both, the paper's case)."""
        low, high = np.asarray(self.action_low), np.asarray(self.action_high)
        no_low, no_high = ~np.isfinite(low), ~np.isfinite(high)
        return (no_low, no_high) if no_low.any() or no_high.any() else None

    def _half_bounded(self, logits: np.ndarray) -> np.ndarray:
        """The sigmoid head where some bound is infinite (a sigmoid scaled to an infinite span
        would give only infinite actions): a component with both bounds keeps the scaled
        sigmoid, one bounded only below acts ``low + softplus(z)``, one bounded only above
        ``high - softplus(-z)``, one without bounds ``z``."""
        assert self._unbounded is not None
        no_low, no_high = self._unbounded
        low, high = np.asarray(self.action_low), np.asarray(self.action_high)
        finite_low, finite_high = np.where(no_low, 0.0, low), np.where(no_high, 0.0, high)
        bounded = finite_low + (finite_high - finite_low) * sigmoid(logits)
        above = finite_low + softplus(logits)
        below = finite_high - softplus(-logits)
        return np.where(
            no_low & no_high, logits, np.where(no_high, above, np.where(no_low, below, bounded))
        )

    @cached_property
    def _limits(self) -> tuple[np.ndarray, np.ndarray]:
        """``low`` and ``high`` as arrays (continuous actions)."""
        return np.asarray(self.action_low), np.asarray(self.action_high)

    def flatten(self, layers: list[tuple[np.ndarray, np.ndarray]], normaliser=None) -> np.ndarray:
        """The inverse of :meth:`unflatten` (and of :meth:`normaliser`, when given)."""
        parts: list[np.ndarray] = []
        if normaliser is not None:
            parts.extend(np.asarray(part, dtype=np.float64) for part in normaliser)
        for w, b in layers:
            batch = w.shape[:-2]
            parts.append(np.reshape(w, (*batch, -1)))
            parts.append(np.reshape(b, (*batch, -1)))
        return np.concatenate(parts, axis=-1)

    def logits(self, layers: list[tuple[np.ndarray, np.ndarray]], obs: np.ndarray) -> np.ndarray:
        """``f_theta(s)`` for observations ``obs`` of shape ``(..., obs_dim)``.

        With batched layers (leading dimension ``P``) ``obs`` has shape ``(P, B, obs_dim)``
        (``B`` observations per policy); with a single policy, any ``(..., obs_dim)``.
        One matrix product per layer covers the whole batch.
        """
        act = ACTIVATIONS[self.activation]
        h = np.asarray(obs, dtype=np.float64)
        last = len(layers) - 1
        for i, (w, b) in enumerate(layers):
            h = np.matmul(h, w) + (b[..., None, :] if w.ndim == 3 else b)
            if i < last:
                h = act(h)
        return h

    def actions(self, logits: np.ndarray, uniforms: np.ndarray | None = None) -> np.ndarray:
        """Actions from output-layer values.

        Continuous: bounds-scaled sigmoid, or clipped to the bounds (``clip`` head). Discrete: the action whose softmax CDF first
        exceeds ``uniforms`` (one uniform number in [0, 1) per row of ``logits``); without
        ``uniforms``, the most probable action (greedy).
        """
        if self.action_type == "continuous":
            if self.head == "clip":
                return np.clip(logits, *self._limits)
            low, span = self._bounds
            if self._unbounded is None:
                return low + span * sigmoid(logits)
            return self._half_bounded(logits)
        if uniforms is None:
            return np.argmax(logits, axis=-1)
        probabilities = softmax(logits)
        cdf = np.cumsum(probabilities, axis=-1)
        u = np.asarray(uniforms)[..., None] * cdf[..., -1:]
        return np.minimum((cdf <= u).sum(axis=-1), self.action_dim - 1)


def softplus(z: np.ndarray) -> np.ndarray:
    """``log(1 + exp(z))`` without overflow: positive, and ``z`` itself for large ``z``."""
    z = np.asarray(z, dtype=np.float64)
    return np.maximum(z, 0.0) + np.log1p(np.exp(-np.abs(z)))


def softmax(z: np.ndarray) -> np.ndarray:
    """Numerically stable softmax over the last axis."""
    z = z - z.max(axis=-1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)
