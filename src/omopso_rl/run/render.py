"""Videos of a run's policies: the engine's own episodes, drawn by MuJoCo's offscreen renderer.

Episode ``j`` of a rendering with seed ``s`` is episode ``j`` of an evaluation call with seed
``s`` (reset with ``episode_reset_seed(s, j)``, actions from the policy's forward pass, discrete
ones sampled from ``action_generator(s, j)``), stepped by the reference engine's
``run_episode``: its returns are the ones ``evaluate_policies`` gives for the same policy and
seed. Frames come from ``mujoco.Renderer`` with the camera the MO-Gymnasium environment sets
for its own ``render()`` (same pixels), on a headless OpenGL chosen by ``MUJOCO_GL`` when the
renderer opens (:mod:`omopso_rl.core.opengl`). Writing videos needs the ``render`` extra (imageio,
imageio-ffmpeg), imported only where a video is written.
"""

from __future__ import annotations

import json
import math
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from tqdm import tqdm

from ..core.envs import make_env
from ..core.errors import UserError
from ..core.opengl import open_renderer
from ..core.policies import PolicySpec
from ..core.seeding import action_generator, episode_reset_seed
from ..evaluation.gym_engine import run_episode
from .folder import load_run, require_policies
from .held_out import check_objectives

FORMATS = ("mp4", "gif")
CAMERAS = ("env", "track")
DEFAULT_SIZE = (320, 240)
GIF_MAX_FPS = 50.0  # browsers slow down GIF frames shorter than 20 ms
MAX_SIDE = 4096  # pixels, per side of a frame
MAX_EPISODES = 100  # per policy and video

# --- the camera and the frame rate ----------------------------------------------------------------


def env_camera(env, mode: str = "env"):
    """The camera an MO-Gymnasium MuJoCo environment renders with, as an ``MjvCamera``.

    ``mode="env"`` builds the one the environment's ``render()`` uses (Gymnasium's
    ``MujocoRenderer``: a free camera looking at the median geom position from the model's
    extent, then the environment's ``default_camera_config``, or its fixed camera); call it
    after ``reset``, where the environment creates its own. ``mode="track"`` follows the
    body that configuration names (``trackbodyid``, else the first body after the world).
    """
    if mode not in CAMERAS:
        raise UserError(f"camera must be one of {', '.join(CAMERAS)}, not {mode!r}")
    base = env.unwrapped
    settings = getattr(base, "mujoco_renderer", None)
    config = dict(getattr(settings, "default_cam_config", None) or {})
    camera_id = getattr(settings, "camera_id", -1)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.fixedcamid = -1
    camera.lookat[:] = np.median(base.data.geom_xpos, axis=0)
    camera.distance = base.model.stat.extent
    for key, value in config.items():
        if isinstance(value, np.ndarray):
            getattr(camera, key)[:] = value
        else:
            setattr(camera, key, value)
    if mode == "track":
        camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        camera.trackbodyid = int(config.get("trackbodyid", 1) or 1)
    elif camera_id is not None and camera_id != -1:
        camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        camera.fixedcamid = int(camera_id)
    return camera


def env_frame_rate(env) -> float:
    """Frames per second of the environment's own rendering (one frame per step)."""
    fps = env.unwrapped.metadata.get("render_fps")
    if fps:
        return float(fps)
    return 1.0 / float(env.unwrapped.dt)


def frame_stride(env_fps: float, fps: float | None, fmt: str) -> int:
    """Steps per video frame so that the video plays in real time at about ``fps``.

    Default ``fps``: the environment's own frame rate (every step), for GIF at most 50 frames
    per second.
    """
    if fps is not None and fps <= 0:
        raise UserError(f"--fps must be positive, got {fps}")
    target = env_fps if fps is None else float(fps)
    stride = max(1, round(env_fps / target)) if target < env_fps else 1
    if fmt == "gif":
        stride = max(stride, math.ceil(env_fps / GIF_MAX_FPS - 1e-9))
    return stride


# --- which policies ----------------------------------------------------------------------------------


def extreme_indices(front: np.ndarray) -> list[int]:
    """The best policy on each objective (returns are maximised), without repeats."""
    front = np.asarray(front, dtype=float)
    return list(dict.fromkeys(int(np.argmax(front[:, k])) for k in range(front.shape[1])))


def knee_index(front: np.ndarray) -> int:
    """The policy nearest the ideal point once each objective is scaled to [0, 1] on the front."""
    front = np.asarray(front, dtype=float)
    low, high = front.min(axis=0), front.max(axis=0)
    span = np.where(high > low, high - low, 1.0)
    scaled = (front - low) / span
    return int(np.argmin(np.linalg.norm(1.0 - scaled, axis=1)))


