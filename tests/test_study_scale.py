"""experiment=study_scale composes and validates on this CPU: the study's 128 envs, learning
rate, algorithm per env and our step counts; a run under it with another algorithm is refused."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from tests.conftest import compose
from vlmrm_exp.config import ConfigError, validate
from vlmrm_exp.learn import algo_kwargs

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    "env,algo,rm,steps",
    [
        ("cartpole", None, "qwen25vl", 500_000),
        ("minigrid", None, "gemma3", 500_000),
        ("taxi", None, "gemma3", 1_000_000),
        ("fetch_reach", "ddpg", "gemma3", 1_000_000),
        ("fetch_reach", "ddpg_her", "ground_truth", 1_000_000),
    ],
)
def test_study_scale_composes_with_the_studys_algorithms(env, algo, rm, steps):
    overrides = ["experiment=study_scale", f"env={env}", f"rm={rm}"] + ([f"algo={algo}"] if algo else [])
    cfg = compose(overrides, shrink=False)
    validate(cfg)  # the VLMs' weights are not needed to validate
    assert cfg.n_envs == 128 and cfg.eval.n_envs == 128 and cfg.total_timesteps == steps
    assert cfg.algo.name == {"cartpole": "a2c", "minigrid": "ppo", "taxi": "ppo"}.get(env, algo)
    kwargs = algo_kwargs(cfg)
    assert kwargs["learning_rate"] == 5e-4
    if cfg.algo.name == "ppo":
        assert kwargs["n_steps"] * cfg.n_envs == 2048


@pytest.mark.slow  # subprocess, multirun or long: the slow tier (make test-slow)
def test_study_scale_refuses_other_algorithms_in_one_line(tmp_path):
    with pytest.raises(ConfigError, match="add algo=ddpg"):
        validate(compose(["experiment=study_scale", "rm=gemma3"], shrink=False))  # FetchReach's SAC default
    with pytest.raises(
        ConfigError, match="the study trained env=cartpole,minigrid,taxi,fetch_reach, not env=pendulum"
    ):
        validate(compose(["experiment=study_scale", "env=pendulum"], shrink=False))
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "vlmrm_exp",
            "experiment=study_scale",
            "env=cartpole",
            "algo=ppo",
            f"hydra.run.dir={tmp_path}",
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert out.returncode == 2 and out.stderr.strip() == (
        "config error: experiment=study_scale: the study trained env=cartpole with algo=a2c, not algo=ppo; add algo=a2c"
    )


def test_study_scale_cfg_job_from_the_command_line():
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "vlmrm_exp",
            "experiment=study_scale",
            "env=fetch_reach",
            "algo=ddpg",
            "rm=gemma3",
            "camera=study45",
            "--cfg",
            "job",
            "--resolve",
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    job = yaml.safe_load(out.stdout)
    assert (job["n_envs"], job["total_timesteps"], job["algo"]["name"], job["camera"]["name"]) == (
        128,
        1_000_000,
        "ddpg",
        "study45",
    )
    assert job["algo"]["kwargs"]["learning_rate"] == 5e-4
