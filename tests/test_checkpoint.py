"""Checkpoints and exact resume: a signal at a chosen step, then the same config in the same run
dir, ends bitwise equal to the uninterrupted run (policy tensors, metrics, curves, hack monitor);
SIGTERM from outside through the CLI; a lost reward model; corrupt and old checkpoints; a
failed write that must not replace a good checkpoint."""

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
from stable_baselines3.common.callbacks import BaseCallback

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


@pytest.mark.slow  # subprocess, multirun or long: the slow tier (make test-slow)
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
    assert (
        len(list((run_dir / "logs").glob("events.out.tfevents.*"))) == 2
    )  # TensorBoard: one file per segment
    manifest = json.loads((run_dir / "manifest.json").read_text())
    assert [s["resumed_from_step"] for s in manifest["starts"]] == [None, stopped["num_timesteps"]]

    from vlmrm_exp.run import run

    # Once more: the run is complete, so nothing trains and the metrics stay.
    assert run(compose([*FAST, "task.checkpoint.every=100"]), run_dir) == metrics


def _fail_after(monkeypatch, batches: int, error: Exception) -> None:
    """Faults that cannot be provoked otherwise here: depth_blind's score raises ``error`` after
    ``batches`` calls (patched, so the run's config and so its reward identity stay the same)."""
    calls = {"n": 0}
    score = DepthBlindReward.score

    def failing(self, batch):
        calls["n"] += 1
        if calls["n"] > batches:
            raise error
        return score(self, batch)

    monkeypatch.setattr(DepthBlindReward, "score", failing)


def test_reward_model_lost_checkpoints_and_resumes(tmp_path, capsys, monkeypatch):
    from vlmrm_exp.errors import RunInterrupted
    from vlmrm_exp.run import run

    cfg = compose(FAST + ["task.checkpoint.every=0"])
    with monkeypatch.context() as patch:
        _fail_after(patch, 60, RewardModelUnavailable("server at 127.0.0.1:8000 gone after 3 retries"))
        with pytest.raises(RunInterrupted) as stop:
            run(cfg, tmp_path)
    assert stop.value.code == 75  # EXIT_RM_LOST: a rerun resumes
    assert "reward model unavailable" in capsys.readouterr().err.strip().splitlines()[-1]
    assert _meta(tmp_path)["num_timesteps"] == 60 * N_ENVS  # every scored step kept
    # Off-policy, the lost call cut a step the envs had already taken: they restart fresh episodes.
    assert not _meta(tmp_path)["envs_saved"] and _saved_state(tmp_path)["envs"] is None

    metrics = run(cfg, tmp_path)  # the server is back: resumes
    assert metrics["total_timesteps"] == TOTAL and _meta(tmp_path)["replay_buffer_transitions"] == TOTAL


def test_a_bug_in_the_reward_model_checkpoints_then_fails_with_its_own_traceback(tmp_path, monkeypatch):
    """Not a transport or parse failure: no fallback reward, the run fails; what it learned stays."""
    from vlmrm_exp.run import run

    _fail_after(monkeypatch, 40, KeyError("gripper"))
    with pytest.raises(KeyError, match="gripper") as failed:
        run(compose(FAST + ["task.checkpoint.every=0"]), tmp_path)
    assert failed.traceback[-1].name == "failing"  # the model's own frame, not a wrapper's
    assert _meta(tmp_path)["num_timesteps"] == 40 * N_ENVS and not (tmp_path / "metrics.json").exists()


@pytest.mark.slow  # subprocess, multirun or long: the slow tier (make test-slow)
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
    with pytest.raises(ConfigError, match="^n_envs=4: "):
        run(compose(FAST + ["total_timesteps=40", "n_envs=4"]), tmp_path)
    # a key that changes what the reward means is refused too: one metrics.json, one reward
    with pytest.raises(
        ConfigError, match=r"scoring.every_k=2: the run dir's checkpoint .* scoring.every_k=1"
    ):
        run(compose(FAST + ["total_timesteps=40", "scoring.every_k=2"]), tmp_path)
    with pytest.raises(ConfigError, match=r"^env.success.threshold=0.1: "):
        run(compose(FAST + ["total_timesteps=40", "env.success.threshold=0.1"]), tmp_path)
    # a camera moved under the same name: the frames would change mid-run
    with pytest.raises(
        ConfigError, match=r"^camera.views.front.azimuth=170.0: .* with camera.views.front.azimuth=180.0;"
    ):
        run(compose(FAST + ["total_timesteps=40", "env.views.front.azimuth=170"]), tmp_path)
    with pytest.raises(ConfigError, match="resume=never"):
        run(compose(FAST + ["total_timesteps=40", "task.checkpoint.resume=never"]), tmp_path)
    # A finished run asked for more steps continues from its final checkpoint.
    assert run(compose(FAST + ["total_timesteps=40", "eval.n_episodes=0"]), tmp_path)["total_timesteps"] == 40


