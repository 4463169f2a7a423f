"""OMOPSO-RL+'s ablation and tuning screen on MuJoCo environments, at the bench study's budgets.

Each configuration of OMOPSO runs on each environment for several seeds (seeds 1000 and up, not
the bench study's) with the budgets of ``studies/bench.toml`` (swarm 20, 20 generations after the
initial swarm, 3 episodes of at most 200 steps); every final set is re-evaluated on 10 held-out
episodes, and its HV is taken on those returns, normalised with the bounds of every final set of
that environment (reference point 1.1, as the report does). The configurations: the paper's
variant, the paper's with each addition of OMOPSO-RL+ alone, OMOPSO-RL+ and OMOPSO-RL+ without
each addition it keeps. ``--set tuning`` is the screen that chose OMOPSO-RL+'s velocity rule
(docs/algorithm.md): the paper's variant, the first preset (SMPSO's coefficient range held all
run), that preset with the paper's mutation probability or with re-evaluation, and OMOPSO-RL+
(the range falling to the paper's coefficients); it also holds OMOPSO-RL+ with smaller initial
weights (``plus+init0.1``, ``plus+init-spread``: ``initial_scale``, rejected by that screen)::

    python benchmarks/omopso_plus_mujoco.py --out results/ablation [--seeds 5] [--jobs 2]
        [--envs mo-hopper-v5 mo-walker2d-v5 mo-halfcheetah-v5 mo-swimmer-v5] [--set tuning]
        [--generations 40]

``--generations`` changes only the number of generations (the other budgets stay the bench
study's), to see how the configurations' order changes with the length of the run.

Runs are cached under ``--out`` (one file per run, named by configuration label, seed and a
hash of the options, so a changed configuration is never read from an old file), so a stopped
benchmark resumes. The table
gives the mean HV per environment, with ``+`` / ``-`` where a configuration is significantly
better / worse than the paper's variant (two-sided Wilcoxon rank-sum, α = 0.05), and each
configuration's mean rank over the environments.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from scipy.stats import mannwhitneyu, rankdata

from omopso_rl.algorithms.omopso.algorithm import PLUS_ADDITIONS, PLUS_KEPT, OMOPSOParameters
from omopso_rl.analysis.indicators import (
    bounded_hypervolume,
    diverged_rows,
    hv_bounds,
    non_dominated_points,
)

BUDGET = {"pop_size": 20, "generations": 20, "episodes": 3, "max_episode_steps": 200}
HELD_OUT_EPISODES = 10
ENVIRONMENTS = ("mo-hopper-v5", "mo-walker2d-v5", "mo-halfcheetah-v5", "mo-swimmer-v5")
PAPER = OMOPSOParameters()


# The first OMOPSO-RL+ preset: SMPSO's coefficient range (1.5, 2.5) held for the whole run.
FIRST_PRESET = {"variant": "plus", "acceleration_end": (1.5, 2.5)}


def tuning_configurations() -> dict[str, dict]:
    """label -> OMOPSO options of the screen behind OMOPSO-RL+'s velocity rule."""
    return {
        "paper": {"variant": "paper"},
        "first": FIRST_PRESET,
        "first+pm0.1": {**FIRST_PRESET, "mutation_probability": 0.1, "distribution_index": 15.0},
        "first+reevaluation": {**FIRST_PRESET, **PLUS_ADDITIONS["reevaluation"]},
        "plus": {"variant": "plus"},
        "plus+init0.1": {"variant": "plus", "initial_scale": (0.1, 0.1)},
        "plus+init-spread": {"variant": "plus", "initial_scale": (0.01, 1.0)},
    }


def configurations() -> dict[str, dict]:
    """label -> OMOPSO options of the ablation."""
    configs: dict[str, dict] = {"paper": {"variant": "paper"}}
    for name, options in PLUS_ADDITIONS.items():
        configs[f"+{name}"] = {"variant": "paper", **options}
    configs["plus"] = {"variant": "plus"}
    for name in PLUS_KEPT:
        off = {key: getattr(PAPER, key) for key in PLUS_ADDITIONS[name]}
        configs[f"plus-{name}"] = {"variant": "plus", **off}
    return configs


def _option(value):
    """An option as a study file would give it: pairs as lists, an unbounded capacity as 1e9
    (options are finite numbers; no archive reaches that size)."""
    if isinstance(value, tuple):
        return list(value)
    return 1e9 if value == float("inf") else value


