"""An exact frame cache in front of any frame-reading reward model (``rm.cache_size=N``).

Rewards are keyed by a hash of the frame's bytes (and shape), so a hit returns exactly what
the model returned for an identical frame. Bounded: the least recently used entry goes first.
Only exact for models whose reward is a function of the frame alone (CLIP); a model that also
reads the context (previous frame, camera) must not be cached. Each step's misses go to the
inner model in one batch. Hits, misses and the hit rate appear in ``stats`` (logged as rm/*).
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict

import numpy as np

from vlmrm_exp.config import ConfigError
from vlmrm_exp.rewards.base import RewardBatch, RewardModel, RewardSetup


def frame_key(frame: np.ndarray) -> tuple:
    frame = np.ascontiguousarray(frame)
    return frame.shape, hashlib.blake2b(frame.data, digest_size=16).digest()


class CachedReward(RewardModel):
    def __init__(self, inner: RewardModel, max_size: int):
        super().__init__()
        if not inner.needs_frames:
            raise ConfigError(f"rm.cache_size={max_size}: {type(inner).__name__} reads state, not frames; "
                              "nothing to cache (use rm.cache_size=0)")
        self.inner, self.max_size = inner, max_size
        self.stats = inner.stats  # one dict: the inner model's counters and the cache's
        self.stats.update(cache_hits=0, cache_misses=0, cache_hit_rate=0.0)
        self._rewards: OrderedDict[tuple, float] = OrderedDict()

    def score(self, batch: RewardBatch) -> np.ndarray:
        keys = [frame_key(f) for f in batch.frames]
        out = np.empty(len(batch), dtype=np.float32)
        miss = []
        for i, key in enumerate(keys):
            if key in self._rewards:
                self._rewards.move_to_end(key)
                out[i] = self._rewards[key]
            else:
                miss.append(i)
        if miss:
            sub = RewardBatch(batch.frames[miss], [batch.contexts[i] for i in miss],
                              np.asarray(batch.env_rewards)[miss], batch.extras)
            scores = np.asarray(self.inner.score(sub), dtype=np.float32).reshape(-1)
            for i, reward in zip(miss, scores):
                out[i] = reward
                self._rewards[keys[i]] = float(reward)
            while len(self._rewards) > self.max_size:
                self._rewards.popitem(last=False)
        self.stats["cache_hits"] += len(batch) - len(miss)
        self.stats["cache_misses"] += len(miss)
        self.stats["cache_hit_rate"] = self.stats["cache_hits"] / max(self.stats["cache_hits"]
                                                                     + self.stats["cache_misses"], 1)
        return out

    def close(self) -> None:
        self.inner.close()


def wrap(model: RewardModel, value, rm_cfg, setup: RewardSetup) -> RewardModel:
    """COMPOSERS hook: ``rm.cache_size`` entries (an integer >= 1)."""
    if not isinstance(value, int) or isinstance(value, bool) or value < 1:
        raise ConfigError(f"rm.cache_size={value!r}: must be an integer >= 1 (0 = no cache)")
    return CachedReward(model, value)