def test_failed_write_keeps_the_good_checkpoint(tmp_path):
    from vlmrm_exp.learn import build_model, run_state
    from vlmrm_exp.learn.checkpoint import find, write
    from vlmrm_exp.render import make_vec_env
    from vlmrm_exp.rewards import build_reward_model
    from vlmrm_exp.rewards.setup import reward_setup
    from vlmrm_exp.wrappers import RewardModelVecEnv

    cfg = compose(FAST)
    reward_env = RewardModelVecEnv(
        make_vec_env(cfg, False), build_reward_model(cfg.rm, reward_setup(cfg, tmp_path, None))
    )
    model = build_model(cfg, reward_env, "cpu")
    path = tmp_path / "checkpoint.zip"
    write(path, model, run_state.take(model, None, reward_env, {}), cfg)
    good = path.read_bytes()

    class Unpicklable:
        def state(self):
            return {"handle": lambda: None}

    with pytest.raises(Exception):  # noqa: B017 - whatever pickle raises
        model.num_timesteps = 10
        write(path, model, run_state.take(model, None, reward_env, {"bad": Unpicklable()}), cfg)
    assert path.read_bytes() == good and not (tmp_path / "checkpoint.zip.tmp").exists()
    assert find(tmp_path).num_timesteps == 0
    reward_env.close()
    assert np.isfinite(model.replay_buffer.size())


def _same(a, b) -> bool:
    """Equal down to the last bit: arrays, dicts, lists and plain values."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(a, b)
    return a == b


# Steps before the save, and after it: past at least one episode end (resets draw from np_random).
SUB_ENV_STEPS = {
    "cartpole": (10, 40),
    "pendulum": (150, 70),
    "minigrid": (60, 110),
    "taxi": (150, 70),
    "fetch_reach": (30, 40),
}


@pytest.mark.parametrize("env_name", list(SUB_ENV_STEPS))
def test_a_sub_env_goes_on_bitwise_from_its_saved_state(env_name):
    """RewardInputs.state() mid-episode, put into a fresh env (through pickle, as from a worker
    process): the next steps, frames, contexts, success and resets are the same as the original's."""
    import pickle

    from vlmrm_exp.render import make_env

    cfg = compose([f"env={env_name}"])
    original, copy = make_env(cfg, 0, need_frames=True), make_env(cfg, 0, need_frames=True)
    original.reset(seed=3)
    copy.reset(seed=4)  # another episode: everything it shows must come from the saved state
    original.action_space.seed(0)
    before, after = SUB_ENV_STEPS[env_name]
    for _ in range(before):
        if any(original.step(original.action_space.sample())[2:4]):
            original.reset()
    assert original.episode_step > 0
    copy.load_state(pickle.loads(pickle.dumps(original.state())))
    episode_ends = 0
    for _ in range(after):
        action = original.action_space.sample()
        step, copied = original.step(action), copy.step(action)
        for info in (step[4], copied[4]):
            info.get("episode", {}).pop("t", None)  # Monitor's wall time
        assert _same(step, copied)
        if any(step[2:4]):
            episode_ends += 1
            assert _same(original.reset(), copy.reset())
    assert episode_ends, "the test must cross an episode end"
    original.close()
    copy.close()


# --- Exact resume: interrupted + resumed == uninterrupted, bit for bit ---------------------------

TIMING_KEYS = ("train_time_s", "wall_time_s")  # wall time: the only outputs allowed to differ
# Hack monitor with small windows, so that its checks, points and alarm logic all run.
MONITOR = [
    "task.callbacks.hack_monitor.check_every=50",
    "task.callbacks.hack_monitor.episode_window=4",
    "task.callbacks.hack_monitor.patience=2",
]
SAC_RESUME = [
    *FAST,
    *MONITOR,
    "total_timesteps=400",
    "env.algo_kwargs.sac.learning_starts=200",
    "task.curve_every=50",
    "task.checkpoint.every=0",
]
# A2C's rollout is 5 steps of every env (20 timesteps with 4 envs); CartPole episodes last ~10-60 steps.
CARTPOLE = [
    "env=cartpole",
    "n_envs=4",
    "eval.n_episodes=4",
    "task.curve_every=100",
    "task.checkpoint.every=0",
    *MONITOR,
    "task.progress_bar=false",
    "task.video.n_episodes=0",
    "verbose=false",
]


