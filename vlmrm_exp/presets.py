"""Checks that belong to an experiment preset rather than to any run (called by ``validate()``).

``experiment=study_scale`` declares, under ``study``, the algorithms the study used per env; a
run under it with another env or algorithm is refused in one line saying what to add.
"""

from __future__ import annotations

from omegaconf import DictConfig, OmegaConf

from vlmrm_exp.errors import ConfigError


def check_presets(cfg: DictConfig) -> None:
    preset = OmegaConf.select(cfg, "study.preset")
    if preset is None:
        return
    algos = OmegaConf.to_container(cfg.study.algos, resolve=True)
    env = cfg.env.name
    if env not in algos:
        raise ConfigError(f"experiment={preset}: the study trained env={','.join(algos)}, not env={env}")
    if cfg.algo.name not in algos[env]:
        which = " or ".join(f"algo={a}" for a in algos[env])
        raise ConfigError(
            f"experiment={preset}: the study trained env={env} with {which}, not algo={cfg.algo.name}; "
            f"add algo={algos[env][0]}"
            + (" (algo=ddpg_her only with rm=ground_truth)" if "ddpg_her" in algos[env] else "")
        )
