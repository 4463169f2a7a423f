"""Frames per second of ``omopso-rl render`` on the CPU, against MO-Gymnasium's own ``render()``.

For each environment, one random policy (weights uniform in [-1, 1], a 4-4-4 network) runs
one seeded episode of ``--steps`` steps, a frame after the reset and after every step, at
``--size`` (320x240 by default):

(a) through ``omopso_rl.run.render`` (``mujoco.Renderer`` with the environment's camera);
(b) through the environment's own ``env.render()`` (Gymnasium's ``MujocoRenderer``), the
    baseline, in the same run;
(c) with no frames at all, to show what the episode itself costs.

Both draw the same pixels (checked). Wall time and the process's CPU time (every thread, so
Mesa's llvmpipe threads count) are printed; the ratio is (a) over (b). Usage::

    MUJOCO_GL=egl python benchmarks/render_speed.py [--envs mo-hopper-v5 ...] [--steps 200]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from omopso_rl.core.envs import describe, make_env
from omopso_rl.core.policies import PolicySpec
from omopso_rl.core.seeding import action_generator, episode_reset_seed
from omopso_rl.evaluation.gym_engine import run_episode
from omopso_rl.run.render import env_camera, open_renderer, parse_size, use_headless_gl

ENVIRONMENTS = ("mo-swimmer-v5", "mo-halfcheetah-v5", "mo-hopper-v5", "mo-walker2d-v5")


def timed(function) -> tuple[float, float]:
    """(wall seconds, CPU seconds of the process) of ``function()``."""
    wall, cpu = time.perf_counter(), time.process_time()
    function()
    return time.perf_counter() - wall, time.process_time() - cpu


def measure(env_id: str, steps: int, width: int, height: int, seed: int = 0) -> dict:
    observation_space, action_space, _ = describe(env_id)
    spec = PolicySpec.from_spaces(observation_space, action_space, (4, 4, 4))
    layers = spec.unflatten(np.random.default_rng(seed).uniform(-1, 1, spec.n_weights))

    def episode(env, observe=None) -> int:
        _, n, _ = run_episode(
            env,
            spec,
            layers,
            episode_reset_seed(seed, 0),
            action_generator(seed, 0),
            1.0,
            observe=observe,
        )
        return n

    ours: list[np.ndarray] = []
    env = make_env(env_id, steps, width=width, height=height)
    renderer = open_renderer(env.unwrapped.model, width, height)
    camera = None

    def draw(step: int) -> None:
        nonlocal camera
        camera = camera or env_camera(env)
        renderer.update_scene(env.unwrapped.data, camera=camera)
        ours.append(renderer.render())

    draw_wall, draw_cpu = timed(lambda: episode(env, draw))
    bare_wall, bare_cpu = timed(lambda: episode(env))
    renderer.close()
    env.close()

    theirs: list[np.ndarray] = []
    own = make_env(env_id, steps, render_mode="rgb_array", width=width, height=height)
    gym_wall, gym_cpu = timed(lambda: episode(own, lambda step: theirs.append(own.render())))
    own.close()
    same = len(ours) == len(theirs) and all(
        np.array_equal(a, b) for a, b in zip(ours, theirs, strict=True)
    )
    if not same:
        raise AssertionError(f"{env_id}: the two renderers drew different frames")
    frames = len(ours)
    return {
        "env": env_id,
        "frames": frames,
        "fps": frames / draw_wall,
        "cpu_ms": 1000 * draw_cpu / frames,
        "gym_fps": frames / gym_wall,
        "gym_cpu_ms": 1000 * gym_cpu / frames,
        "bare_fps": frames / bare_wall,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--envs", nargs="+", default=list(ENVIRONMENTS))
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--size", default="320x240")
    args = parser.parse_args()
    width, height = parse_size(args.size)
    backend = use_headless_gl()
    print(f"MUJOCO_GL={backend}, {width}x{height}, {args.steps} steps, {os.cpu_count()} cores")
    header = ("environment", "frames", "fps", "CPU ms/frame", "env.render fps", "ratio")
    print(f"{header[0]:<20}" + "".join(f"{h:>16}" for h in header[1:]) + f"{'steps/s bare':>16}")
    for env_id in args.envs:
        r = measure(env_id, args.steps, width, height)
        print(
            f"{r['env']:<20}{r['frames']:>16}{r['fps']:>16.1f}{r['cpu_ms']:>16.1f}"
            f"{r['gym_fps']:>16.1f}{r['fps'] / r['gym_fps']:>16.2f}{r['bare_fps']:>16.0f}"
        )


if __name__ == "__main__":
    main()
