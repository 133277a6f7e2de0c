"""experiment=study (the study's protocol: its algorithm per env, learning rate, evaluation targets,
appendix prompts, one camera) and experiment=study_scale (the same at its 128 envs) compose and
validate on this CPU; a run under them with another algorithm is refused; a run says which of its
settings are the paper's and which are ours."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hydra.errors import MissingConfigException

from tests.conftest import compose
from vlmrm_exp.config import ConfigError, validate
from vlmrm_exp.learn import algo_kwargs
from vlmrm_exp.presets import protocol_notes
from vlmrm_exp.run import PROTOCOL_FILE, run

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    "env,rm,algo,her,camera,style",
    [
        # Section 4.1: "A2C for CartPole, PPO for the discrete environments (Minigrid and Taxi), and
        # DDPG+HER for FetchReach, using learning rates of 0.0005"
        ("cartpole", "ground_truth", "a2c", False, "fixed", "verbatim"),
        ("cartpole", "qwen25vl", "a2c", False, "fixed", "verbatim"),
        ("minigrid", "gemma3", "ppo", False, "fixed", "ours"),  # no MiniGrid prompt in the appendix
        ("taxi", "gemma3", "ppo", False, "fixed", "ours"),
        ("fetch_reach", "ground_truth", "ddpg_her", True, "study45", "verbatim"),
        # a VLM reward on FetchReach: DDPG without HER (our choice: HER cannot relabel it)
        ("fetch_reach", "gemma3", "ddpg", False, "study45", "verbatim"),
        ("fetch_reach", "vlm_tiny", "ddpg", False, "study45", "verbatim"),
        ("fetch_reach", "depth_blind", "ddpg", False, "study45", "verbatim"),
    ],
)
def test_study_composes_the_papers_algorithm_and_learning_rate(env, rm, algo, her, camera, style):
    cfg = compose(["experiment=study", f"env={env}", f"rm={rm}"], shrink=False)
    validate(cfg)  # the VLMs' weights are not needed to validate
    assert cfg.algo.name == algo and bool(cfg.algo.get("her")) is her
    assert cfg.algo._target_ == {"a2c": "stable_baselines3.A2C", "ppo": "stable_baselines3.PPO"}.get(
        algo, "stable_baselines3.DDPG"
    )
    assert algo_kwargs(cfg)["learning_rate"] == 0.0005  # what the learner gets, env tuning included
    assert cfg.eval.n_episodes == 100  # Section 5.3.3: "We sampled 100 random target locations"
    assert (cfg.camera.name, cfg.prompt.style) == (camera, style)
    # the env's own CPU scale: experiment=study_scale has the paper's
    base = compose([f"env={env}"], shrink=False)
    assert (cfg.n_envs, cfg.total_timesteps) == (base.n_envs, base.total_timesteps)


@pytest.mark.parametrize(
    "env,algo,rm,steps",
    [
        ("cartpole", "a2c", "qwen25vl", 500_000),
        ("minigrid", "ppo", "gemma3", 500_000),
        ("taxi", "ppo", "gemma3", 1_000_000),
        ("fetch_reach", "ddpg", "gemma3", 1_000_000),
        ("fetch_reach", "ddpg_her", "ground_truth", 1_000_000),
    ],
)
def test_study_scale_is_the_protocol_at_128_envs(env, algo, rm, steps):
    cfg = compose(["experiment=study_scale", f"env={env}", f"rm={rm}"], shrink=False)
    validate(cfg)
    assert cfg.n_envs == 128 and cfg.eval.n_envs == 128 and cfg.total_timesteps == steps
    assert cfg.algo.name == algo and cfg.eval.n_episodes == 100
    kwargs = algo_kwargs(cfg)
    assert kwargs["learning_rate"] == 0.0005
    if cfg.algo.name == "ppo":
        assert kwargs["n_steps"] * cfg.n_envs == 2048


def test_the_protocol_says_what_is_the_papers_and_what_is_ours(tmp_path):
    notes = protocol_notes(compose(["experiment=study", "rm=gemma3"], shrink=False))
    assert notes[1] == (
        '  algo=ddpg: OUR CHOICE: DDPG without HER. The paper\'s "DDPG+HER for FetchReach" (Section '
        "4.1) was its ground-truth baseline; HER relabels goals through the env's own reward, which a "
        "VLM reward is not, and the paper does not say what trained its VLM runs"
    )
    assert notes[2] == '  learning_rate=0.0005: the paper\'s ("using learning rates of 0.0005", Section 4.1)'
    assert "  prompt.style=verbatim: the paper's appendix A.3 prompt, exactly" in "\n".join(notes)
    assert notes[-1].startswith("  camera=study45: OUR ASSUMPTION")
    gt = protocol_notes(compose(["experiment=study", "rm=ground_truth"], shrink=False))
    assert (
        gt[1]
        == '  algo=ddpg_her: the paper\'s ("DDPG+HER for FetchReach", Section 4.1), its ground-truth baseline'
    )
    changed = protocol_notes(compose(["experiment=study", "env=taxi", "algo.kwargs.learning_rate=0.001"]))
    assert changed[2].startswith("  learning_rate=0.001: OURS: the paper used 0.0005")
    assert protocol_notes(compose([])) == []  # no preset, nothing to say
    # every task under the preset writes them into its run dir before it starts (and prints them
    # when verbose): here one that then stops at once, for want of its multirun dir
    cfg = compose(["experiment=study", "env=cartpole", "task=report"])
    with pytest.raises(ConfigError, match="task.multirun_dir is not set"):
        run(cfg, tmp_path)
    assert (tmp_path / PROTOCOL_FILE).read_text() == "\n".join(protocol_notes(cfg)) + "\n"


def test_the_study_presets_refuse_other_algorithms_and_envs():
    with pytest.raises(ConfigError) as e:
        validate(compose(["experiment=study", "algo=sac"], shrink=False))
    assert str(e.value) == (
        "experiment=study: the study trained env=fetch_reach with algo=ddpg_her or algo=ddpg, not "
        "algo=sac; leave algo out (the preset picks the study's, conf/algo/study/fetch_reach.yaml)"
    )
    with pytest.raises(ConfigError, match="HER relabels goals"):  # the paper's HER, not on a VLM reward
        validate(compose(["experiment=study_scale", "rm=gemma3", "algo=ddpg_her"], shrink=False))
    with pytest.raises(MissingConfigException, match="algo/study/pendulum"):  # not one of its envs
        compose(["experiment=study", "env=pendulum"], shrink=False)


@pytest.mark.slow  # subprocess, multirun or long: the slow tier (make test-slow)
def test_study_scale_refuses_other_algorithms_in_one_line(tmp_path):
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
        "config error: experiment=study_scale: the study trained env=cartpole with algo=a2c, not "
        "algo=ppo; leave algo out (the preset picks the study's, conf/algo/study/cartpole.yaml)"
    )


def test_study_scale_cfg_job_from_the_command_line():
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "vlmrm_exp",
            "experiment=study_scale",
            "env=fetch_reach",
            "rm=gemma3",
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
    assert job["algo"]["kwargs"]["learning_rate"] == 5e-4 and "her" not in job["algo"]
    assert job["prompt"]["style"] == "verbatim" and job["eval"]["n_episodes"] == 100


def test_camera_sweep_and_split45_differ_from_study45_in_direction_only():
    """camera=split45's two views and every arm of experiment=camera_sweep keep study45's distance
    and lookat; split45's azimuths are study45's +-45 degrees at its elevation."""
    from omegaconf import OmegaConf

    study = compose(["env=fetch_reach", "camera=study45"]).camera.views.study45
    split = compose(["env=fetch_reach", "camera=split45"]).camera
    assert split.mode == "split" and list(split.views) == ["study45_left", "study45_right"]
    left, right = split.views.study45_left, split.views.study45_right
    assert (left.azimuth, right.azimuth) == (study.azimuth - 45, study.azimuth + 45)
    for view in (left, right):
        assert (view.elevation, view.distance, list(view.lookat)) == (
            study.elevation,
            study.distance,
            list(study.lookat),
        )
    sweep = OmegaConf.load(Path(__file__).parents[1] / "sweeps" / "camera_sweep.yaml").hydra.sweeper.params
    azimuths = [float(a) for a in sweep["env.views.study45.azimuth"].split(",")]
    elevations = [float(e) for e in sweep["env.views.study45.elevation"].split(",")]
    assert len(azimuths) >= 4 and len(elevations) >= 2 and study.azimuth in azimuths
    arm = compose(
        ["experiment=camera_sweep", "env.views.study45.azimuth=225", "env.views.study45.elevation=-40"]
    )
    view = arm.camera.views.study45
    assert (view.azimuth, view.elevation, view.distance) == (225.0, -40.0, study.distance)
