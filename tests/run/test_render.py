"""``omopso-rl render`` on real MuJoCo environments: real frames, and the engine's own episodes.

Episodes are capped at a few steps and frames are small, so every test stays short.
"""

import csv
import json
import os
import re
import subprocess
import sys

import gymnasium as gym
import imageio
import imageio.v3 as iio
import numpy as np
import pytest

from omopso_rl.analysis.indicators import non_dominated_points
from omopso_rl.cli import main
from omopso_rl.core.envs import describe, make_env
from omopso_rl.core.errors import UserError
from omopso_rl.core.policies import PolicySpec
from omopso_rl.evaluation import evaluate_policies
from omopso_rl.report import build_report
from omopso_rl.report.interactive import front_figure
from omopso_rl.report.videos import video_roles
from omopso_rl.run.folder import HISTORY_COLUMNS, RunRecord, write_run
from omopso_rl.run.held_out import add_held_out
from omopso_rl.run.render import (
    Rendering,
    env_camera,
    frame_stride,
    knee_index,
    open_renderer,
    parse_size,
    render_run,
    select_policies,
)

pytestmark = pytest.mark.slow  # draws real frames headless

STEPS = 12  # episode cap of the test run
# Rows of front.csv: policy 1 is best on "forward", 2 on "jump", 0 on "energy"; policy 3 is
# nearest the ideal point once the front is scaled to [0, 1] per objective.
FRONT = np.array(
    [[0.0, 0.0, 10.0], [10.0, 1.0, 0.0], [1.0, 10.0, 1.0], [8.0, 8.0, 7.0]], dtype=float
)


def write_real_run(
    root, env_id="mo-hopper-v5", front=FRONT, seed=0, algorithm="omopso", trial=0, spec_env=None
):
    """A run folder whose policies are random weights of the environment's real architecture
    (or of ``spec_env``'s, to make policies that do not fit)."""
    _, _, m = describe(env_id)
    observation_space, action_space, _ = describe(spec_env or env_id)
    spec = PolicySpec.from_spaces(observation_space, action_space, (4, 4))
    weights = np.random.default_rng(seed).uniform(-1, 1, (len(front), spec.n_weights))
    history = {c: np.array([0]) for c in HISTORY_COLUMNS}
    config = {
        "env_id": env_id,
        "algorithm": algorithm,
        "seed": seed,
        "trial": trial,
        "max_episode_steps": STEPS,
        "gamma": 1.0,
        "episodes": 2,
        "hidden": list(spec.hidden),
        "activation": spec.activation,
        "evaluation_calls": 1,
    }
    record = RunRecord(
        config=config,
        objective_names=[f"r{i}" for i in range(m)] if m != 3 else ["forward", "jump", "energy"],
        front=np.asarray(front[:, :m], dtype=float),
        weights=weights,
        policy=spec,
        history=history,
        history_fronts={0: np.asarray(front[:, :m], dtype=float)},
    )
    return write_run(root / "runs" / env_id / algorithm / f"trial_{trial:02d}", record), spec


@pytest.fixture(scope="module")
def hopper_run(tmp_path_factory):
    return write_real_run(tmp_path_factory.mktemp("render"))


@pytest.mark.parametrize("env_id", ["mo-hopper-v5", "mo-halfcheetah-v5"])
def test_a_frame_is_the_environments_own_render_and_not_blank(env_id):
    width, height = 64, 48
    env = make_env(env_id, width=width, height=height)
    env.reset(seed=11)
    renderer = open_renderer(env.unwrapped.model, width, height)
    renderer.update_scene(env.unwrapped.data, camera=env_camera(env))
    frame = renderer.render()
    renderer.close()
    env.close()
    reference_env = gym.make(env_id, render_mode="rgb_array", width=width, height=height)
    reference_env.reset(seed=11)
    expected = reference_env.render()  # MO-Gymnasium's own renderer and camera
    reference_env.close()
    assert frame.shape == (height, width, 3) and frame.dtype == np.uint8
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 20  # not one colour
    np.testing.assert_array_equal(frame, expected)


