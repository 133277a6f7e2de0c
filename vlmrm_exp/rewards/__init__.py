"""Reward models behind one interface (``RewardModel.score(RewardBatch) -> rewards``).

Each ``conf/rm/*.yaml`` names its class in ``_target_``; the keys in ``WRAPPER_KEYS`` belong
to the VecEnv wrapper, the rest are the constructor's keyword arguments.
"""

from __future__ import annotations

from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from vlmrm_exp.rewards.base import RewardBatch, RewardModel, RewardSetup

WRAPPER_KEYS = ("name", "every_k", "fill")

__all__ = ["RewardBatch", "RewardModel", "RewardSetup", "WRAPPER_KEYS", "build_reward_model", "model_kwargs"]


def model_kwargs(rm_cfg: DictConfig) -> dict:
    """The rm config without the wrapper's keys: ``_target_`` plus the constructor's arguments."""
    d = OmegaConf.to_container(rm_cfg, resolve=True)
    return {k: v for k, v in d.items() if k not in WRAPPER_KEYS}


def build_reward_model(rm_cfg: DictConfig, setup: RewardSetup) -> RewardModel:
    return instantiate(model_kwargs(rm_cfg), setup=setup, _convert_="all")
