"""The CLI runs the whole pipeline and writes what a researcher reads."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import SHRINK, compose
from vlmrm_exp.run import run

ROOT = Path(__file__).resolve().parents[1]
KEYS = {"success_rate", "gt_return_mean", "rm_return_mean", "rm_gt_pearson", "total_timesteps", "wall_time_s",
        "rm_calls"}
FETCH_KEYS = {"within_0_12", "corridor_fraction", "axis_share", "axis_cosine"}


def test_cli_fetch_reach_writes_metrics_offsets_and_plots(tmp_path):
    out = subprocess.run([sys.executable, "-m", "vlmrm_exp", *SHRINK, "verbose=true", "camera=split",
                          f"hydra.run.dir={tmp_path}"], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert KEYS | FETCH_KEYS <= metrics.keys()
    assert metrics["total_timesteps"] >= 300 and metrics["rm_calls"] >= 300
    with open(tmp_path / "final_offsets.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4 and {r["camera"] for r in rows} == {"front", "side"}
    for name in ("final_offsets.png", "offset_correlations.png", "config.yaml", "model.zip", "logs/progress.csv"):
        assert (tmp_path / name).is_file(), name
    assert "success_rate" in out.stdout  # the printed result table


def test_subproc_envs_render_frames_in_their_own_processes_and_train(tmp_path):
    from stable_baselines3.common.vec_env import SubprocVecEnv

    from vlmrm_exp.envs import make_vec_env

    cfg = compose(["env=fetch_reach", "env.vec_env=subproc", "rm=clip_tiny", "total_timesteps=200",
                   "eval.n_episodes=2"])
    vec = make_vec_env(cfg, need_frames=True)
    try:
        assert isinstance(vec, SubprocVecEnv)
        vec.reset()
        infos = vec.step(np.zeros((cfg.n_envs, 4), dtype=np.float32))[3]
        # rendered in the workers, at the model's size, each from its own env's state
        assert all(i["frame"].shape == (224, 224, 3) for i in infos)
        assert infos[0]["rm_context"]["target"] != infos[1]["rm_context"]["target"]
    finally:
        vec.close()
    metrics = run(cfg, tmp_path)
    assert metrics["rm_calls"] >= 200 and metrics["n_episodes"] == 2


@pytest.mark.parametrize("env", ["cartpole", "pendulum", "minigrid", "taxi"])
def test_every_env_trains_and_evaluates(env, tmp_path):
    metrics = run(compose([f"env={env}"]), tmp_path)
    assert KEYS <= metrics.keys() and metrics["n_episodes"] == 4
    assert 0.0 <= metrics["success_rate"] <= 1.0


def test_ddpg_her_ground_truth_baseline_runs(tmp_path):
    metrics = run(compose(["algo=ddpg_her", "rm=ground_truth", "total_timesteps=200"]), tmp_path)
    # with the ground truth as reward model, both returns are the same numbers
    assert metrics["rm_return_mean"] == pytest.approx(metrics["gt_return_mean"])
    # (rm_gt_pearson is taken against the dense truth, minus the distance; the env's own reward is the sparse one)
    assert metrics["rm_gt_pearson_sparse"] == pytest.approx(1.0)
