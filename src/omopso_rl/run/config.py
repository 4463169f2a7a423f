"""A run's config.json, typed: written and read here only (format: docs/run-folder.md).

:func:`new_config` gives the entries of a run that has just finished, :class:`RunConfig`
reads them back: every value checked against its declaration (:mod:`omopso_rl.core.run_settings`) and
against the folder's other files, the run's settings as a
:class:`~omopso_rl.core.run_settings.RunDefinition` again, and the settings that evaluate its policies
as the run did (:meth:`RunConfig.evaluation_settings`).

The format has a version: a config.json without a ``version`` entry is of version 1, the
current one (none is written, so that a seed gives the same bytes as before versions existed).
A version this package does not know is refused in one line.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, fields, replace
from typing import Any

from ..core.errors import UserError
from ..core.policies import OPTIONAL_FIELDS, PolicySpec
from ..core.run_settings import SETTINGS, VERSION_1_SETTINGS, RunDefinition, recorded
from ..evaluation import DEFAULT_ENGINE, EvaluationSettings

CONFIG_VERSION = 1
# Settings recorded by entries of their own: "held_out" (its episodes), "paired" (trial_seed).
RECORDED_ELSEWHERE = ("held_out_episodes", "trial_seed")
CONFIG_SETTINGS = VERSION_1_SETTINGS + tuple(
    name for name in SETTINGS if name not in VERSION_1_SETTINGS + RECORDED_ELSEWHERE
)


def _json(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else copy.deepcopy(value)


def new_config(spec: RunDefinition, **entries: Any) -> dict:
    """config.json's entries for a run of ``spec``: its settings (the engine it used), then
    ``entries`` (``objective_names``, ``n_var``, ``policy``, ``versions``, ...) in their order."""
    config = {
        name: _json(getattr(spec, name))
        for name in CONFIG_SETTINGS
        if recorded(name, getattr(spec, name))
    }
    config["engine"] = spec.engine or DEFAULT_ENGINE
    config.update(entries)
    return config


def _error(message: str) -> ValueError:
    return ValueError(f"config.json: {message}")


@dataclass(frozen=True)
class RunConfig:
    """A run's config.json, read and checked."""

    run: RunDefinition  # the run's settings (defaults where a test problem's leaves them out)
    entries: dict  # the object as stored, every entry in its order
    policy: PolicySpec | None = None  # the "policy" entry: the architecture the run evaluated
    held_out: dict | None = None
    paired: dict | None = None
    version: int = CONFIG_VERSION

    @property
    def minimise(self) -> bool:
        """A run on a test problem (minimised objectives, no policies)."""
        return self.entries.get("objective_sense") == "minimise"

    def to_dict(self) -> dict:
        return copy.deepcopy(self.entries)

    def defines(self, run: RunDefinition) -> bool:
        """Whether this is the config of the run that ``run`` defines: every setting that
        decides a result alike (the engine resolved to its default; the number of evaluation
        workers decides none)."""

        def settings(of: RunDefinition) -> dict:
            values = {f.name: _json(getattr(of, f.name)) for f in fields(RunDefinition)}
            values["engine"] = of.engine or DEFAULT_ENGINE
            del values["workers"]
            return values

        return settings(self.run) == settings(run)

    @classmethod
    def of(cls, entries: dict) -> RunConfig:
        """The typed config of ``entries``; a ValueError names the first value of the wrong
        type or out of range."""
        if not isinstance(entries, dict):
            raise ValueError("config.json does not hold an object")
        version = entries.get("version", CONFIG_VERSION)
        if version != CONFIG_VERSION:
            raise _error(
                f"version {version!r}; this omopso-rl reads version {CONFIG_VERSION} "
                "(a newer omopso-rl wrote it?)"
            )
        for key in ("env_id", "algorithm", "seed"):
            if key not in entries:
                raise _error(f"has no {key!r}")
        if not isinstance(entries["env_id"], str) or not isinstance(entries["algorithm"], str):
            raise _error("env_id and algorithm must be strings")
        values = {}
        for name in CONFIG_SETTINGS:
            if name in SETTINGS and name in entries:
                try:
                    values[name] = SETTINGS[name].check(entries[name])
                except UserError as error:
                    raise _error(str(error)) from None
        options = entries.get("algorithm_options", {})
        if not isinstance(options, dict):
            raise _error(f"algorithm_options must be an object, got {options!r}")
        held_out = entries.get("held_out")
        if "held_out" in entries:
            episodes = held_out.get("episodes") if isinstance(held_out, dict) else None
            seed = held_out.get("seed") if isinstance(held_out, dict) else None
            if (
                not isinstance(episodes, int)
                or isinstance(episodes, bool)
                or episodes < 1
                or (seed is not None and (not isinstance(seed, int) or isinstance(seed, bool)))
            ):
                raise _error(
                    "held_out must be an object with a positive integer episodes "
                    f"and an integer seed, got {held_out!r}"
                )
            values["held_out_episodes"] = episodes
        else:
            values["held_out_episodes"] = 0
        paired = entries.get("paired")
        if isinstance(paired, dict) and "trial_seed" in paired:
            try:
                values["trial_seed"] = SETTINGS["trial_seed"].check(paired["trial_seed"])
            except UserError as error:
                raise _error(f"paired.{error}") from None
        if "study" in entries and not isinstance(entries["study"], dict):
            raise _error(f"study must be an object, got {entries['study']!r}")
        policy = PolicySpec.from_dict(entries["policy"]) if entries.get("policy") else None
        run = RunDefinition(
            env_id=entries["env_id"],
            algorithm=entries["algorithm"],
            algorithm_options=dict(options),
            **values,
        )
        return cls(run, entries, policy, held_out, paired if isinstance(paired, dict) else None)

    @classmethod
    def read(
        cls,
        entries: dict,
        names: list[str],
        policy: PolicySpec | None,
        policies_env: str | None = None,
    ) -> RunConfig:
        """:meth:`of`, and a ValueError where the config disagrees with front.csv (``names``)
        or policies.npz (``policy``, its ``policies_env``)."""
        config = cls.of(entries)
        config.check_against(names, policy, policies_env)
        return config

    def check_against(
        self, names: list[str], policy: PolicySpec | None, policies_env: str | None = None
    ) -> None:
        """A ValueError naming the first entry that disagrees with the folder's other files."""
        config = self.entries
        if policies_env is not None and policies_env != config["env_id"]:
            raise ValueError(
                f"config.json names env_id {config['env_id']!r}, policies.npz {policies_env!r}"
            )
        if "objective_names" in config and list(config["objective_names"]) != list(names):
            raise ValueError(
                f"config.json names objectives {config['objective_names']!r}, front.csv {names!r}"
            )
        if policy is None:  # a test problem's decision vectors: no network to compare with
            if any(key in config for key in ("hidden", "activation", "policy")):
                raise ValueError(
                    "config.json describes a policy but policies.npz holds decision vectors"
                )
            return
        # A policy trained elsewhere (PGMORL's: optional fields in "policy") has its own
        # architecture; "hidden" and "activation" are then the job's settings, checked by
        # "policy".
        own = not any(key in config.get("policy", {}) for key in OPTIONAL_FIELDS)
        if own and "hidden" in config and list(config["hidden"]) != list(policy.hidden):
            raise ValueError(
                f"config.json names hidden {config['hidden']!r}, "
                f"policies.npz {list(policy.hidden)!r}"
            )
        if own and "activation" in config and config["activation"] != policy.activation:
            raise ValueError(
                f"config.json names activation {config['activation']!r}, "
                f"policies.npz {policy.activation!r}"
            )
        if self.policy is not None and self.policy != policy:
            raise ValueError("config.json's policy architecture differs from policies.npz's")
        if "n_var" in config and config["n_var"] != policy.n_weights:
            raise ValueError(
                f"config.json names n_var {config['n_var']!r}, policies.npz has {policy.n_weights}"
            )

    def evaluation_settings(
        self,
        *,
        episodes: int | None = None,
        engine: str | None = None,
        workers: int = 1,
        max_episode_steps: int | None = None,
        policy: PolicySpec | None = None,
    ) -> EvaluationSettings:
        """The settings that evaluate this run's policies as the run did: its environment,
        episodes, episode cap, discount, engine and architecture (``policy``: given, else the
        config's own, else the MLP of its ``hidden`` and ``activation``). An argument given
        replaces the run's value."""
        needed = [("episodes", episodes)]
        if policy is None and self.policy is None:
            needed += [("hidden", None), ("activation", None)]
        for key, given in needed:
            if given is None and key not in self.entries:
                raise UserError(f"config.json lacks a run setting: {key!r}")
        run = replace(
            self.run,
            episodes=self.run.episodes if episodes is None else episodes,
            engine=engine or self.run.engine,
            max_episode_steps=max_episode_steps or self.run.max_episode_steps,
        )
        return EvaluationSettings.of(run, run.env_id, workers=workers, policy=policy or self.policy)


def read_config(
    entries: dict, names: list[str], policy: PolicySpec | None, policies_env: str | None = None
) -> RunConfig:
    """The checked config of a run folder (:meth:`RunConfig.read`)."""
    return RunConfig.read(entries, names, policy, policies_env)