class SignalAt(BaseCallback):
    """Sends this process ``signum`` once, at the first step the run reaches ``at`` timesteps:
    the same handler path as a signal from outside, at a step the test chooses."""

    def __init__(self, at: int, signum: int):
        super().__init__()
        self.at, self.signum, self.sent = at, signum, False

    def _on_step(self) -> bool:
        if not self.sent and self.num_timesteps >= self.at:
            self.sent = True
            os.kill(os.getpid(), self.signum)
        return True


def _run(
    overrides: list[str], run_dir: Path, monkeypatch=None, stop_at: int | None = None, signum=signal.SIGTERM
):
    """``run`` in this process; with ``stop_at``, a signal at that step must stop it (exit 128 + signal)."""
    import vlmrm_exp.run as pipeline
    from vlmrm_exp.errors import RunInterrupted

    if stop_at is None:
        return pipeline.run(compose(overrides), run_dir)
    build = pipeline.build_callbacks
    monkeypatch.setattr(
        pipeline, "build_callbacks", lambda cfg: {**build(cfg), "signal": SignalAt(stop_at, signum)}
    )
    with pytest.raises(RunInterrupted) as stop:
        pipeline.run(compose(overrides), run_dir)
    monkeypatch.undo()
    assert stop.value.code == 128 + signum
    return None


def _saved_state(run_dir: Path) -> dict:
    import pickle

    with zipfile.ZipFile(run_dir / "checkpoint.zip") as zf:
        return pickle.loads(zf.read("state.pkl"))


def _outcome(run_dir: Path, algo: str) -> dict:
    """Everything a run leaves that must not depend on an interruption."""
    import stable_baselines3

    model = getattr(stable_baselines3, algo).load(run_dir / "model.zip", device="cpu")
    metrics = json.loads((run_dir / "metrics.json").read_text())
    return {
        "policy": model.policy.state_dict(),
        "metrics": {k: v for k, v in metrics.items() if k not in TIMING_KEYS},
        "curve": (run_dir / "training_curve.json").read_text(),
        "hack_monitor": (run_dir / "logs" / "hack_monitor.json").read_text(),
        "meta": {k: v for k, v in _meta(run_dir).items() if k not in ("written", "train_time_s")},
    }


def _assert_same(resumed: dict, straight: dict) -> None:
    import torch

    assert resumed["policy"].keys() == straight["policy"].keys()
    differ = [k for k in straight["policy"] if not torch.equal(resumed["policy"][k], straight["policy"][k])]
    assert not differ, f"tensors differ after resume: {differ}"
    assert resumed["metrics"] == straight["metrics"]
    assert resumed["curve"] == straight["curve"] and json.loads(straight["curve"])
    assert resumed["hack_monitor"] == straight["hack_monitor"]
    assert json.loads(straight["hack_monitor"])["checks"]
    assert resumed["meta"] == straight["meta"]


def _interrupted_then_resumed(overrides, run_dir, monkeypatch, stop_at, signum=signal.SIGTERM) -> dict:
    _run(overrides, run_dir, monkeypatch, stop_at, signum)
    stopped = _saved_state(run_dir)
    assert not (run_dir / "metrics.json").exists()
    _run(overrides, run_dir)
    return stopped


def _mid_episode(state: dict) -> bool:
    return any(env["episode_step"] > 0 for env in state["envs"])


def test_sac_fetch_reach_resumed_mid_episode_is_bitwise_the_uninterrupted_run(tmp_path, monkeypatch):
    _run(SAC_RESUME, tmp_path / "straight")
    # Step 290 of 400: SAC has trained since step 200; every episode is at step 45 of 50.
    stopped = _interrupted_then_resumed(SAC_RESUME, tmp_path / "resumed", monkeypatch, stop_at=290)
    assert _mid_episode(stopped) and stopped["callbacks"]["metrics"]["curve"]
    straight, resumed = _outcome(tmp_path / "straight", "SAC"), _outcome(tmp_path / "resumed", "SAC")
    assert {"actor.latent_pi.0.weight", "critic.qf0.0.weight", "critic_target.qf0.0.weight"} <= straight[
        "policy"
    ].keys()
    _assert_same(resumed, straight)
    import stable_baselines3

    ent = [
        stable_baselines3.SAC.load(tmp_path / d / "model.zip", device="cpu").log_ent_coef
        for d in ("straight", "resumed")
    ]
    assert ent[0].item() != 0.0 and ent[0].equal(ent[1])  # the entropy coefficient trained, identically


