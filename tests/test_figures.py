"""The study's figures and tables from real multirun dirs (real rendering, tiny step counts):
Figure 2 (task=landscape_figure), Figure 5 (task=training_curves), Section 5.1.1
(experiment=env_rm + task=success_table), and their one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from tests.conftest import compose
from vlmrm_exp.config import ConfigError
from vlmrm_exp.run import run

ROOT = Path(__file__).resolve().parents[1]
QUIET = ["task.progress_bar=false", "verbose=false", "++task.video.n_episodes=0"]


def _multirun(args: list[str], sweep_dir: Path) -> None:
    out = subprocess.run(
        [sys.executable, "-m", "vlmrm_exp", "-m", *args, *QUIET, f"hydra.sweep.dir={sweep_dir}"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr[-3000:]


@pytest.fixture(scope="module")
def env_rm_dir(tmp_path_factory) -> Path:
    """experiment=env_rm on CartPole with the random-weight CLIP, both few_shot arms, 2 seeds (4 jobs)."""
    d = tmp_path_factory.mktemp("env_rm") / "sweep"
    _multirun(
        [
            "experiment=env_rm",
            "env=cartpole",
            "rm=clip_tiny",
            "seed=0,1",
            "total_timesteps=320",
            "task.curve_every=80",
            "eval.n_episodes=2",
            "n_envs=4",
        ],
        d,
    )
    return d


@pytest.mark.slow  # subprocess, multirun or long: the slow tier (make test-slow)
def test_env_rm_preset_sweeps_few_shot_and_the_success_table_reads_it(env_rm_dir, tmp_path):
    jobs = sorted(p for p in env_rm_dir.iterdir() if (p / "metrics.json").is_file())
    assert len(jobs) == 4
    arms = {yaml.safe_load((j / "config.yaml").read_text())["few_shot"]["name"] for j in jobs}
    assert arms == {"none", "cartpole"}
    result = run(compose(["task=success_table", f"task.multirun_dir={env_rm_dir}"]), tmp_path)
    # CLIP is shown no examples, so both few_shot arms are the same zero-shot experiment: one row,
    # one result per seed, from the few_shot=none runs.
    (row,) = result["rows"]
    zero_shot = [
        j for j in jobs if yaml.safe_load((j / "config.yaml").read_text())["few_shot"]["name"] == "none"
    ]
    values = [json.loads((j / "metrics.json").read_text())["success_rate"] for j in zero_shot]
    assert (row["env"], row["rm"], row["few_shot"], row["n"]) == ("cartpole", "clip_tiny", "zero-shot", 2)
    assert row["success_rate"] == pytest.approx(np.mean(values))
    assert row["success_rate_std"] == pytest.approx(np.std(values))
    md = (tmp_path / "success_table.md").read_text()
    assert md.splitlines()[0] == "| env | rm | few_shot | n | success | steps to success | study |"


def test_success_table_calls_few_shot_only_runs_whose_model_was_shown_examples(tmp_path):
    from omegaconf import OmegaConf

    sweep = tmp_path / "sweep"
    jobs = [  # (overrides, success rate)
        (["rm=vlm_tiny", "few_shot=cartpole", "seed=0"], 0.9),
        (["rm=vlm_tiny", "few_shot=cartpole", "seed=1"], 0.7),
        (["rm=vlm_tiny", "few_shot=none", "seed=0"], 0.3),
        # CLIP's few-shot arm is a second run of seed 0's zero-shot experiment: the few_shot=none run counts
        (["rm=clip_tiny", "few_shot=cartpole", "seed=0"], 0.6),
        (["rm=clip_tiny", "few_shot=none", "seed=0"], 0.1),
        (["rm=clip_tiny", "few_shot=none", "seed=1"], 0.5),
    ]
    for i, (overrides, success) in enumerate(jobs):
        job = sweep / str(i)
        job.mkdir(parents=True)
        OmegaConf.save(compose(["env=cartpole", *overrides]), job / "config.yaml", resolve=True)
        (job / "metrics.json").write_text(json.dumps({"success_rate": success}))
    result = run(
        compose(["task=success_table", f"task.multirun_dir={sweep}", "verbose=false"]), tmp_path / "t"
    )
    rows = {(r["rm"], r["few_shot"]): (r["n"], round(r["success_rate"], 9)) for r in result["rows"]}
    assert rows == {
        ("vlm_tiny", "few-shot"): (2, 0.8),
        ("vlm_tiny", "zero-shot"): (1, 0.3),
        ("clip_tiny", "zero-shot"): (2, 0.3),
    }


def test_steps_to_success_is_where_the_level_is_reached_and_held_per_seed(tmp_path):
    """Seed 0 holds 0.8 from 3000 steps, seed 1 from 5000 (a lucky 1.0 at 1000 that fell back does
    not count), seed 2 never: mean 4000 over 2 of 3; at level 0.5 the holds start earlier."""
    from omegaconf import OmegaConf

    sweep = tmp_path / "sweep"
    curves = {
        0: [0.1, 0.5, 0.8, 0.9],  # 0.8 itself counts
        1: [1.0, 0.2, 0.4, 0.79, 0.95],
        2: [0.3, 0.9, 0.7],
    }
    for seed, rates in curves.items():
        job = sweep / str(seed)
        job.mkdir(parents=True)
        OmegaConf.save(
            compose(["env=cartpole", "rm=ground_truth", f"seed={seed}"]), job / "config.yaml", resolve=True
        )
        (job / "metrics.json").write_text(json.dumps({"success_rate": 1.0}))
        curve = [{"timesteps": 1000 * (i + 1), "gt_success_rate": r} for i, r in enumerate(rates)]
        (job / "training_curve.json").write_text(json.dumps(curve))
    (row,) = run(
        compose(["task=success_table", f"task.multirun_dir={sweep}", "verbose=false"]), tmp_path / "t"
    )["rows"]
    assert sorted(row["steps_to_success"]) == [3000, 5000] and row["steps to success"] == "4000 (2/3 seeds)"
    (low,) = run(
        compose(
            ["task=success_table", f"task.multirun_dir={sweep}", "verbose=false", "task.success_level=0.5"]
        ),
        tmp_path / "t2",
    )["rows"]
    assert sorted(low["steps_to_success"]) == [2000, 2000, 4000]
    assert "| 4000 (2/3 seeds) |" in (tmp_path / "t" / "success_table.md").read_text()


@pytest.mark.slow  # reads the multirun of env_rm_dir
def test_training_curves_are_the_mean_and_spread_over_seeds(env_rm_dir, tmp_path):
    result = run(compose(["task=training_curves", f"task.multirun_dir={env_rm_dir}"]), tmp_path)
    assert result["group_keys"] == ["few_shot"]  # env, rm and experiment are equal in every job
    assert (tmp_path / "training_curves.png").is_file()
    curves = {}
    for job in env_rm_dir.iterdir():
        if (job / "training_curve.json").is_file():
            shots = "none" if "few_shot=none" in job.name else "env"
            curves.setdefault(shots, []).append(json.loads((job / "training_curve.json").read_text()))
    for g in result["groups"]:
        runs = curves["none" if g["few_shot"] == "none" else "env"]
        assert g["n_runs"] == len(runs) == 2
        steps = [p["timesteps"] for p in runs[0]]
        assert steps == [p["timesteps"] for p in runs[1]] == g["timesteps"]  # same grid: no interpolation
        for metric in ("gt_success_rate", "rm_episode_return", "gt_episode_return"):
            values = np.array([[p[metric] for p in c] for c in runs])
            np.testing.assert_allclose(g[f"{metric}_mean"], values.mean(axis=0))
            np.testing.assert_allclose(g[f"{metric}_std"], values.std(axis=0))


def test_curve_stats_interpolate_inside_each_runs_range_only():
    from vlmrm_exp.analysis.figures import curve_stats

    a = [{"timesteps": 0, "m": 0.0}, {"timesteps": 10, "m": 1.0}]
    b = [{"timesteps": 5, "m": 2.0}, {"timesteps": 15, "m": 4.0}]
    steps, mean, std, n = curve_stats([a, b], "m")
    assert steps.tolist() == [0, 5, 10, 15]
    # step 5: a at 0.5, b at 2; step 10: a at 1, b at 3; steps 0 and 15 have one run each
    np.testing.assert_allclose(mean, [0.0, 1.25, 2.0, 4.0])
    np.testing.assert_allclose(std, [0.0, 0.75, 1.0, 0.0])
    assert n.tolist() == [1, 2, 2, 1]


@pytest.mark.slow  # subprocess, multirun or long: the slow tier (make test-slow)
def test_landscape_figure_draws_every_job_of_an_alpha_sweep(tmp_path):
    sweep = tmp_path / "alpha"
    _multirun(
        ["experiment=alpha_search", "task=landscape", "env=cartpole", "rm=clip_tiny", "task.points=5"], sweep
    )
    result = run(compose(["task=landscape_figure", f"task.multirun_dir={sweep}"]), tmp_path / "fig")
    (panel,) = result["panels"]
    assert panel["varying"] == ["alpha"] and len(panel["curves"]) == 5
    alphas = sorted(float(c["label"].split("=")[1]) for c in panel["curves"])
    assert alphas == [0.0, 0.25, 0.5, 0.75, 1.0]
    for c in panel["curves"]:
        r = np.array(c["rewards"])
        np.testing.assert_allclose(c["shown"], (r - r.min()) / (r.max() - r.min()))
    assert (tmp_path / "fig" / "landscape_figure.png").is_file()


@pytest.mark.slow  # subprocess, multirun or long: the slow tier (make test-slow)
def test_figure_tasks_name_what_is_missing(env_rm_dir, tmp_path):
    with pytest.raises(ConfigError, match="no job dir there has a landscape.json"):
        run(compose(["task=landscape_figure", f"task.multirun_dir={env_rm_dir}"]), tmp_path)
    with pytest.raises(ConfigError, match="no such directory"):
        run(compose(["task=training_curves", f"task.multirun_dir={tmp_path / 'missing'}"]), tmp_path)
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "vlmrm_exp",
            "task=success_table",
            f"task.multirun_dir={tmp_path}",
            f"hydra.run.dir={tmp_path / 'r'}",
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [
        f"config error: task.multirun_dir={tmp_path}: no job dir there has a "
        "metrics.json (made by python -m vlmrm_exp -m experiment=env_rm)"
    ]
