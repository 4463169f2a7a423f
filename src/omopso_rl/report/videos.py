"""Videos for the report: the extremes and the knee of each algorithm's best trial."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..analysis.summary import order_algorithms
from ..core.errors import UserError
from ..run.render import Rendering, knee_index, render_run
from .loading import RunResult, Warn, safe_name, warn_stderr

# Short clips that play in real time in a browser: one episode, 320x240, about 25 fps. The seed
# is the run's held-out seed where it has one (see episode_seed).
REPORT_RENDERING = Rendering(episodes=1, seed=0, fmt="mp4", size=(320, 240), fps=25.0)


def video_roles(
    front: np.ndarray, names: list[str], policies: np.ndarray | None = None
) -> dict[int, list[str]]:
    """policy -> why it has a video: ``best <objective>`` for each extreme, ``knee``.

    ``policies``: the row of ``front.csv`` behind each point of ``front`` (default: the same).
    """
    front = np.asarray(front, dtype=float)
    rows = np.arange(len(front)) if policies is None else np.asarray(policies)
    roles: dict[int, list[str]] = {}
    for k, name in enumerate(names):
        roles.setdefault(int(rows[np.argmax(front[:, k])]), []).append(f"best {name}")
    roles.setdefault(int(rows[knee_index(front)]), []).append("knee")
    return roles


def episode_seed(run: RunResult, default: int) -> int:
    """The seed of the run's held-out episodes where it has them (the video is the first of
    the episodes behind its held-out returns), else ``default``."""
    if run.held_out is None:
        return default
    config = json.loads((Path(run.path) / "config.json").read_text())
    seed = (config.get("held_out") or {}).get("seed")
    return default if seed is None else int(seed)


def render_videos(
    out_dir: Path,
    runs: list[RunResult],
    best: dict,
    policies: dict,
    objective_names: dict[str, list[str]],
    rendering: Rendering = REPORT_RENDERING,
    progress: bool = True,
    warn: Warn = warn_stderr,
) -> dict:
    """Render ``videos/<env>/<algorithm>_trial<t>/`` for each best trial; describe them.

    ``best``: env -> algorithm -> (trial, final set); ``policies``: env -> algorithm -> the
    row of ``front.csv`` behind each point of that final set.

    Returns env -> algorithm -> {"trial", "index" (index.json, relative to ``out_dir``),
    "videos": {policy (str): {"file", "roles", "returns", "steps", "seconds",
    "max_episode_steps"}}} (``seconds``: how long the clip plays).
    """
    by_key = {(r.env, r.algorithm, r.trial): r for r in runs}
    written: dict = {}
    for env in sorted(best):
        for algorithm in order_algorithms(best[env]):
            trial, front = best[env][algorithm]
            if not len(front) or not np.all(np.isfinite(front)):
                continue
            roles = video_roles(front, objective_names[env], policies[env][algorithm])
            folder = Path("videos") / safe_name(env) / safe_name(f"{algorithm}_trial{trial}")
            labels = {i: ", ".join(r) for i, r in roles.items()}
            run = by_key[(env, algorithm, trial)]
            try:
                index = render_run(
                    run.path,
                    out_dir / folder,
                    sorted(roles),
                    replace(rendering, seed=episode_seed(run, rendering.seed)),
                    progress=progress,
                    labels=labels,
                )
            except UserError as error:  # this run only (OpenGL was checked before)
                warn(f"no videos of {run.path}: {error}")
                continue
            written.setdefault(env, {})[algorithm] = {
                "trial": trial,
                "index": str(folder / "index.json"),
                "videos": {
                    str(v["policy"]): {
                        "file": str(folder / v["file"]),
                        "roles": roles[v["policy"]],
                        "returns": v["returns"],
                        "steps": v["steps"],
                        "seconds": v["frames"] / index["fps"] if index.get("fps") else None,
                        "max_episode_steps": index.get("max_episode_steps"),
                    }
                    for v in index["videos"]
                },
            }
    return written