def test_rendered_episodes_are_the_engines_episodes(hopper_run, tmp_path):
    run, spec = hopper_run
    rendering = Rendering(episodes=2, seed=5, size=(32, 24))
    index = render_run(run, tmp_path / "videos", "all", rendering, progress=False)
    assert [v["policy"] for v in index["videos"]] == [0, 1, 2, 3]
    weights = np.load(run / "policies.npz")["weights"]
    options = dict(episodes=2, seed=5, max_episode_steps=STEPS, hidden=spec.hidden)
    fast = evaluate_policies("mo-hopper-v5", weights, **options)
    gym_engine = evaluate_policies("mo-hopper-v5", weights, engine="gym", **options)
    rendered = np.array([v["returns"] for v in index["videos"]])
    np.testing.assert_array_equal(rendered, gym_engine)
    np.testing.assert_allclose(rendered, fast, rtol=1e-6, atol=0)
    assert json.loads((tmp_path / "videos" / "index.json").read_text()) == index
    assert index["fps"] == 125.0 and index["steps_per_frame"] == 1
    for video in index["videos"]:
        assert len(video["episode_returns"]) == 2 and all(1 <= s <= STEPS for s in video["steps"])
        np.testing.assert_allclose(np.mean(video["episode_returns"], axis=0), video["returns"])
        frames = iio.imread(tmp_path / "videos" / video["file"], plugin="FFMPEG", index=None)
        assert len(frames) == video["frames"] == sum(s + 1 for s in video["steps"])
        assert frames.shape[1:] == (24, 32, 3)
        assert len(np.unique(frames[0].reshape(-1, 3), axis=0)) > 10
    reader = imageio.get_reader(tmp_path / "videos" / "policy_000.mp4", format="FFMPEG")
    assert reader.get_meta_data()["fps"] == pytest.approx(125.0)
    reader.close()


def test_render_command_gif_knee_and_frame_rate(hopper_run, tmp_path, capsys):
    run, _ = hopper_run
    out = tmp_path / "gif"
    argv = ["render", str(run), "--out", str(out), "--policies", "knee", "--format", "gif"]
    argv += ["--size", "32x24", "--fps", "25", "--seed", "3", "--quiet"]
    assert main(argv) == 0
    index = json.loads((out / "index.json").read_text())
    (video,) = index["videos"]
    assert video["policy"] == 3 and video["file"] == "policy_003.gif"
    assert index["steps_per_frame"] == 5 and index["fps"] == 25.0  # hopper runs at 125 fps
    frames = iio.imread(out / "policy_003.gif", index=None)
    assert len(frames) == video["frames"] == video["steps"][0] // 5 + 1
    assert iio.immeta(out / "policy_003.gif")["duration"] == 40
    expected = evaluate_policies(
        "mo-hopper-v5",
        np.load(run / "policies.npz")["weights"][3:4],
        episodes=1,
        seed=3,
        max_episode_steps=STEPS,
        hidden=(4, 4),
    )
    np.testing.assert_allclose(video["returns"], expected[0], rtol=1e-6)
    printed = capsys.readouterr().out
    assert "policy_003.gif" in printed and f"{video['returns'][0]:.3f}" in printed
    assert main(argv) == 2  # the folder is now occupied
    assert "--force" in capsys.readouterr().err
    again = [*argv, "--force", "--policies", "1"]  # replaces the folder render wrote, whole
    assert main(again) == 0
    assert {p.name for p in out.iterdir()} == {"index.json", "policy_001.gif"}
    (out / "notes.txt").write_text("mine")  # no longer only what render wrote
    assert main(again) == 2 and (out / "notes.txt").read_text() == "mine"
    assert "not a video folder" in capsys.readouterr().err


