"""Reward landscapes, MiniGrid heatmaps and the search summary, through vlmrm_exp.run.run."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from tests.conftest import compose
from vlmrm_exp.analysis.landscape import peak_stats
from vlmrm_exp.config import ConfigError
from vlmrm_exp.rewards import RewardBatch
from vlmrm_exp.rewards.scorer import Scorer, observe
from vlmrm_exp.run import run

REPO = Path(__file__).resolve().parents[1]


def test_peak_stats_and_their_sign_convention():
    positive = peak_stats(np.array([1.0, 2.0, 4.0, 1.0]), 2)
    assert positive["peak_ratio"] == pytest.approx(4.0 / 2.0)
    assert positive["peak_ratio_shifted"] == pytest.approx((4 - 1) / (2 - 1))
    assert positive["target_rank"] == 1
    # the same shape shifted below zero: the raw ratio is undefined, the shifted one unchanged
    negative = peak_stats(np.array([1.0, 2.0, 4.0, 1.0]) - 10, 2)
    assert negative["peak_ratio"] is None
    assert negative["peak_ratio_shifted"] == pytest.approx(positive["peak_ratio_shifted"])
    assert peak_stats(np.array([1.0, 3.0, 2.0]), 2)["target_rank"] == 2
    flat = peak_stats(np.zeros(5), 0)
    assert flat["peak_ratio"] is None and flat["peak_ratio_shifted"] is None
    assert (
        peak_stats(np.array([1.0, 5.0, 5.0, 1.0]), [1, 2])["reward_at_target"] == 5.0
    )  # several target states


def test_landscape_writes_its_files_and_scores_the_swept_states(tmp_path):
    cfg = compose(["env=cartpole", "rm=clip_tiny", "task=landscape", "task.points=6"])
    result = run(cfg, tmp_path / "run")
    saved = json.loads((tmp_path / "run" / "landscape.json").read_text())
    assert (tmp_path / "run" / "landscape.png").stat().st_size > 10_000
    assert saved["variable"] == "pole_angle" and saved["goal"] == "vertical pole" and saved["alpha"] == 0.5
    values = np.array(saved["values"])
    assert len(values) == 7 and 0.0 in values and (np.diff(values) > 0).all()  # 6 points + the target
    assert saved["peak_ratio"] == pytest.approx(result["peak_ratio"])
    # each reward is the model's score of the state at that value (same seed, same random weights)
    scorer = Scorer(cfg, tmp_path)
    renderer, model = scorer.renderer, scorer.model
    frames, contexts = observe(renderer, [{"pole_angle": v} for v in values], need_frames=True)
    renderer.close()
    np.testing.assert_allclose(
        saved["rewards"], model.score(RewardBatch(frames, contexts, np.zeros(7))), atol=1e-5
    )


def test_landscape_with_a_state_reading_model_and_other_variables(tmp_path):
    cfg = compose(
        [
            "env=cartpole",
            "rm=ground_truth",
            "task=landscape",
            "task.variable=cart_position",
            "task.points=5",
            "+task.base_state.pole_angle=0.1",
        ]
    )
    saved = run(cfg, tmp_path)
    assert saved["variable"] == "cart_position" and saved["values"][0] == -2.4
    assert saved["peak_ratio"] is None and saved["peak_ratio_shifted"] is None  # the env's reward: all zeros
    pendulum = run(
        compose(["env=pendulum", "rm=clip_tiny", "task=landscape", "task.points=5"]), tmp_path / "p"
    )
    assert pendulum["variable"] == "angle" and pendulum["n_points"] == 5


@pytest.mark.parametrize(
    "overrides, match",
    [
        (
            ["env=cartpole", "task=landscape", "task.variable=pole_velocity"],
            "env=cartpole sweeps pole_angle, cart_pos",
        ),
        (["env=taxi", "task=landscape"], "env=taxi has no sweep"),
        (
            ["env=cartpole", "task=heatmap"],
            "task=heatmap needs a grid of cells: env=minigrid, not env=cartpole",
        ),
    ],
)
def test_bad_landscape_settings_are_config_errors(tmp_path, overrides, match):
    with pytest.raises(ConfigError, match=match):
        run(compose(["rm=ground_truth", *overrides]), tmp_path)


def test_heatmap_writes_one_panel_per_direction(tmp_path):
    cfg = compose(["env=minigrid", "rm=clip_tiny", "task=heatmap"])
    result = run(cfg, tmp_path)
    saved = json.loads((tmp_path / "heatmap.json").read_text())
    assert (tmp_path / "heatmap.png").stat().st_size > 10_000
    assert list(saved["by_direction"]) == ["right", "down", "left", "up"] and saved["n_states"] == 36
    assert saved["goal_cells"] == [[3, 3]]
    # cell [y][x] of panel d is the model's score of the agent at (x, y) facing d (same seed, same weights)
    states = [
        {"agent_pos": [x, y], "agent_dir": d} for d in range(4) for y in range(1, 4) for x in range(1, 4)
    ]
    scorer = Scorer(cfg, tmp_path)
    renderer, model = scorer.renderer, scorer.model
    frames, contexts = observe(renderer, states, need_frames=True)
    renderer.close()
    want = model.score(RewardBatch(frames, contexts, np.zeros(len(states)))).reshape(4, 3, 3)
    assert len(np.unique(want.round(6))) > 1  # states score apart: a transposed panel would show
    for d, panel in enumerate(saved["by_direction"].values()):
        cells = np.array(panel, dtype=float)  # None (walls) -> nan
        assert cells.shape == (5, 5) and np.isnan(cells[0]).all() and np.isnan(cells[:, -1]).all()
        assert np.isnan(cells[-1]).all() and np.isnan(cells[:, 0]).all()
        np.testing.assert_allclose(cells[1:4, 1:4], want[d], atol=1e-5)
    goal = np.mean([saved["by_direction"][d][3][3] for d in saved["by_direction"]])
    assert result["reward_at_target"] == pytest.approx(goal)
    assert saved["reward_min"] <= goal <= saved["reward_max"]


def test_summary_orders_a_multirun_dir_best_first(tmp_path):
    sweep = tmp_path / "sweep"
    for job, alpha in enumerate(("0.0", "0.5", "1.0")):
        job_dir = sweep / f"{job}_rm.alpha={alpha}"
        run(
            compose(["env=cartpole", "rm=clip_tiny", "task=landscape", "task.points=5", f"rm.alpha={alpha}"]),
            job_dir,
        )
        (job_dir / ".hydra").mkdir()
        (job_dir / ".hydra" / "overrides.yaml").write_text(
            yaml.safe_dump([f"rm.alpha={alpha}", "task=landscape"])
        )
    out = tmp_path / "summary"
    result = run(compose(["task=landscape_summary", f"task.multirun_dir={sweep}"]), out)
    with open(out / "landscape_summary.csv") as f:
        rows = list(csv.DictReader(f))
    ratios = [float(r["peak_ratio"]) for r in rows]
    assert result["n_jobs"] == 3 and ratios == sorted(ratios, reverse=True)
    assert {r["rm.alpha"] for r in rows} == {"0.0", "0.5", "1.0"} and "task" not in rows[
        0
    ]  # only what varies
    assert "| peak_ratio |" in (out / "landscape_summary.md").read_text().replace("peak_ratio_shifted", "")


@pytest.mark.slow
def test_alpha_search_from_the_command_line(tmp_path):
    """The real multirun command (5 jobs), then its summary."""
    env = dict(os.environ, HF_HUB_OFFLINE="1")
    sweep = tmp_path / "sweep"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "vlmrm_exp",
            "-m",
            "experiment=alpha_search",
            "task=landscape",
            "env=cartpole",
            "rm=clip_tiny",
            "task.points=5",
            "verbose=false",
            f"hydra.sweep.dir={sweep}",
        ],
        cwd=REPO,
        env=env,
        check=True,
        capture_output=True,
    )
    assert len(list(sweep.glob("*/landscape.json"))) == 5
    subprocess.run(
        [
            sys.executable,
            "-m",
            "vlmrm_exp",
            "task=landscape_summary",
            f"task.multirun_dir={sweep}",
            f"hydra.run.dir={tmp_path / 'summary'}",
        ],
        cwd=REPO,
        env=env,
        check=True,
        capture_output=True,
    )
    with open(tmp_path / "summary" / "landscape_summary.csv") as f:
        assert sorted(r["rm.alpha"] for r in csv.DictReader(f)) == ["0.0", "0.25", "0.5", "0.75", "1.0"]
