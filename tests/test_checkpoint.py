"""Checkpoints and exact resume: SIGTERM mid-run then the same command again, a lost reward
model, a corrupt checkpoint, and a failed write that must not replace a good checkpoint."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import compose
from vlmrm_exp.rewards.base import RewardModelUnavailable
from vlmrm_exp.rewards.depth_blind import DepthBlindReward

REPO = Path(__file__).resolve().parents[1]
TOTAL, N_ENVS, LEARNING_STARTS = 300, 2, 240
# Few gradient steps (SAC updates only after learning_starts) keep each run at seconds.
FAST = [
    f"total_timesteps={TOTAL}",
    f"n_envs={N_ENVS}",
    "eval.n_episodes=2",
    "task.progress_bar=false",
    f"env.algo_kwargs.sac.learning_starts={LEARNING_STARTS}",
    "env.algo_kwargs.sac.batch_size=32",
    "env.algo_kwargs.sac.buffer_size=5000",
    "task.video.n_episodes=0",
    "verbose=false",
]


def _cli(run_dir: Path, *overrides: str) -> list[str]:
    return [sys.executable, "-m", "vlmrm_exp", *FAST, *overrides, f"hydra.run.dir={run_dir}"]


def _meta(run_dir: Path) -> dict:
    with zipfile.ZipFile(run_dir / "checkpoint.zip") as zf:
        return json.loads(zf.read("meta.json"))


def _logged_steps(run_dir: Path) -> list[int]:
    with open(run_dir / "logs" / "progress.csv") as f:
        return [int(float(r["time/total_timesteps"])) for r in csv.DictReader(f)]


def test_sigterm_then_resume_trains_exactly_the_target(tmp_path):
    run_dir = tmp_path / "run"
    env = dict(os.environ, MUJOCO_GL="egl")
    proc = subprocess.Popen(
        _cli(run_dir, "task.checkpoint.every=100"),
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 120
    while not (run_dir / "checkpoint.zip").exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert "interrupted by SIGTERM" in err.strip().splitlines()[-1]
    stopped = _meta(run_dir)
    assert 100 <= stopped["num_timesteps"] < TOTAL and not stopped["final"]
    assert not (run_dir / "metrics.json").exists()
    steps_before = _logged_steps(run_dir) if (run_dir / "logs" / "progress.csv").stat().st_size else []

    done = subprocess.run(
        _cli(run_dir, "task.checkpoint.every=100"),
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=180,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    metrics = json.loads((run_dir / "metrics.json").read_text())
    final = _meta(run_dir)
    assert metrics["total_timesteps"] == final["num_timesteps"] == TOTAL
    assert final["final"] and final["replay_buffer_transitions"] == TOTAL  # every step stored once
    # SAC does one gradient step per vectorized step after learning_starts, as without the stop.
    assert final["n_updates"] == (TOTAL - LEARNING_STARTS) // N_ENVS
    assert metrics["rm_calls"] == TOTAL  # the reward wrapper's counters continued
    steps = _logged_steps(run_dir)
    assert steps[: len(steps_before)] == steps_before and steps == sorted(set(steps))  # appended, no repeats
    assert max(steps) > stopped["num_timesteps"]
    assert len(list((run_dir / "logs").glob("events.out.tfevents.*"))) == 2  # TensorBoard: one file per segment
    manifest = json.loads((run_dir / "manifest.json").read_text())
    assert [s["resumed_from_step"] for s in manifest["starts"]] == [None, stopped["num_timesteps"]]

    from vlmrm_exp.run import run

    # Once more: the run is complete, so nothing trains and the metrics stay.
    assert run(compose([*FAST, "task.checkpoint.every=100"]), run_dir) == metrics


class UnavailableAfter(DepthBlindReward):
    """A fault that cannot be provoked otherwise here: the model's server disappears mid-run."""

    def __init__(self, setup, fail_after: int, scale: float = 1.0):
        super().__init__(setup, scale=scale)
        self.fail_after, self.batches = fail_after, 0

    def score(self, batch):
        self.batches += 1
        if self.batches > self.fail_after:
            raise RewardModelUnavailable("server at 127.0.0.1:8000 gone after 3 retries")
        return super().score(batch)


