"""The VecEnv wrapper that swaps the env's reward for the reward model's, one batch per step."""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from vlmrm_exp.rewards.base import RewardBatch, RewardModel

FILLS = ("hold", "extrapolate")


class RewardModelVecEnv(VecEnvWrapper):
    """Scores all envs' frames in one call per step and returns the model's rewards.

    The env's own reward and success stay in ``info`` (``gt_reward``, ``gt_success``) beside
    ``rm_reward``. With ``every_k > 1`` each env is scored only on every k-th step of its
    episode (and always on the first and the terminal step); in between its reward is held or
    linearly extrapolated from its last two scores.
    """

    def __init__(self, venv: VecEnv, reward_model: RewardModel, every_k: int = 1, fill: str = "hold"):
        super().__init__(venv)
        if every_k < 1:
            raise ValueError(f"rm.every_k={every_k}: must be an integer >= 1")
        if fill not in FILLS:
            raise ValueError(f"rm.fill={fill!r}: allowed values are {', '.join(FILLS)}")
        self.reward_model, self.every_k, self.fill = reward_model, every_k, fill
        self.calls = 0  # frames (or states) scored by the model
        self.steps = 0  # env steps seen (n_envs per vectorized step)
        self._last = np.zeros(self.num_envs, dtype=np.float32)
        self._slope = np.zeros(self.num_envs, dtype=np.float32)
        self._since = np.zeros(self.num_envs, dtype=np.int64)

    def reset(self):
        return self.venv.reset()

    def step_wait(self):
        obs, env_rewards, dones, infos = self.venv.step_wait()
        contexts = [info["rm_context"] for info in infos]
        query = np.array([self.every_k == 1 or c["episode_step"] % self.every_k == 0 or d
                          for c, d in zip(contexts, dones)])
        rewards = np.empty(self.num_envs, dtype=np.float32)
        idx = np.flatnonzero(query)
        if len(idx):
            frames, extras = None, {}
            if self.reward_model.needs_frames:
                frames = np.stack([infos[i]["frame"] for i in idx])
                if "view_frames" in infos[idx[0]]:  # rm.views: the same states from the ensemble's cameras
                    extras["view_frames"] = np.stack([infos[i]["view_frames"] for i in idx])
            batch = RewardBatch(frames, [contexts[i] for i in idx], np.asarray(env_rewards)[idx], extras)
            scores = np.asarray(self.reward_model.score(batch), dtype=np.float32).reshape(-1)
            if scores.shape != (len(idx),):
                raise RuntimeError(f"{type(self.reward_model).__name__}.score returned shape {scores.shape}, "
                                   f"expected ({len(idx)},)")
            fresh = np.array([contexts[i]["episode_start"] for i in idx])
            self._slope[idx] = np.where(fresh, 0.0, (scores - self._last[idx]) / np.maximum(self._since[idx], 1))
            self._last[idx], self._since[idx] = scores, 0
            rewards[idx] = scores
            self.calls += len(idx)
        rest = np.flatnonzero(~query)
        self._since[rest] += 1
        rewards[rest] = self._last[rest] + (self._slope[rest] * self._since[rest] if self.fill == "extrapolate" else 0)
        for i, info in enumerate(infos):
            info.pop("frame", None)  # frames are large: never carry them into buffers or logs
            info.pop("view_frames", None)
            info["gt_reward"] = float(env_rewards[i])
            info["rm_reward"] = float(rewards[i])
            info["rm_queried"] = bool(query[i])
        self.steps += self.num_envs
        return obs, rewards, dones, infos

    def close(self):
        self.reward_model.close()
        self.venv.close()
