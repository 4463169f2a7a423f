"""``omopso-rl render``: videos of a run folder's policies."""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

from ..run.outputs import VIDEO_FOLDER, check_output, writing
from ..run.render import Rendering, render_run
from .common import folder_path, frame_size, non_negative_int, positive_float, positive_int

HELP = "render policies of a run folder as videos"
DESCRIPTION = (
    "Render policies of RUN_DIR as videos in OUT, with OUT/index.json (policy, "
    "returns, file). Each episode is the one the evaluation engine runs for --seed, so its "
    "returns equal omopso-rl evaluate's. Headless: needs OpenGL through Mesa "
    "(MUJOCO_GL=egl, the default, or osmesa; see docs/render.md)."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "run_dir", type=folder_path, metavar="RUN_DIR", help="a folder written by omopso-rl run"
    )
    parser.add_argument("--out", required=True, help="folder to write the videos into (required)")
    parser.add_argument(
        "--policies",
        default="extremes",
        help="extremes (the best on each objective, default), knee, all, or rows of front.csv "
        "such as 0,3,5",
    )
    parser.add_argument(
        "--episodes",
        type=positive_int,
        default=1,
        help="episodes per policy (default: %(default)s)",
    )
    parser.add_argument(
        "--seed",
        type=non_negative_int,
        default=0,
        help="seed of the episodes (default: %(default)s)",
    )
    parser.add_argument(
        "--format",
        choices=("mp4", "gif"),
        default="mp4",
        help="video format (default: %(default)s)",
    )
    parser.add_argument(
        "--size", type=frame_size, default=(320, 240), help="WIDTHxHEIGHT (default: 320x240)"
    )
    parser.add_argument(
        "--fps",
        type=positive_float,
        default=None,
        help="frame rate; the video keeps real time by drawing every k-th step (default: the "
        "environment's own frame rate, at most 50 for GIF)",
    )
    parser.add_argument(
        "--camera",
        choices=("env", "track"),
        default="env",
        help="env: the environment's own camera (default); track: follow the body",
    )
    parser.add_argument(
        "--max-episode-steps",
        type=positive_int,
        default=None,
        help="cap every episode at N steps (default: the run's own cap)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar (default: shown)")
    parser.add_argument(
        "--force",
        action="store_true",
        help="replace an existing video folder (only a folder this command wrote)",
    )


def run(args: argparse.Namespace) -> int:
    rendering = Rendering(
        episodes=args.episodes,
        seed=args.seed,
        fmt=args.format,
        size=args.size,
        fps=args.fps,
        camera=args.camera,
        max_episode_steps=args.max_episode_steps,
    )
    out = check_output(args.out, VIDEO_FOLDER, args.force)
    with writing(out):
        # rendered beside the destination, put in its place once every video is written
        out.parent.mkdir(parents=True, exist_ok=True)
        partial = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=out.parent))
        try:
            index = render_run(
                args.run_dir, partial, args.policies, rendering, progress=not args.quiet
            )
            if out.exists():
                shutil.rmtree(out)
            partial.rename(out)
        except BaseException:
            shutil.rmtree(partial, ignore_errors=True)
            raise
    names = index["objective_names"]
    width = max(12, *(len(n) + 2 for n in names))
    print("policy".rjust(8) + "".join(n.rjust(width) for n in names) + "  file")
    for video in index["videos"]:
        returns = "".join(f"{v:{width}.3f}" for v in video["returns"])
        print(str(video["policy"]).rjust(8) + returns + f"  {out / video['file']}")
    seconds = [v["frames"] / index["fps"] for v in index["videos"] if index["fps"]]
    length = f", {min(seconds):.2f} to {max(seconds):.2f} s long" if seconds else ""
    print(
        f"{len(index['videos'])} videos (frame rate {index['fps']:g} per second of video, "
        f"played in real time{length}), episodes of seed {index['seed']}: {out / 'index.json'}"
    )
    return 0
