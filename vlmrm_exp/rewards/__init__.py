"""Reward models behind one interface (``RewardModel.score(RewardBatch) -> rewards``).

Each ``conf/rm/*.yaml`` names its class in ``_target_``; the keys of ``conf/rm_common``
(``WRAPPER_KEYS``) belong to the pipeline, the rest are the constructor's keyword arguments.
"""

from __future__ import annotations

from hydra.utils import get_method, instantiate
from omegaconf import DictConfig, OmegaConf

from vlmrm_exp.rewards.base import RewardBatch, RewardModel, RewardModelUnavailable, RewardSetup

# Reward-model wrappers that compose with any model, applied in this order when their rm key
# is set (not null/false/0): rm key -> "module.function" called as fn(model, value, rm_cfg, setup).
COMPOSERS: dict[str, str] = {
    "cache_size": "vlmrm_exp.rewards.cache.wrap",  # exact frame cache, bounded LRU (issue 3)
    "precompute": "vlmrm_exp.rewards.table.wrap",  # lookup table over a discrete env's states (issue 3)
    "views": "vlmrm_exp.rewards.ensemble.multi_view",  # multi-view ensemble (issue 5)
    "gt_mix": "vlmrm_exp.rewards.ensemble.ground_truth_mix",  # ground-truth verification mix (issue 5)
}
# Keys that only configure a composer (its factory reads them from the rm config).
COMPOSER_OPTIONS: tuple[str, ...] = ("combine", "gt_scale", "table_dir")

WRAPPER_KEYS = ("name", "every_k", "fill", *COMPOSERS, *COMPOSER_OPTIONS)

__all__ = [
    "COMPOSERS",
    "WRAPPER_KEYS",
    "RewardBatch",
    "RewardModel",
    "RewardModelUnavailable",
    "RewardSetup",
    "build_reward_model",
    "model_kwargs",
]


def model_kwargs(rm_cfg: DictConfig) -> dict:
    """The rm config without the pipeline's keys: ``_target_`` plus the constructor's arguments."""
    d = OmegaConf.to_container(rm_cfg, resolve=True)
    return {k: v for k, v in d.items() if k not in WRAPPER_KEYS}


def build_reward_model(rm_cfg: DictConfig, setup: RewardSetup) -> RewardModel:
    # setup is passed after instantiate: as an instantiate kwarg it would be converted to a dict.
    model = instantiate(model_kwargs(rm_cfg), _partial_=True, _convert_="all")(setup=setup)
    for key, factory in COMPOSERS.items():
        value = rm_cfg.get(key)
        if value:
            model = get_method(factory)(model, value, rm_cfg, setup)
    return model
