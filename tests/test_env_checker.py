"""Every env as the pipeline wraps it (Monitor, RewardInputs, frames for the reward model) passes
SB3's own env checker, goal-env methods included."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from stable_baselines3.common.env_checker import check_env

from tests.conftest import compose
from vlmrm_exp.render import make_env

ENVS = ["cartpole", "pendulum", "minigrid", "taxi", "fetch_reach"]


@pytest.mark.parametrize("env_name", ENVS)
def test_wrapped_env_passes_sb3_check_env(env_name):
    cfg = compose([f"env={env_name}"])
    env = make_env(cfg, rank=0, need_frames=True)
    try:
        with warnings.catch_warnings():
            # its advice on spaces (symmetric Box actions, a CnnPolicy's minimum image size) is no failure
            warnings.simplefilter("ignore", UserWarning)
            check_env(env, warn=True, skip_render_check=False)
        env.reset(seed=0)
        _, _, _, _, info = env.step(env.action_space.sample())
        assert info["frame"].shape == (*cfg.env.render_size, 3) and info["frame"].dtype == np.uint8
        if env_name == "fetch_reach":  # the goal env's methods reach through our wrappers
            base = env.unwrapped
            goal = base.goal
            assert env.compute_reward(goal, goal, {}) == base.compute_reward(goal, goal, {}) == 0.0
            assert env.compute_terminated(goal, goal, {}) == base.compute_terminated(goal, goal, {})
            assert env.compute_truncated(goal, goal, {}) == base.compute_truncated(goal, goal, {})
        else:
            assert not hasattr(env, "compute_reward")
    finally:
        env.close()