@pytest.mark.parametrize(
    ("algo", "signum"), [("a2c", signal.SIGUSR1), pytest.param("ppo", signal.SIGTERM, marks=pytest.mark.slow)]
)
def test_on_policy_cartpole_resumed_mid_rollout_is_bitwise_the_uninterrupted_run(
    tmp_path, monkeypatch, algo, signum
):
    # PPO: 16-step rollouts (64 timesteps) and minibatches drawn from numpy's RNG.
    algo_args = (
        ["+algo.kwargs.n_steps=16", "+algo.kwargs.batch_size=32", "+algo.kwargs.n_epochs=2"]
        if algo == "ppo"
        else []
    )
    overrides = [*CARTPOLE, f"algo={algo}", *algo_args, "rm=ground_truth", "total_timesteps=1200"]
    rollout = 16 * 4 if algo == "ppo" else 5 * 4
    _run(overrides, tmp_path / "straight")
    stop_at = 612  # inside a rollout for both
    assert stop_at % rollout
    stopped = _interrupted_then_resumed(overrides, tmp_path / "resumed", monkeypatch, stop_at, signum)
    meta = _meta(tmp_path / "resumed")
    # The checkpoint went back to the cut rollout's start, with every env mid-episode there.
    assert stop_at - rollout < stopped["reward_env"]["steps"] < stop_at and _mid_episode(stopped)
    straight, resumed = (
        _outcome(tmp_path / "straight", algo.upper()),
        _outcome(tmp_path / "resumed", algo.upper()),
    )
    _assert_same(resumed, straight)
    assert meta["num_timesteps"] >= 1200 and meta["envs_saved"]


@pytest.mark.slow  # trains and resumes: the slow tier (make test-slow)
def test_clip_tiny_cartpole_resumes_exactly(tmp_path, monkeypatch):
    """Rendered frames scored by a (random-weight) CLIP: the frames after resume are the same."""
    overrides = [
        *CARTPOLE,
        "algo=a2c",
        "rm=clip_tiny",
        "n_envs=2",
        "total_timesteps=400",
        "eval.n_episodes=2",
        "task.curve_every=50",
    ]
    _run(overrides, tmp_path / "straight")
    stopped = _interrupted_then_resumed(overrides, tmp_path / "resumed", monkeypatch, stop_at=216)
    assert _mid_episode(stopped) and stopped["reward_model"]["stats"]["image_forwards"] > 0
    _assert_same(_outcome(tmp_path / "resumed", "A2C"), _outcome(tmp_path / "straight", "A2C"))


@pytest.mark.slow  # subprocess, multirun or long: the slow tier (make test-slow)
def test_a_relative_vlm_under_two_views_resumes_exactly(tmp_path, monkeypatch):
    """The random-weight VLM answers nonsense: most answers fail to parse and repeat the stream's
    last reward (fallback=previous). Its state is per env and view: each stream's previous frame
    (relative mode), the last reward, and the answer counters, which end in metrics.json."""
    overrides = [
        *FAST,
        *MONITOR,
        "rm=vlm_tiny",
        "rm.mode=relative",
        "few_shot=none",
        "scoring.views=[front,side]",
        "n_envs=2",
        "total_timesteps=160",
        "env.algo_kwargs.sac.learning_starts=60",
        "task.curve_every=50",
        "task.checkpoint.every=0",
    ]
    _run(overrides, tmp_path / "straight")
    stopped = _interrupted_then_resumed(overrides, tmp_path / "resumed", monkeypatch, stop_at=80)
    assert _mid_episode(stopped)
    straight, resumed = _outcome(tmp_path / "straight", "SAC"), _outcome(tmp_path / "resumed", "SAC")
    _assert_same(resumed, straight)
    counted = {k: v for k, v in straight["metrics"].items() if k.startswith("rm/")}
    assert counted and any(v for v in counted.values()), counted


@pytest.mark.slow  # subprocess, multirun or long: the slow tier (make test-slow)
def test_subproc_vec_env_resumes_exactly(tmp_path, monkeypatch):
    """env.vec_env=subproc: the sub-envs live in worker processes and answer state() from there."""
    overrides = [
        *CARTPOLE,
        "algo=a2c",
        "rm=ground_truth",
        "n_envs=2",
        "env.vec_env=subproc",
        "total_timesteps=400",
        "eval.n_episodes=2",
        "task.curve_every=50",
    ]
    _run(overrides, tmp_path / "straight")
    stopped = _interrupted_then_resumed(
        overrides, tmp_path / "resumed", monkeypatch, stop_at=216, signum=signal.SIGUSR1
    )
    assert _mid_episode(stopped)
    _assert_same(_outcome(tmp_path / "resumed", "A2C"), _outcome(tmp_path / "straight", "A2C"))