def test_policy_choice_and_bad_options(hopper_run, tmp_path, capsys):
    assert select_policies(FRONT, "extremes") == [1, 2, 0]
    assert select_policies(FRONT, "knee") == [3] == [knee_index(FRONT)]
    assert select_policies(FRONT, "all") == [0, 1, 2, 3]
    assert select_policies(FRONT, "3, 0,3") == [3, 0]
    assert select_policies(np.array([[1.0, 2.0], [2.0, 1.0], [1.5, 1.5]]), "knee") == [2]
    for bad in ("4", "-1", "middle", ""):
        with pytest.raises(UserError):
            select_policies(FRONT, bad)
    with pytest.raises(UserError, match="empty"):
        select_policies(np.empty((0, 2)), "all")
    assert parse_size("320x240") == (320, 240)
    for bad in ("320", "axb", "320x"):
        with pytest.raises(UserError):
            parse_size(bad)
    with pytest.raises(UserError, match="even"):
        Rendering(size=(33, 24))
    assert frame_stride(125.0, None, "mp4") == 1 and frame_stride(125.0, None, "gif") == 3
    assert frame_stride(20.0, 60.0, "mp4") == 1
    run, _ = hopper_run
    for argv in (
        ["--policies", "9"],
        ["--size", "big"],
        ["--size", "5000x20"],
        ["--format", "gif", "--fps", "0"],
        ["--episodes", "1000"],
    ):
        try:
            code = main(["render", str(run), "--out", str(tmp_path / "x"), "--quiet", *argv])
        except SystemExit as exit_:  # argparse's own errors
            code = exit_.code
        assert code == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("omopso-rl") and "error:" in err and "\n" not in err
    assert not (tmp_path / "x").exists() or not any((tmp_path / "x").iterdir())


def without_opengl(*args):
    """The program where EGL finds no driver, as on a machine without Mesa's EGL vendor."""
    env = dict(os.environ, MUJOCO_GL="egl", __EGL_VENDOR_LIBRARY_FILENAMES="/nonexistent.json")
    return subprocess.run(
        [sys.executable, "-m", "omopso_rl", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )


def test_without_opengl_render_fails_in_one_line_and_report_still_works(hopper_run, tmp_path):
    run, _ = hopper_run
    result = without_opengl("render", run, "--out", tmp_path / "videos", "--quiet")
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "libegl1" in lines[0] and "apt-get install" in lines[0], lines
    report = ["report", run.parents[3], "--out", tmp_path / "report", "--returns", "training"]
    result = without_opengl(*report, "--videos")
    assert result.returncode == 2 and "libegl1" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "report").exists()
    result = without_opengl(*report)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "report" / "index.html").is_file()