def select_policies(front: np.ndarray, which: str) -> list[int]:
    """Indices into ``front`` for ``extremes``, ``knee``, ``all`` or a list such as ``0,3,5``."""
    n = len(front)
    if n == 0:
        raise UserError("the run's front is empty: no policy to render")
    if which == "extremes":
        return extreme_indices(front)
    if which == "knee":
        return [knee_index(front)]
    if which == "all":
        return list(range(n))
    items = [item.split() for item in which.split(",")]  # "0,3,5" or "0 3 5"
    try:
        if not all(items):  # an empty item: "0,,3", a stray comma
            raise ValueError(which)
        indices = [int(v) for item in items for v in item]
    except ValueError:
        raise UserError(
            f"--policies must be extremes, knee, all or indices such as 0,3,5, not {which!r}"
        ) from None
    bad = [i for i in indices if not 0 <= i < n]
    if bad or not indices:
        raise UserError(
            f"policy indices must lie in 0..{n - 1} (the rows of front.csv), got {which!r}"
        )
    return list(dict.fromkeys(indices))


# --- rendering -----------------------------------------------------------------------------------


@dataclass
class Rendering:
    """How a run's policies are rendered."""

    episodes: int = 1
    seed: int = 0
    fmt: str = "mp4"
    size: tuple[int, int] = DEFAULT_SIZE  # (width, height)
    fps: float | None = None  # None: the environment's frame rate
    camera: str = "env"
    max_episode_steps: int | None = None  # None: the run's own cap

    def __post_init__(self) -> None:
        if not 1 <= self.episodes <= MAX_EPISODES:
            raise UserError(f"--episodes must lie in 1..{MAX_EPISODES}, got {self.episodes}")
        if not 0 <= self.seed < 2**63:
            raise UserError(f"--seed must lie in [0, 2**63), got {self.seed}")
        if self.fps is not None and not (math.isfinite(self.fps) and self.fps > 0):
            raise UserError(f"--fps must be a positive number, got {self.fps}")
        if self.fmt not in FORMATS:
            raise UserError(f"--format must be one of {', '.join(FORMATS)}, not {self.fmt!r}")
        if self.camera not in CAMERAS:
            raise UserError(f"--camera must be one of {', '.join(CAMERAS)}, not {self.camera!r}")
        width, height = self.size
        if not (2 <= width <= MAX_SIDE and 2 <= height <= MAX_SIDE):
            raise UserError(
                f"--size must lie between 2x2 and {MAX_SIDE}x{MAX_SIDE}, got {width}x{height}"
            )
        if self.fmt == "mp4" and (width % 2 or height % 2):
            raise UserError(f"an mp4 needs an even width and height, got {width}x{height}")


def parse_size(text: str) -> tuple[int, int]:
    """``"320x240"`` -> ``(320, 240)``."""
    match = re.fullmatch(r"\s*(\d{1,6})\s*[xX]\s*(\d{1,6})\s*", text)
    if not match:
        raise UserError(f"--size must be WIDTHxHEIGHT such as 320x240, not {text!r}")
    width, height = int(match.group(1)), int(match.group(2))
    if not (2 <= width <= MAX_SIDE and 2 <= height <= MAX_SIDE):
        raise UserError(f"--size must lie between 2x2 and {MAX_SIDE}x{MAX_SIDE}, not {text!r}")
    return width, height


def check_video_writer(fmt: str) -> None:
    """Raise a one-line UserError naming the ``render`` extra unless videos of ``fmt`` can be
    written: imageio, and for mp4 imageio-ffmpeg with its ffmpeg program."""
    try:
        import imageio  # noqa: F401

        if fmt == "mp4":
            import imageio_ffmpeg

            imageio_ffmpeg.get_ffmpeg_exe()
    except ImportError as error:
        name = (error.name or "imageio").replace("_", "-")
        raise UserError(
            f"videos need {name}, which is not installed: pip install 'omopso-rl[render]'"
        ) from None
    except RuntimeError as error:  # imageio-ffmpeg without a usable ffmpeg program
        raise UserError(f"videos need ffmpeg: {error}") from None


class VideoWriter:
    """Frames to an mp4 (H.264 through imageio's ffmpeg plugin) or a GIF (Pillow)."""

    def __init__(self, path: Path, fmt: str, fps: float) -> None:
        check_video_writer(fmt)
        import imageio

        self.path, self.fmt, self.fps = path, fmt, fps
        self.frames: list[np.ndarray] = []
        self.count = 0
        self._writer = None
        if fmt == "mp4":
            self._writer = imageio.get_writer(
                path,
                format="FFMPEG",
                fps=fps,
                codec="libx264",
                pixelformat="yuv420p",
                macro_block_size=2,
                quality=7,
                ffmpeg_log_level="error",
            )

    def add(self, frame: np.ndarray) -> None:
        self.count += 1
        if self._writer is not None:
            self._writer.append_data(frame)
        else:
            self.frames.append(frame.copy())

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            return
        import imageio.v3 as iio

        iio.imwrite(
            self.path, np.stack(self.frames), plugin="pillow", duration=1000.0 / self.fps, loop=0
        )