def test_checkpoint_of_the_old_format_is_refused_in_one_line(tmp_path, capsys):
    from vlmrm_exp.errors import RunInterrupted
    from vlmrm_exp.learn.checkpoint import FORMAT_VERSION, CheckpointError

    with zipfile.ZipFile(tmp_path / "checkpoint.zip", "w") as zf:
        zf.writestr("meta.json", json.dumps({"version": FORMAT_VERSION - 1, "num_timesteps": 100}))
    with pytest.raises(RunInterrupted) as refused:  # the reader's error ends the run with exit 2
        _run(FAST, tmp_path)
    assert refused.value.code == 2 and isinstance(refused.value.__cause__, CheckpointError)
    assert not issubclass(CheckpointError, SystemExit)  # a reader raises; the run decides the exit
    lines = capsys.readouterr().err.strip().splitlines()
    assert (
        len(lines) == 1
        and f"format version {FORMAT_VERSION - 1}, this code reads version {FORMAT_VERSION}" in lines[0]
    )


def test_a_slurm_job_whose_reward_model_is_lost_requeues_itself_a_bounded_number_of_times(tmp_path):
    """requeue_slurm_job runs `scontrol requeue <job>` while SLURM_RESTART_COUNT < the limit (an
    `scontrol` on PATH that records its arguments stands in here; tests/test_slurm.py runs the real
    one), and never outside SLURM."""
    import os
    import stat

    from vlmrm_exp.learn.requeue import requeue_slurm_job

    calls = tmp_path / "calls"
    fake = tmp_path / "scontrol"
    fake.write_text(f'#!/bin/sh\necho "$@" >> {calls}\n')
    fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
    path = {"PATH": f"{tmp_path}:{os.environ['PATH']}"}
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("PATH", path["PATH"])
        assert requeue_slurm_job(3, {}) == ""  # not a SLURM job
        first = requeue_slurm_job(3, {"SLURM_JOB_ID": "41"})
        third = requeue_slurm_job(3, {"SLURM_JOB_ID": "41", "SLURM_RESTART_COUNT": "2"})
        spent = requeue_slurm_job(3, {"SLURM_JOB_ID": "41", "SLURM_RESTART_COUNT": "3"})
    assert (
        first == "; SLURM job 41 requeued (1 of task.checkpoint.requeues=3): it resumes from the checkpoint"
    )
    assert third.startswith("; SLURM job 41 requeued (3 of")
    assert spent == "; SLURM job 41 not requeued: requeued 3 times already (task.checkpoint.requeues=3)"
    assert calls.read_text().splitlines() == ["requeue 41", "requeue 41"]


def test_a_signal_that_arrives_while_the_reward_model_is_lost_stops_the_run_as_the_signal(
    tmp_path, capsys, monkeypatch
):
    """The backend gives up waiting for its server when a pre-emption signal is pending; the run
    then checkpoints and exits as for the signal (143, handed on to submitit's handler), not 75."""
    import signal

    from vlmrm_exp import errors
    from vlmrm_exp.errors import RunInterrupted
    from vlmrm_exp.run import run

    calls = {"n": 0}
    score = DepthBlindReward.score

    def lost_under_sigterm(self, batch):
        calls["n"] += 1
        if calls["n"] > 40:
            errors.SIGNAL_CATCHERS[-1].received = signal.SIGTERM  # arrived while the server was waited for
            raise RewardModelUnavailable("vLLM server lost; a stop signal arrived while waiting for it")
        return score(self, batch)

    cfg = compose(FAST + ["task.checkpoint.every=0"])
    with monkeypatch.context() as patch:
        patch.setattr(DepthBlindReward, "score", lost_under_sigterm)
        with pytest.raises(RunInterrupted) as stop:
            run(cfg, tmp_path)
    assert stop.value.code == 143
    assert (
        capsys.readouterr()
        .err.strip()
        .splitlines()[-1]
        .startswith("interrupted by SIGTERM at step 80/300: checkpoint saved")
    )
    assert _meta(tmp_path)["num_timesteps"] == 40 * N_ENVS and not errors.SIGNAL_CATCHERS