def test_a_missing_opengl_library_is_set_aside_for_everything_but_render(hopper_run, tmp_path):
    """MUJOCO_GL naming a library the machine lacks would make MuJoCo fail at import."""
    run, _ = hopper_run
    env = dict(os.environ, MUJOCO_GL="osmesa")
    code = "import ctypes.util, sys; sys.exit(0 if ctypes.util.find_library('OSMesa') else 1)"
    if subprocess.run([sys.executable, "-c", code], env=env).returncode == 0:
        pytest.skip("OSMesa is installed here")
    command = [sys.executable, "-m", "omopso_rl"]
    result = subprocess.run(
        [*command, "evaluate", run, "--episodes", "1", "--workers", "1"],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    result = subprocess.run(
        [*command, "render", run, "--out", tmp_path / "v", "--quiet"],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0 and "libosmesa6" in result.stderr


@pytest.fixture(scope="module")
def video_report(tmp_path_factory):
    """A report on held-out returns (the default) of real runs, with videos."""
    root = tmp_path_factory.mktemp("study")
    paths = [
        write_real_run(root, "mo-swimmer-v5", FRONT, seed=seed, algorithm=algorithm)[0]
        for algorithm, seed in (("omopso", 0), ("nsga2", 1))
    ]
    paths.append(write_real_run(root, "mo-hopper-v5", FRONT, seed=2)[0])
    for path in paths:
        add_held_out(path, episodes=2)
    out = tmp_path_factory.mktemp("report") / "report"
    rendering = Rendering(episodes=1, seed=0, size=(32, 24), fps=25.0)
    summary = build_report(root, out, warn=print, videos=True, video_rendering=rendering)
    return out, summary, {(p.parts[-3], p.parts[-2]): p for p in paths}


def test_video_roles_name_the_rows_of_front_csv():
    roles = video_roles(FRONT, ["f", "j", "e"], policies=np.array([5, 6, 7, 9]))
    assert roles == {6: ["best f"], 7: ["best j"], 5: ["best e"], 9: ["knee"]}


def test_report_videos_are_the_extremes_and_knee_of_each_best_trial(video_report):
    out, summary, paths = video_report
    videos = summary["videos"]
    assert summary["returns"] == "held-out"
    assert set(videos) == {"mo-swimmer-v5", "mo-hopper-v5"}
    assert set(videos["mo-swimmer-v5"]) == {"omopso", "nsga2"}
    for env, per in videos.items():
        for algorithm, entry in per.items():
            path = paths[(env, algorithm)]
            held_out = np.array(list(csv.reader(open(path / "held_out.csv")))[1:], dtype=float)
            final = non_dominated_points(held_out)
            names = summary["reference_fronts"][env]["objective_names"]
            expected = {}
            for k, name in enumerate(names):  # the best held-out return on each objective
                best = final[np.argmax(final[:, k])]
                row = int(np.flatnonzero((held_out == best).all(axis=1))[0])
                expected.setdefault(str(row), []).append(f"best {name}")
            knee = final[knee_index(final)]
            row = int(np.flatnonzero((held_out == knee).all(axis=1))[0])
            expected.setdefault(str(row), []).append("knee")
            assert {p: v["roles"] for p, v in entry["videos"].items()} == expected
            index = json.loads((out / entry["index"]).read_text())
            seed = json.loads((path / "config.json").read_text())["held_out"]["seed"]
            assert index["size"] == [32, 24] and index["seed"] == seed  # a held-out episode
            weights = np.load(path / "policies.npz")["weights"]
            for policy, video in entry["videos"].items():
                assert (out / video["file"]).stat().st_size > 500
                (row,) = [v for v in index["videos"] if v["policy"] == int(policy)]
                assert row["returns"] == video["returns"] and row["label"]
                engine = evaluate_policies(
                    env,
                    weights[int(policy)],
                    episodes=1,
                    seed=seed,
                    max_episode_steps=STEPS,
                    hidden=(4, 4),
                )
                np.testing.assert_allclose(video["returns"], engine[0], rtol=1e-6)


def test_report_page_is_interactive_offline_and_links_the_videos(video_report):
    out, summary, _ = video_report
    page = (out / "index.html").read_text()
    scripts = re.findall(r"<script[^>]*\bsrc=['\"]([^'\"]+)['\"]", page)
    assert scripts == ["plotly.min.js"] and (out / "plotly.min.js").stat().st_size > 1_000_000
    assert "cdn" not in page.lower() and "https://" not in page.split("<body>")[0]
    for env in summary["environments"]:
        assert f"front-{env}" in page and f"video-{env}" in page
        for entry in summary["videos"][env].values():
            for video in entry["videos"].values():
                assert f'"{video["file"]}"' in page.replace("\\u002f", "/")  # customdata
    assert page.count("plotly_click") == 2
    assert '"type":"splom"' not in page.replace(" ", "")  # SVG panels: no WebGL needed
    assert page.count("plotly_selected") == 1  # the 3-objective panels are linked
    assert page.count("function omopsoPlay") == 1 and "data-empty=" in page


def test_interactive_front_hover_data_and_the_panels_of_three_objectives():
    reference = FRONT[1:]
    videos = {
        "omopso": {"videos": {"3": {"file": "v/k.mp4", "returns": [1, 2], "roles": ["knee"]}}}
    }
    figure = front_figure(
        "t", {"omopso": ("2", FRONT[:, :2])}, reference[:, :2], ["a", "b"], videos
    )
    reference_trace, omopso = figure.data
    assert reference_trace.hoverinfo == "skip" and omopso.type == "scatter"
    assert [row[:3] for row in omopso.customdata] == [["OMOPSO-RL", "2", i] for i in range(4)]
    assert omopso.customdata[1][3] == "a = 10.00<br>b = 1.00"  # 4 digits of the largest
    assert "held-out mean returns" in omopso.hovertemplate
    assert [row[4] for row in omopso.customdata] == ["", "", "", "v/k.mp4"]
    assert "knee" in omopso.customdata[3][6] and list(omopso.marker.size) == [8, 8, 8, 12]
    assert "trial %{customdata[1]}, policy %{customdata[2]}" in omopso.hovertemplate
    rows = {"omopso": np.array([7, 3, 5, 0])}  # a final set's points are rows of front.csv
    mapped = front_figure(
        "t", {"omopso": ("2", FRONT[:, :2])}, reference[:, :2], ["a", "b"], videos, rows
    )
    assert [row[2] for row in mapped.data[1].customdata] == [7, 3, 5, 0]
    assert [row[4] for row in mapped.data[1].customdata] == ["", "v/k.mp4", "", ""]
    three = front_figure("h", {"nsga2": ("0", FRONT)}, reference, ["f", "j", "e"])
    assert [t.type for t in three.data] == ["scatter"] * 6  # 2 traces x 3 panels
    nsga2 = three.data[3:]  # every pair of objectives once: (f, j), (f, e), (j, e)
    for trace, (i, j) in zip(nsga2, [(0, 1), (0, 2), (1, 2)], strict=True):
        np.testing.assert_array_equal(trace.x, FRONT[:, i])
        np.testing.assert_array_equal(trace.y, FRONT[:, j])
    assert [t.showlegend for t in nsga2] == [True, False, False]
    layout = three.layout
    assert [layout[f"xaxis{k}"].title.text for k in ("", 3, 4)] == ["f", "f", "j"]
    assert [layout[f"yaxis{k}"].title.text for k in ("", 3, 4)] == ["j", "e", "e"]


def test_the_track_camera_follows_the_body_the_env_camera_stays():
    import mujoco

    env = make_env("mo-hopper-v5", width=32, height=24)
    env.reset(seed=0)
    base = env.unwrapped
    renderer = open_renderer(base.model, 32, 24)
    cameras = {mode: env_camera(env, mode) for mode in ("env", "track")}
    base.data.qpos[0] += 3.0  # the hopper three metres further on
    mujoco.mj_forward(base.model, base.data)
    for camera in cameras.values():
        renderer.update_scene(base.data, camera=camera)
    renderer.close()
    env.close()
    body = base.mujoco_renderer.default_cam_config["trackbodyid"]
    np.testing.assert_allclose(cameras["track"].lookat, base.data.subtree_com[body])
    np.testing.assert_allclose(cameras["env"].lookat, [0.0, 0.0, 1.15])  # hopper's config
    with pytest.raises(UserError):
        env_camera(env, "orbit")


def test_report_videos_skip_a_run_they_cannot_draw_with_a_warning(tmp_path):
    write_real_run(tmp_path, "mo-swimmer-v5", FRONT)
    write_real_run(tmp_path, "deep-sea-treasure-v0", FRONT, algorithm="nsga2")  # not MuJoCo
    write_real_run(tmp_path, "mo-hopper-v5", FRONT, spec_env="mo-swimmer-v5")  # does not fit
    warnings = []
    rendering = Rendering(size=(16, 12), fps=5.0)
    summary = build_report(
        tmp_path,
        tmp_path / "report",
        warn=warnings.append,
        returns="training",
        videos=True,
        video_rendering=rendering,
        progress=False,
    )
    assert set(summary["videos"]) == {"mo-swimmer-v5"}
    assert len(warnings) == 2
    assert any("not a MuJoCo environment" in w for w in warnings)
    assert any("do not fit mo-hopper-v5" in w for w in warnings)
    assert (tmp_path / "report" / "index.html").is_file()