def run_path(out: str, env_id: str, label: str, options: dict, seed: int, generations: int) -> Path:
    """The cache file of one run: its label, seed and a hash of its options (and of its
    generations where they are not the bench study's)."""
    hashed = {k: _option(v) for k, v in options.items()}
    if generations != BUDGET["generations"]:
        hashed["generations"] = generations
    text = json.dumps(hashed, sort_keys=True)
    digest = hashlib.sha256(text.encode()).hexdigest()[:10]
    return Path(out) / f"{env_id}__{label}__{seed}__{digest}.json"


def one_run(job: tuple[str, str, dict, int, str, int]) -> str:
    env_id, label, options, seed, out, generations = job
    path = run_path(out, env_id, label, options, seed, generations)
    if path.exists():
        return str(path)
    from omopso_rl.run.runner import RunSpec, run

    spec = RunSpec(
        env_id=env_id,
        algorithm="omopso",
        seed=seed,
        workers=1,
        held_out_episodes=HELD_OUT_EPISODES,
        algorithm_options={k: _option(v) for k, v in options.items()},
        **{**BUDGET, "generations": generations},
    )
    record = run(spec)
    held = np.asarray(record.held_out, dtype=float)
    held = held[~diverged_rows(held, HELD_OUT_EPISODES)]
    data = {
        "held_out_front": non_dominated_points(held).tolist(),
        "steps": int(record.history["steps"][-1]),
    }
    temporary = path.with_suffix(".tmp")
    temporary.write_text(json.dumps(data))
    os.replace(temporary, path)
    return str(path)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="folder of cached runs")
    parser.add_argument("--envs", nargs="+", default=list(ENVIRONMENTS))
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--configs", nargs="+", help="labels to run (default: all)")
    parser.add_argument("--jobs", type=int, default=os.cpu_count())
    parser.add_argument("--set", choices=("ablation", "tuning"), default="ablation")
    parser.add_argument(
        "--generations",
        type=int,
        default=BUDGET["generations"],
        help="generations after the initial swarm (default: the bench study's)",
    )
    args = parser.parse_args()
    configs = configurations() if args.set == "ablation" else tuning_configurations()
    labels = args.configs or list(configs)
    unknown = sorted(set(labels) - set(configs))
    if unknown:
        parser.error(f"unknown configurations {unknown}; known: {', '.join(configs)}")
    Path(args.out).mkdir(parents=True, exist_ok=True)
    seeds = range(1000, 1000 + args.seeds)
    jobs = [
        (e, label, configs[label], s, args.out, args.generations)
        for s in seeds
        for e in args.envs
        for label in labels
    ]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        list(pool.map(one_run, jobs))

    hv: dict[str, dict[str, list[float]]] = {}
    for env_id in args.envs:
        fronts = {
            (label, s): np.array(
                json.loads(
                    run_path(
                        args.out, env_id, label, configs[label], s, args.generations
                    ).read_text()
                )["held_out_front"]
            )
            for label in labels
            for s in seeds
        }
        bounds = hv_bounds(f for f in fronts.values() if f.size)
        for (label, _), front in fronts.items():
            value = bounded_hypervolume(front, bounds) if front.size else 0.0
            hv.setdefault(env_id, {}).setdefault(label, []).append(value)

    print(
        f"held-out HV (bounds, r = 1.1), mean of {args.seeds} seeds; +/-: significantly "
        "better/worse than the paper's variant (rank-sum, alpha 0.05)"
    )
    print(
        f"{'configuration':22}"
        + "".join(f"{e.removeprefix('mo-')[:14]:>15}" for e in args.envs)
        + f"{'mean rank':>11}"
    )
    means = np.array([[np.mean(hv[e][label]) for e in args.envs] for label in labels])
    ranks = np.mean([rankdata(-means[:, j]) for j in range(len(args.envs))], axis=0)
    for i, label in enumerate(labels):
        cells = ""
        for env_id in args.envs:
            mine, paper = hv[env_id][label], hv[env_id].get("paper")
            mark = " "
            if paper is not None and label != "paper" and len(mine) > 1:
                p = mannwhitneyu(mine, paper).pvalue
                mark = ("+" if np.mean(mine) > np.mean(paper) else "-") if p < 0.05 else " "
            cells += f"{np.mean(mine):14.3f}{mark}"
        print(f"{label:22}{cells}{ranks[i]:11.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