def test_reward_model_lost_checkpoints_and_resumes(tmp_path, capsys):
    from vlmrm_exp.learn.checkpoint import RunInterrupted
    from vlmrm_exp.run import run

    cfg = compose(
        FAST + ["task.checkpoint.every=0", f"rm._target_={__name__}.UnavailableAfter", "+rm.fail_after=60"]
    )
    with pytest.raises(RunInterrupted) as stop:
        run(cfg, tmp_path)
    assert stop.value.code == 3
    assert "reward model unavailable" in capsys.readouterr().err.strip().splitlines()[-1]
    assert _meta(tmp_path)["num_timesteps"] == 60 * N_ENVS  # every scored step kept

    metrics = run(compose(FAST), tmp_path)  # the server is back: same rm name, resumes
    assert metrics["total_timesteps"] == TOTAL and _meta(tmp_path)["replay_buffer_transitions"] == TOTAL


def test_corrupt_checkpoint_is_one_line_and_left_alone(tmp_path):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    broken = b"PK\x03\x04 half a checkpoint"
    (run_dir / "checkpoint.zip").write_bytes(broken)
    out = subprocess.run(_cli(run_dir), cwd=REPO, capture_output=True, text=True, timeout=60, check=False)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "checkpoint.zip is corrupt" in lines[0], out.stderr
    assert (run_dir / "checkpoint.zip").read_bytes() == broken


def test_checkpoint_of_another_config_is_refused(tmp_path):
    from vlmrm_exp.config import ConfigError
    from vlmrm_exp.run import run

    run(compose(FAST + ["total_timesteps=20", "eval.n_episodes=0"]), tmp_path)
    with pytest.raises(ConfigError, match="n_envs=4"):
        run(compose(FAST + ["total_timesteps=40", "n_envs=4"]), tmp_path)
    with pytest.raises(ConfigError, match="resume=never"):
        run(compose(FAST + ["total_timesteps=40", "task.checkpoint.resume=never"]), tmp_path)
    # A finished run asked for more steps continues from its final checkpoint.
    assert run(compose(FAST + ["total_timesteps=40", "eval.n_episodes=0"]), tmp_path)["total_timesteps"] == 40


def test_failed_write_keeps_the_good_checkpoint(tmp_path):
    from vlmrm_exp.envs import make_vec_env
    from vlmrm_exp.learn import build_model
    from vlmrm_exp.learn.checkpoint import find, write
    from vlmrm_exp.rewards import build_reward_model
    from vlmrm_exp.run import reward_setup
    from vlmrm_exp.wrappers import RewardModelVecEnv

    cfg = compose(FAST)
    reward_env = RewardModelVecEnv(
        make_vec_env(cfg, False), build_reward_model(cfg.rm, reward_setup(cfg, tmp_path, None))
    )
    model = build_model(cfg, reward_env, "cpu")
    path = tmp_path / "checkpoint.zip"
    write(path, model, None, reward_env, {}, cfg, 0)
    good = path.read_bytes()

    class Unpicklable:
        def state(self):
            return {"handle": lambda: None}

    with pytest.raises(Exception):  # noqa: B017 - whatever pickle raises
        write(path, model, None, reward_env, {"bad": Unpicklable()}, cfg, 10)
    assert path.read_bytes() == good and not (tmp_path / "checkpoint.zip.tmp").exists()
    assert find(tmp_path).num_timesteps == 0
    reward_env.close()
    assert np.isfinite(model.replay_buffer.size())


@pytest.mark.slow
def test_on_policy_stop_drops_the_unfinished_rollout(tmp_path):
    """PPO: a signal inside a rollout saves the state at the rollout's start (the policy never
    trained on the cut rollout), so the resumed run redoes it and the totals still match."""
    run_dir, total, n_steps = tmp_path / "run", 1920, 32
    cli = [
        sys.executable,
        "-m",
        "vlmrm_exp",
        "env=cartpole",
        "algo=ppo",
        f"+algo.kwargs.n_steps={n_steps}",
        "+algo.kwargs.batch_size=32",
        "+algo.kwargs.n_epochs=2",
        f"total_timesteps={total}",
        f"n_envs={N_ENVS}",
        "eval.n_episodes=2",
        "task.progress_bar=false",
        "task.video.n_episodes=0",
        "verbose=false",
        "task.checkpoint.every=64",
        f"hydra.run.dir={run_dir}",
    ]
    proc = subprocess.Popen(cli, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while not (run_dir / "checkpoint.zip").exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM, err[-2000:]
    stopped = _meta(run_dir)["num_timesteps"]
    assert 0 < stopped < total and stopped % (n_steps * N_ENVS) == 0
    done = subprocess.run(cli, cwd=REPO, capture_output=True, text=True, timeout=180, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    final = _meta(run_dir)
    assert final["num_timesteps"] == total and final["replay_buffer_transitions"] is None
    assert final["n_updates"] == total // (n_steps * N_ENVS) * 2  # n_epochs per rollout, each rollout once
