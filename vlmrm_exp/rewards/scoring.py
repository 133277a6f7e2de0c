"""How a reward model's scores become training rewards: the ``scoring`` node, read and checked once.

``conf/scoring/default.yaml`` holds every key that sits between the model and the learner: how
often the model is queried (``every_k``, ``fill``), the composers around it (frame cache, reward
table, multi-view ensemble, ground-truth mix) and their options. The ``rm`` node holds only the
model (``_target_`` and its constructor's arguments), so ``instantiate(cfg.rm)`` builds it as written.
``Scoring.of(cfg)`` is the one reader of the node; ``rewards/composers.py`` applies the composers it
turns on.
"""

from __future__ import annotations

from dataclasses import dataclass

from omegaconf import DictConfig, OmegaConf

from vlmrm_exp.errors import ConfigError
from vlmrm_exp.rewards.combine import check_combine

# scoring.fill: the reward between every_k queries (vlmrm_exp/wrappers.py applies it); interpolate
# needs the next score: an on-policy rollout waits for it (learn/callbacks.py: InterpolatedRewards),
# off-policy transitions are held back until it comes (learn/held_back.py)
FILLS = ("hold", "extrapolate", "interpolate")

# The keys that lived in the rm node before the scoring node existed: refused there in one line.
MOVED_FROM_RM = (
    "every_k",
    "fill",
    "views",
    "combine",
    "gt_mix",
    "gt_scale",
    "cache_size",
    "precompute",
    "table_dir",
)


def moved(key: str) -> str:
    """The one line that refuses ``rm.<key>`` for a key of ``MOVED_FROM_RM``."""
    return f"rm.{key} moved to scoring.{key} (the rm node holds only the model): use scoring.{key}=..."


def refuse_moved_overrides(overrides: list[str]) -> None:
    """ConfigError for a command-line override of a key that moved (``rm.every_k=4``, ``+rm.fill=...``),
    before Hydra answers it with a hint to append the key to the rm node."""
    for override in overrides:
        key = override.lstrip("+~").split("=", 1)[0]
        if key.startswith("rm.") and key[3:] in MOVED_FROM_RM:
            raise ConfigError(moved(key[3:]))


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _integer(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


@dataclass(frozen=True)
class Scoring:
    every_k: int = 1
    fill: str = "hold"
    # camera names or {name: {azimuth, elevation, distance}}; None = off (envs/cameras.py resolves them)
    views: list | dict | None = None
    combine: str = "mean"
    std_weight: float = 1.0
    penalty: float = 0.0
    standardize: bool = False
    gt_mix: float = 0.0
    gt_scale: float = 1.0
    cache_size: int = 0
    precompute: bool = False
    table_dir: str | None = None

    def __post_init__(self) -> None:
        if not _integer(self.every_k) or self.every_k < 1:
            raise ConfigError(f"scoring.every_k={self.every_k!r}: must be an integer >= 1")
        if self.fill not in FILLS:
            raise ConfigError(f"scoring.fill={self.fill!r}: allowed values are {', '.join(FILLS)}")
        check_combine(self.combine, self.std_weight, self.penalty, "scoring.")
        if not isinstance(self.standardize, bool):
            raise ConfigError(f"scoring.standardize={self.standardize!r}: allowed values are true, false")
        if not _number(self.gt_mix) or not 0.0 <= self.gt_mix <= 1.0:
            raise ConfigError(f"scoring.gt_mix={self.gt_mix!r}: must lie in [0, 1] (0 = off)")
        # checked whether or not gt_mix is on: 0 would silently drop the check from the mix
        if not _number(self.gt_scale) or not self.gt_scale > 0:
            raise ConfigError(
                f"scoring.gt_scale={self.gt_scale!r}: allowed values are numbers > 0 (the success "
                "check's weight in the model's units)"
            )
        if not _integer(self.cache_size) or self.cache_size < 0:
            raise ConfigError(
                f"scoring.cache_size={self.cache_size!r}: must be an integer >= 0 (0 = no cache)"
            )
        if not isinstance(self.precompute, bool):
            raise ConfigError(f"scoring.precompute={self.precompute!r}: allowed values are true, false")
        if self.views is not None and not self.views:
            raise ConfigError(
                "scoring.views is empty: name at least one camera, e.g. scoring.views=[front,side]"
            )

    @property
    def interpolates(self) -> bool:
        """fill=interpolate with steps between queries: the learner must hold their rewards until
        the next score (an on-policy rollout, or the off-policy held-back buffer)."""
        return self.fill == "interpolate" and self.every_k > 1

    @classmethod
    def of(cls, cfg: DictConfig) -> Scoring:
        """The composed config's scoring node (absent: the defaults), checked; ConfigError on a key
        still set in the rm node, naming where it moved."""
        rm = cfg.get("rm")
        stale = [k for k in MOVED_FROM_RM if rm is not None and k in rm]
        if stale:
            raise ConfigError(moved(stale[0]))
        node = cfg.get("scoring")
        values = OmegaConf.to_container(node, resolve=True) if node is not None else {}
        unknown = sorted(set(values) - set(cls.__dataclass_fields__))
        if unknown:
            raise ConfigError(
                f"scoring.{unknown[0]}: no such key; allowed: {', '.join(cls.__dataclass_fields__)}"
            )
        return cls(**values)
