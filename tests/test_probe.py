"""The probe's geometry and its verdict on the depth-blind reward (real MuJoCo placements)."""

import csv
import json

import numpy as np
import pytest

from tests.conftest import compose
from vlmrm_exp.analysis.probe import correlations, depth_offset, lateral_offset
from vlmrm_exp.config import ConfigError
from vlmrm_exp.envs.cameras import Camera
from vlmrm_exp.rewards.base import RewardModel
from vlmrm_exp.run import run

FOVY, SIZE = 45.0, (224, 224)
FRONT = Camera("front", 180.0, -20.0, 1.6, (1.3, 0.75, 0.55))
SIDE = Camera("side", 90.0, -20.0, 1.6, (1.3, 0.75, 0.55))


class FrameMeanReward(RewardModel):
    """A pixel model for tests: the mean brightness of the frame (it only needs frames)."""

    needs_frames = True

    def __init__(self, setup=None):
        super().__init__()

    def score(self, batch):
        return batch.frames.reshape(len(batch), -1).mean(axis=1).astype(np.float32)


def _depth(cam, p):
    return (np.asarray(p) - cam.position) @ cam.forward


@pytest.mark.parametrize("cam", [FRONT, SIDE])
def test_lateral_offsets_keep_camera_depth_and_depth_offsets_keep_pixel(cam):
    rng = np.random.default_rng(0)
    for _ in range(50):
        target = rng.uniform([1.2, 0.6, 0.45], [1.49, 0.9, 0.68])
        radius = rng.uniform(0.01, 0.15)
        lat = lateral_offset(rng, target, cam, radius, None)
        assert np.linalg.norm(lat - target) == pytest.approx(radius)
        assert _depth(cam, lat) == pytest.approx(_depth(cam, target), abs=1e-9)
        dep = depth_offset(rng, target, cam, radius, None)
        assert np.linalg.norm(dep - target) == pytest.approx(radius)
        np.testing.assert_allclose(cam.project(dep, SIZE, FOVY), cam.project(target, SIZE, FOVY), atol=1e-9)


def test_correlations_need_variation():
    assert correlations([1, 1, 1], [0.1, 0.2, 0.3])["pearson"] is None
    r = correlations([-1, -2, -3, -4], [0.1, 0.2, 0.3, 0.4])
    assert r["n"] == 4 and r["pearson"] == pytest.approx(1.0) and r["spearman"] == pytest.approx(1.0)


def test_probe_depth_blind_sees_lateral_not_depth(tmp_path):
    cfg = compose(["task=probe", "task.n_states=25"])
    result = run(cfg, tmp_path)
    lateral, depth = result["setups"]["lateral"], result["setups"]["depth"]
    assert lateral["n"] == depth["n"] == result["setups"]["random"]["n"] == 25
    assert lateral["pearson"] > 0.95 and lateral["spearman"] > 0.95
    assert depth["pearson"] is None or abs(depth["pearson"]) < 0.5
    assert max(lateral["max_landing_error"], depth["max_landing_error"]) <= cfg.task.max_landing_error
    assert json.loads((tmp_path / "probe.json").read_text())["setups"]["lateral"]["n"] == 25
    assert (tmp_path / "probe.png").is_file() and (tmp_path / "probe_views.png").is_file()
    # The ACTUAL placements keep the geometry: lateral at the target's depth, depth on its pixel.
    rows = list(csv.DictReader((tmp_path / "probe_states.csv").read_text().splitlines()))
    for row in rows:
        g = np.array([float(row[f"gripper_{a}"]) for a in "xyz"])
        t = np.array([float(row[f"target_{a}"]) for a in "xyz"])
        if row["setup"] == "lateral":
            assert abs(_depth(FRONT, g) - _depth(FRONT, t)) < 0.005
        if row["setup"] == "depth":
            assert np.linalg.norm(FRONT.project(g, SIZE, FOVY) - FRONT.project(t, SIZE, FOVY)) < 1.0
            assert -1.0 < float(row["reward"]) <= 0.0  # under a pixel away, whatever the 3D distance
    # The depth setup spans real distances, so a model blind to them is what the probe exposes.
    assert depth["distance_range"][1] > 0.1
    views = result["consistency"]
    assert views["views"] == ["front", "side", "fixed"] and views["mean_view_std"] > 0


def test_probe_renders_frames_for_pixel_models(tmp_path):
    cfg = compose(["task=probe", "task.n_states=3", "task.setups=[lateral]", "task.views=[front,side]",
                   "rm._target_=tests.test_probe.FrameMeanReward", "~rm.scale"])
    result = run(cfg, tmp_path)
    rows = list(csv.DictReader((tmp_path / "probe_states.csv").read_text().splitlines()))
    assert len(rows) == 3 and result["setups"]["lateral"]["n"] == 3
    # Different cameras render different frames of the same state.
    assert all(float(r["reward_front"]) != float(r["reward_side"]) for r in rows)


def test_probe_rejects_envs_without_a_gripper(tmp_path):
    with pytest.raises(ConfigError, match="task=probe"):
        run(compose(["env=cartpole", "task=probe"]), tmp_path)
