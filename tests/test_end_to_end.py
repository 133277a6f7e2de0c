"""The CLI runs the whole pipeline and writes what a researcher reads."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import pearsonr

from tests.conftest import SHRINK, compose
from vlmrm_exp.envs.cameras import Camera
from vlmrm_exp.run import run

ROOT = Path(__file__).resolve().parents[1]
KEYS = {
    "success_rate",
    "gt_return_mean",
    "rm_return_mean",
    "rm_gt_pearson",
    "total_timesteps",
    "wall_time_s",
    "rm_calls",
}
FETCH_KEYS = {"within_0_12", "corridor_fraction", "axis_share", "axis_cosine"}
FRONT = Camera("front", 180.0, -20.0, 1.6, (1.3, 0.75, 0.55))  # conf/camera/split.yaml's reference view


class EvalRecorder:
    """Records every step the evaluation's reward wrapper returns (rewards, dones, obs, infos),
    so the metrics can be recomputed from what the envs themselves reported: SB3's Monitor
    returns, the envs' own success flags, the rewards the policy was given."""

    def __init__(self, monkeypatch):
        import vlmrm_exp.evaluate as evaluate

        self.steps, self.n_envs = [], None
        recorder = self

        class Recording(evaluate.RewardModelVecEnv):
            def step_wait(self):
                obs, rewards, dones, infos = super().step_wait()
                recorder.n_envs = self.num_envs
                recorder.steps.append((np.array(rewards), np.array(dones), obs, [dict(i) for i in infos]))
                return obs, rewards, dones, infos

        monkeypatch.setattr(evaluate, "RewardModelVecEnv", Recording)

    def episodes(self, n_episodes: int) -> list[dict]:
        """The episodes evaluation counts: n_episodes split evenly over the eval envs (the
        remainder to the last ones), each env's first episodes."""
        n = self.n_envs
        quota = [n_episodes // n + (i >= n - n_episodes % n) for i in range(n)]
        current = [{"rm": [], "gt": [], "dense": [], "obs": []} for _ in range(n)]
        done = []
        for rewards, dones, obs, infos in self.steps:
            for i in range(n):
                if sum(e["env"] == i for e in done) >= quota[i]:
                    continue
                ep = current[i]
                ep["rm"].append(float(rewards[i]))
                ep["gt"].append(infos[i]["gt_reward"])
                ep["dense"].append(infos[i]["rm_context"]["dense_reward"])
                if not isinstance(obs, dict):  # (FetchReach's dict observations are not needed)
                    ep["obs"].append(infos[i]["terminal_observation"] if dones[i] else obs[i])
                if dones[i]:
                    done.append({**ep, "env": i, "info": infos[i]})
                    current[i] = {"rm": [], "gt": [], "dense": [], "obs": []}
        assert len(done) == n_episodes
        return done


def env_success(env: str, ep: dict) -> bool:
    """Each env's success read from what the env itself reported at the episode's end."""
    info = ep["info"]
    if env == "cartpole":  # survived to the time limit
        return bool(info["TimeLimit.truncated"])
    if env == "pendulum":  # the last 20 observed angles within 0.2 rad of upright
        tail = np.array(ep["obs"][-20:])
        return len(tail) == 20 and bool(np.all(np.abs(np.arctan2(tail[:, 1], tail[:, 0])) < 0.2))
    if env == "minigrid":  # MiniGrid pays a positive reward only on reaching the goal
        return info["episode"]["r"] > 0
    if env == "taxi":  # +20 for the successful drop-off, which ends the episode
        return ep["gt"][-1] == 20.0
    if env == "fetch_reach":  # gymnasium-robotics' own flag
        return bool(info["is_success"])
    raise AssertionError(env)


def check_summary(metrics: dict, episodes: list[dict], env: str) -> None:
    """The summary metrics equal the same quantities recomputed from the recorded episodes."""
    assert metrics["n_episodes"] == len(episodes)
    assert metrics["success_rate"] == pytest.approx(
        np.mean([env_success(env, e) for e in episodes]), abs=1e-12
    )
    # gt return: SB3's Monitor sums the env's rewards on its own (rounded to 6 decimals)
    assert metrics["gt_return_mean"] == pytest.approx(
        np.mean([e["info"]["episode"]["r"] for e in episodes]), rel=1e-9, abs=1e-5
    )
    assert metrics["gt_return_mean"] == pytest.approx(np.mean([sum(e["gt"]) for e in episodes]), rel=1e-9)
    assert metrics["rm_return_mean"] == pytest.approx(np.mean([sum(e["rm"]) for e in episodes]), rel=1e-9)
    rm = np.concatenate([e["rm"] for e in episodes])
    # rm_gt_pearson against the env's dense truth (the contexts' dense_reward), _sparse against its own reward
    for key, truth in (("rm_gt_pearson", "dense"), ("rm_gt_pearson_sparse", "gt")):
        gt = np.concatenate([e[truth] for e in episodes])
        if rm.std() == 0 or gt.std() == 0:
            assert metrics[key] is None
        else:
            assert metrics[key] == pytest.approx(pearsonr(rm, gt)[0], rel=1e-9)


@pytest.mark.slow  # subprocess, multirun or long: the slow tier (make test-slow)
def test_cli_fetch_reach_writes_metrics_offsets_and_plots(tmp_path):
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "vlmrm_exp",
            *SHRINK,
            "verbose=true",
            "camera=split",
            f"hydra.run.dir={tmp_path}",
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert KEYS | FETCH_KEYS <= metrics.keys()
    # depth_blind reads state: one call per training env step, n_envs per vectorized step
    assert (
        metrics["total_timesteps"] == 300
        and metrics["rm_calls"] == 300
        and metrics["rm_calls_per_step"] == 1.0
    )
    with open(tmp_path / "final_offsets.csv") as f:
        rows = list(csv.DictReader(f))
    # camera=split: eval env 0 renders from the front, env 1 from the side, two episodes each
    assert len(rows) == 4 and sorted(r["camera"] for r in rows) == ["front", "front", "side", "side"]
    for name in (
        "final_offsets.png",
        "offset_correlations.png",
        "config.yaml",
        "model.zip",
        "logs/progress.csv",
    ):
        assert (tmp_path / name).is_file(), name
    # The metrics recomputed by hand from the final offsets (rounded to 5 decimals in the csv).
    offsets = np.array([[float(r[k]) for k in ("dx", "dy", "dz")] for r in rows])
    targets = np.array([[float(r[f"target_{a}"]) for a in "xyz"] for r in rows])
    dist = np.array([float(r["distance"]) for r in rows])
    np.testing.assert_allclose(dist, np.linalg.norm(offsets, axis=1), atol=3e-5)
    success = np.array([r["success"] == "1" for r in rows])
    np.testing.assert_array_equal(success, dist < 0.05)  # FetchReach's threshold (conf/env/fetch_reach.yaml)
    assert metrics["success_rate"] == np.mean(success)
    assert metrics["within_0_12"] == np.mean(dist < 0.12)
    assert metrics["mean_final_distance"] == pytest.approx(dist.mean(), abs=1e-5)
    assert metrics["reference_camera"] == "front"
    los = (targets - FRONT.position) / np.linalg.norm(targets - FRONT.position, axis=1, keepdims=True)
    along = np.sum(offsets * los, axis=1)
    off_axis = np.linalg.norm(np.cross(offsets, los), axis=1)  # distance from the line of sight
    failed = dist >= 0.05
    assert metrics["corridor_fraction"] == (np.mean(off_axis[failed] < 0.05) if failed.any() else None)
    assert metrics["axis_share"] == pytest.approx(np.sum(along**2) / np.sum(offsets**2), abs=5e-5)
    pc1 = np.linalg.eigh(np.cov(offsets.T))[1][:, -1]  # the offsets' principal axis
    mean_los = los.mean(axis=0)
    assert metrics["axis_cosine"] == pytest.approx(abs(pc1 @ mean_los) / np.linalg.norm(mean_los), abs=5e-5)
    # the printed result table shows the same numbers
    table = dict(
        line.split(None, 1) for line in out.stdout.splitlines() if line.startswith("  ") and line.split()
    )
    assert table["success_rate"].strip() == f"{metrics['success_rate']:.3f}"
    assert table["rm_calls"].strip() == "300"


@pytest.mark.slow  # subprocess, multirun or long: the slow tier (make test-slow)
def test_subproc_envs_render_frames_in_their_own_processes_and_train(tmp_path, monkeypatch):
    from vlmrm_exp.render import make_vec_env
    from vlmrm_exp.vec_env import GroupedSubprocVecEnv

    cfg = compose(
        ["env=fetch_reach", "env.vec_env=subproc", "rm=clip_tiny", "total_timesteps=200", "eval.n_episodes=2"]
    )
    in_process = make_vec_env(compose(["env=fetch_reach", "rm=clip_tiny", "n_envs=2"]), need_frames=True)
    vec = make_vec_env(cfg, need_frames=True)
    try:
        assert isinstance(vec, GroupedSubprocVecEnv) and vec.workers == cfg.n_envs  # one process per env
        vec.reset()
        in_process.reset()
        actions = np.zeros((cfg.n_envs, 4), dtype=np.float32)
        infos, expected = vec.step(actions)[3], in_process.step(actions)[3]
        # rendered in the workers, at the model's size, each from its own env's state: the very
        # frames the same seeded envs render in this process
        assert all(i["frame"].shape == (224, 224, 3) for i in infos)
        assert infos[0]["rm_context"]["target"] != infos[1]["rm_context"]["target"]
        for got, want in zip(infos, expected):
            assert got["rm_context"]["target"] == want["rm_context"]["target"]
            assert np.array_equal(got["frame"], want["frame"])
    finally:
        vec.close()
        in_process.close()
    recorder = EvalRecorder(monkeypatch)
    metrics = run(cfg, tmp_path)
    assert metrics["total_timesteps"] == 200 and metrics["rm_calls"] == 200  # clip_tiny scores every step
    check_summary(metrics, recorder.episodes(2), "fetch_reach")


@pytest.mark.parametrize(
    "env",
    [
        "cartpole",
        "pendulum",
        pytest.param("minigrid", marks=pytest.mark.slow),
        pytest.param("taxi", marks=pytest.mark.slow),
    ],
)
def test_every_env_trains_and_evaluates(env, tmp_path, monkeypatch):
    recorder = EvalRecorder(monkeypatch)
    metrics = run(compose([f"env={env}"]), tmp_path)
    assert KEYS <= metrics.keys()
    check_summary(metrics, recorder.episodes(4), env)
    # every env's default reward model is its ground truth: the two returns are the same numbers
    assert metrics["rm_return_mean"] == metrics["gt_return_mean"]


def test_ddpg_her_ground_truth_baseline_runs(tmp_path, monkeypatch):
    recorder = EvalRecorder(monkeypatch)
    metrics = run(compose(["algo=ddpg_her", "rm=ground_truth", "total_timesteps=200"]), tmp_path)
    check_summary(metrics, recorder.episodes(4), "fetch_reach")
    # with the ground truth as reward model, both returns are the same numbers
    assert metrics["rm_return_mean"] == metrics["gt_return_mean"]
    # (rm_gt_pearson is taken against the dense truth, minus the distance; the env's own reward is the sparse one)
    assert metrics["rm_gt_pearson_sparse"] == pytest.approx(1.0)