def render_policy(
    env,
    renderer,
    spec,
    weights: np.ndarray,
    rendering: Rendering,
    gamma: float,
    stride: int,
    add_frame: Callable[[np.ndarray], None],
    episode_done: Callable[[int], None] | None = None,
) -> dict:
    """Render episodes ``0 .. rendering.episodes-1`` of one policy; their returns and lengths."""
    layers = spec.unflatten(np.asarray(weights, dtype=np.float64))
    normaliser = spec.normaliser(np.asarray(weights, dtype=np.float64))
    returns, steps, diverged = [], [], []
    camera = None
    for j in range(rendering.episodes):

        def observe(step: int) -> None:
            nonlocal camera
            if camera is None:  # the environment creates its camera at its first render
                camera = env_camera(env, rendering.camera)
            if step % stride == 0:
                renderer.update_scene(env.unwrapped.data, camera=camera)
                add_frame(renderer.render())

        total, n, bad = run_episode(
            env,
            spec,
            layers,
            episode_reset_seed(rendering.seed, j),
            action_generator(rendering.seed, j),
            gamma,
            normaliser,
            observe=observe,
        )
        returns.append([float(v) for v in total])
        steps.append(int(n))
        diverged.append(bool(bad))
        if episode_done is not None:
            episode_done(j)
    return {
        "returns": [float(v) for v in np.mean(returns, axis=0)],
        "episode_returns": returns,
        "steps": steps,
        "diverged": diverged,
    }


def _progress(total: int, enabled: bool, desc: str):
    return tqdm(
        total=total,
        unit="episode",
        file=sys.stderr,
        dynamic_ncols=True,
        disable=not enabled,
        desc=desc,
    )


def render_run(
    run_dir: str | Path,
    out_dir: str | Path,
    policies: str | list[int] = "extremes",
    rendering: Rendering | None = None,
    progress: bool = True,
    labels: dict[int, str] | None = None,
) -> dict:
    """Render policies of a run folder into ``out_dir``; write and return ``index.json``.

    ``policies``: ``extremes``, ``knee``, ``all``, indices as text (``"0,3"``) or a list of
    rows of ``front.csv``. ``labels`` (policy -> text) is copied into the index.
    """
    rendering = rendering or Rendering()
    record = load_run(run_dir)
    spec = require_policies(record, "render")
    check_objectives(record)
    if isinstance(policies, str):
        indices = select_policies(record.front, policies)
    else:
        indices = select_policies(record.front, ",".join(str(int(i)) for i in policies))
    config = record.config
    max_steps = rendering.max_episode_steps or config.get("max_episode_steps")
    gamma = float(config.get("gamma", 1.0))
    width, height = rendering.size
    try:
        env = make_env(record.env_id, max_steps, width=width, height=height)
    except TypeError:  # no width and height: not a MuJoCo environment
        env = None
    model = None if env is None else getattr(env.unwrapped, "model", None)
    if env is None or model is None:
        raise UserError(f"{record.env_id} is not a MuJoCo environment: render draws MuJoCo only")
    expected = PolicySpec.from_spaces(
        env.observation_space, env.action_space, spec.hidden, spec.activation
    )
    if (spec.obs_dim, spec.action_type, spec.action_dim) != (
        expected.obs_dim,
        expected.action_type,
        expected.action_dim,
    ):
        env.close()
        raise UserError(
            f"{run_dir}: its policies ({spec.obs_dim} observations, {spec.action_dim} "
            f"{spec.action_type} actions) do not fit {record.env_id}"
        )
    out_dir = Path(out_dir)
    try:
        renderer = open_renderer(model, width, height)
        out_dir.mkdir(parents=True, exist_ok=True)
        env_fps = env_frame_rate(env)
        stride = frame_stride(env_fps, rendering.fps, rendering.fmt)
        fps = env_fps / stride
        videos = []
        trial = "" if config.get("trial") is None else f" trial {config.get('trial')}"
        desc = f"render {record.env_id} {config.get('algorithm')}{trial}"
        bar = _progress(len(indices) * rendering.episodes, progress, desc)
        try:
            for i in indices:
                name = f"policy_{i:03d}.{rendering.fmt}"
                bar.set_postfix(policy=i, refresh=True)
                writer = VideoWriter(out_dir / name, rendering.fmt, fps)
                try:
                    result = render_policy(
                        env,
                        renderer,
                        record.policy,
                        record.weights[i],
                        rendering,
                        gamma,
                        stride,
                        writer.add,
                        episode_done=lambda _: bar.update(1),
                    )
                finally:
                    writer.close()
                entry = {
                    "policy": i,
                    "file": name,
                    **result,
                    "front": [float(v) for v in record.front[i]],
                    "frames": writer.count,
                }
                if labels and i in labels:
                    entry["label"] = labels[i]
                videos.append(entry)
        finally:
            bar.close()
            renderer.close()
    finally:
        env.close()
    index = {
        "run": str(run_dir),
        "env_id": record.env_id,
        "algorithm": config.get("algorithm"),
        "trial": config.get("trial"),
        "objective_names": list(record.objective_names),
        "seed": rendering.seed,
        "episodes": rendering.episodes,
        "max_episode_steps": max_steps,
        "gamma": gamma,
        "format": rendering.fmt,
        "size": [width, height],
        "fps": fps,
        "steps_per_frame": stride,
        "camera": rendering.camera,
        "videos": videos,
    }
    (out_dir / "index.json").write_text(json.dumps(index, indent=2) + "\n", encoding="utf-8")
    return index
