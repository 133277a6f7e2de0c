"""Logging: W&B offline files in the run dir (continued on resume), SB3's CSV continued without
repeats, the metric naming scheme, the run manifest and the evaluation videos."""

from __future__ import annotations

import json
import re
import time

import imageio.v3 as iio
import numpy as np
import pytest

from tests.conftest import compose
from vlmrm_exp.tracking import AppendingCSV, metric_name

FAST = [
    "n_envs=2",
    "eval.n_episodes=2",
    "env.algo_kwargs.sac.learning_starts=1000",
    "task.checkpoint.every=0",
]


@pytest.mark.slow  # trains and resumes: the slow tier (make test-slow)
def test_wandb_offline_run_lives_in_the_run_dir_and_resumes_as_the_same_run(tmp_path):
    from vlmrm_exp.run import run

    # 200 steps: 4 episodes per env pair, so SB3 dumps its logger once (log_interval=4 episodes).
    run(compose(FAST + ["logger=wandb", "total_timesteps=200", "task.video.n_episodes=1"]), tmp_path)
    run_id = (tmp_path / "wandb_run_id").read_text().strip()
    (first,) = (tmp_path / "wandb").glob(f"offline-run-*-{run_id}")
    names = [
        n.encode()
        for n in (
            "rm/reward",
            "gt/reward",
            "rm/calls",
            "eval/success_rate",
            "hack/corridor_fraction",
            "run/total_timesteps",
        )
    ]
    deadline = time.time() + 30  # W&B's service may still be writing the file after finish()
    while (
        not all(n in (data := (first / f"run-{run_id}.wandb").read_bytes()) for n in names)
        and time.time() < deadline
    ):
        time.sleep(0.5)
    assert [n for n in names if n not in data] == []
    assert list(first.glob("files/media/videos/**/*.mp4"))

    run(compose(FAST + ["logger=wandb", "total_timesteps=300", "task.video.n_episodes=0"]), tmp_path)
    runs = sorted((tmp_path / "wandb").glob("offline-run-*"))
    assert len(runs) == 2 and all(r.name.endswith(run_id) for r in runs)  # one W&B run, two segments
    assert (tmp_path / "wandb_run_id").read_text().strip() == run_id


def test_manifest_and_videos(tmp_path):
    import torch

    from vlmrm_exp.run import run

    run(compose(FAST + ["total_timesteps=50", "camera=split", "task.video.n_episodes=2"]), tmp_path)
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert re.fullmatch(r"[0-9a-f]{40}", manifest["git"]["sha"]) and isinstance(
        manifest["git"]["dirty"], bool
    )
    assert (
        manifest["packages"]["torch"] == torch.__version__.split("+")[0]
        or manifest["packages"]["torch"] == torch.__version__
    )
    assert manifest["packages"]["stable-baselines3"] and manifest["python"]
    assert (tmp_path / "config.yaml").samefile(manifest["config"])
    (start,) = manifest["starts"]
    assert start["host"] and start["resumed_from_step"] is None and "cuda_visible_devices" in start["gpu"]

    videos = sorted(p.name for p in (tmp_path / "videos").iterdir())
    assert videos == ["eval_0_front.mp4", "eval_1_side.mp4"]  # camera=split: env 0 front, env 1 side
    frames = iio.imread(tmp_path / "videos" / videos[0])
    assert frames.shape == (51, 224, 448, 3)  # reset + 50 steps; model camera | fixed overview
    left, right = frames[0, :, :224].astype(float), frames[0, :, 224:].astype(float)
    assert np.abs(left - right).mean() > 5  # two different cameras


def test_video_of_an_env_without_cameras_has_one_view(tmp_path):
    from vlmrm_exp.learn import build_model
    from vlmrm_exp.render import make_vec_env
    from vlmrm_exp.video import record_videos

    cfg = compose(["env=cartpole", "n_envs=1"])
    policy = build_model(cfg, make_vec_env(cfg, False), "cpu")
    (path,) = record_videos(cfg, policy, tmp_path, 1)
    frames = iio.imread(path)
    assert frames.shape[1:] == (224, 224, 3) and len(frames) >= 2


def test_metric_names_follow_one_scheme():
    assert metric_name("success_rate") == "eval/success_rate"
    assert metric_name("corridor_fraction") == "hack/corridor_fraction"
    assert metric_name("rm/parse_failures") == "rm/parse_failures"
    assert metric_name("rm_calls") == "rm/calls"
    assert metric_name("total_timesteps") == "run/total_timesteps"


def test_csv_continues_and_drops_rows_after_the_checkpoint(tmp_path):
    path = tmp_path / "progress.csv"
    path.write_text("time/total_timesteps,rm/reward\n100,1.0\n200,2.0\n300,3.0\n")
    writer = AppendingCSV(path, resume_step=200)  # the run died at 300, its checkpoint was at 200
    writer.write({"time/total_timesteps": 250, "rm/reward": 2.5, "gt/reward": -1.0}, {}, step=250)
    writer.close()
    lines = path.read_text().splitlines()
    assert lines[0].split(",")[:2] == ["time/total_timesteps", "rm/reward"] and "gt/reward" in lines[0]
    assert [ln.split(",")[0] for ln in lines[1:]] == ["100", "200", "250"]


def _logged_steps(run_dir) -> list[int]:
    import csv

    with open(run_dir / "logs" / "progress.csv") as f:
        return [int(float(r["time/total_timesteps"])) for r in csv.DictReader(f)]


def test_logs_end_at_the_final_step_once(tmp_path):
    """SAC dumps every 4 episodes (here at 200 steps): the last 100 steps get a final row. PPO
    dumps after each rollout, the last one at the final step: no second row for it."""
    from vlmrm_exp.run import run

    run(compose(FAST + ["total_timesteps=300"]), tmp_path / "sac")
    assert _logged_steps(tmp_path / "sac") == [200, 300]
    run(
        compose(
            [
                "env=cartpole",
                "algo=ppo",
                "n_envs=2",
                "eval.n_episodes=2",
                "task.checkpoint.every=0",
                "total_timesteps=256",
                "+algo.kwargs.n_steps=64",
                "+algo.kwargs.batch_size=64",
            ]
        ),
        tmp_path / "ppo",
    )
    assert _logged_steps(tmp_path / "ppo") == [128, 256]
