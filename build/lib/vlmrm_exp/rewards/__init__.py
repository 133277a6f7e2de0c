"""Reward models behind one interface (``RewardModel.score(RewardBatch) -> rewards``).

Each ``conf/rm/*.yaml`` names its class in ``_target_``; the keys of ``conf/rm_common``
(``WRAPPER_KEYS``) belong to the pipeline, the rest are the constructor's keyword arguments.
Every model declares its ``Capabilities``; each composer has a ``check`` that derives the
composed model's capabilities from the inner one's, or refuses the combination (ConfigError),
so ``validate()`` knows before anything is built what the built model will be.
"""

from __future__ import annotations

from hydra.utils import get_class, get_method, instantiate
from omegaconf import DictConfig, OmegaConf

from vlmrm_exp.rewards.base import (
    Capabilities,
    RewardBatch,
    RewardModel,
    RewardModelUnavailable,
    RewardSetup,
)

# Reward-model wrappers that compose with any model, applied in this order when their rm key
# is set (not null/false/0): rm key -> module with ``check(caps, value, rm_cfg, adapter) ->
# Capabilities`` and ``wrap(model, value, rm_cfg, setup) -> RewardModel``.
COMPOSERS: dict[str, str] = {
    "cache_size": "vlmrm_exp.rewards.cache",  # exact frame cache, bounded LRU
    "precompute": "vlmrm_exp.rewards.table",  # lookup table over a discrete env's states
    "views": "vlmrm_exp.rewards.ensemble",  # multi-view ensemble
    "gt_mix": "vlmrm_exp.rewards.gt_mix",  # ground-truth verification mix
}
# Keys that only configure a composer (its factory reads them from the rm config).
COMPOSER_OPTIONS: tuple[str, ...] = ("combine", "gt_scale", "table_dir")

WRAPPER_KEYS = ("name", "every_k", "fill", *COMPOSERS, *COMPOSER_OPTIONS)

__all__ = [
    "COMPOSERS",
    "WRAPPER_KEYS",
    "Capabilities",
    "RewardBatch",
    "RewardModel",
    "RewardModelUnavailable",
    "RewardSetup",
    "build_reward_model",
    "declared_capabilities",
    "model_kwargs",
]


def model_kwargs(rm_cfg: DictConfig) -> dict:
    """The rm config without the pipeline's keys: ``_target_`` plus the constructor's arguments."""
    d = OmegaConf.to_container(rm_cfg, resolve=True)
    return {k: v for k, v in d.items() if k not in WRAPPER_KEYS}


def _composer(key: str, part: str):
    return get_method(f"{COMPOSERS[key]}.{part}")


def declared_capabilities(rm_cfg: DictConfig, env_name: str) -> Capabilities:
    """What the configured reward model, composers included, depends on, known without building
    it; ConfigError naming the keys when a composer cannot be exact with this model or env."""
    from vlmrm_exp.envs.adapters import adapter_for
    from vlmrm_exp.errors import ConfigError

    kwargs = model_kwargs(rm_cfg)
    caps = get_class(kwargs.pop("_target_")).declare(kwargs)
    if caps.envs is not None and env_name not in caps.envs:
        raise ConfigError(f"rm={rm_cfg.name} works only on env={','.join(caps.envs)}, not env={env_name}")
    adapter = adapter_for(env_name)
    for key in COMPOSERS:
        value = rm_cfg.get(key)
        if value:
            caps = _composer(key, "check")(caps, value, rm_cfg, adapter)
    return caps


def build_reward_model(rm_cfg: DictConfig, setup: RewardSetup) -> RewardModel:
    # setup is passed after instantiate: as an instantiate kwarg it would be converted to a dict.
    model = instantiate(model_kwargs(rm_cfg), _partial_=True, _convert_="all")(setup=setup)
    for key in COMPOSERS:
        value = rm_cfg.get(key)
        if value:
            model = _composer(key, "wrap")(model, value, rm_cfg, setup)
    return model
