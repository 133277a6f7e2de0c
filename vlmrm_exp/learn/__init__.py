"""Build the SB3 learner from the algo config (plus the env's tuned values for that algo)."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from hydra.utils import get_class
from omegaconf import DictConfig, OmegaConf

from vlmrm_exp.config import algo_kwargs, algo_setting
from vlmrm_exp.rewards.scoring import Scoring

__all__ = ["algo_gamma", "algo_kwargs", "build_model"]


def algo_gamma(cfg: DictConfig) -> float:
    """The discount the learner trains with: its kwargs' gamma (the env's tuning included), else
    the SB3 class's own default."""
    return float(algo_setting(cfg, "gamma"))


def build_model(cfg: DictConfig, venv, device: str, tensorboard_log: str | None = None):
    algo = cfg.algo
    cls = get_class(algo._target_)
    kwargs = algo_kwargs(cfg)
    policy = algo.policy
    if policy == "auto":
        policy = "MultiInputPolicy" if isinstance(venv.observation_space, spaces.Dict) else "MlpPolicy"
    if algo.get("action_noise_std"):
        from stable_baselines3.common.noise import NormalActionNoise

        n = venv.action_space.shape[0]
        kwargs["action_noise"] = NormalActionNoise(np.zeros(n), algo.action_noise_std * np.ones(n))
    if algo.get("her"):
        from stable_baselines3 import HerReplayBuffer

        kwargs["replay_buffer_class"] = HerReplayBuffer
        kwargs["replay_buffer_kwargs"] = OmegaConf.to_container(algo.her, resolve=True)
    scoring = Scoring.of(cfg)
    if scoring.interpolates and not algo.get("on_policy", False):
        from vlmrm_exp.learn.held_back import HeldBackDictReplayBuffer, HeldBackReplayBuffer

        dict_obs = isinstance(venv.observation_space, spaces.Dict)
        kwargs["replay_buffer_class"] = HeldBackDictReplayBuffer if dict_obs else HeldBackReplayBuffer
        kwargs["replay_buffer_kwargs"] = {"hold": scoring.every_k - 1}
    return cls(
        policy, venv, seed=cfg.seed, device=device, verbose=0, tensorboard_log=tensorboard_log, **kwargs
    )
