"""The VecEnv wrapper that swaps the env's reward for the reward model's, one batch per step."""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from vlmrm_exp.rewards.base import RewardBatch, RewardModel, RewardModelFailed, RewardModelUnavailable
from vlmrm_exp.rewards.scoring import FILLS

_FLOAT32 = np.dtype(np.float32)


class RewardModelVecEnv(VecEnvWrapper):
    """Scores all envs' frames in one call per step and returns the model's rewards.

    The env's own reward and success stay in ``info`` (``gt_reward``, ``gt_success``) beside
    ``rm_reward``. With ``every_k > 1`` each env is scored only on every k-th step of its
    episode (and always on the first and the terminal step); in between its reward is held or
    linearly extrapolated from its last two scores, and ``info["rm_queried"]`` says which it was.

    With scores s_q at query step q and s_p at the previous query p of the same episode, a step
    q + j before the next query gets ``hold``: s_q; ``extrapolate``: s_q + j * (s_q - s_p) / (q - p),
    with slope 0 after an episode's first query (there is no earlier score to extrapolate from).
    ``interpolate`` returns s_p at p + j (as hold) and, once s_q is known, lists the correction to
    s_p + j * (s_q - s_p) / (q - p) in ``corrections`` as (vector step, env, delta), for a learner
    that holds its rewards until then (on-policy rollouts: InterpolatedRewards; off-policy, the
    held-back replay buffer: InterpolatedTransitions).
    """

    def __init__(self, venv: VecEnv, reward_model: RewardModel, every_k: int = 1, fill: str = "hold"):
        super().__init__(venv)
        if every_k < 1:
            raise ValueError(f"scoring.every_k={every_k}: must be an integer >= 1")
        if fill not in FILLS:
            raise ValueError(f"scoring.fill={fill!r}: allowed values are {', '.join(FILLS)}")
        if every_k > 1 and reward_model.caps.history:
            raise ValueError(
                f"scoring.every_k={every_k}: the reward model compares with earlier frames, which "
                "every_k does not render; use every_k=1"
            )
        self.reward_model, self.every_k, self.fill = reward_model, every_k, fill
        self.corrections: list[tuple[int, int, float]] = []  # fill=interpolate: (vector step, env, delta)
        self.calls = 0  # frames (or states) scored by the model
        self.steps = 0  # env steps seen (n_envs per vectorized step)
        self._last = np.zeros(self.num_envs, dtype=np.float32)
        self._slope = np.zeros(self.num_envs, dtype=np.float32)
        self._since = np.zeros(self.num_envs, dtype=np.int64)

    def state(self) -> dict:
        """The counters and each env's held score, as copies (checkpointed by learn/run_state.py);
        the sub-envs and the reward model checkpoint themselves."""
        return {
            "calls": self.calls,
            "steps": self.steps,
            "last": self._last.copy(),
            "slope": self._slope.copy(),
            "since": self._since.copy(),
            "corrections": list(self.corrections),
        }

    def load_state(self, state: dict) -> None:
        self.calls, self.steps = state["calls"], state["steps"]
        self._last, self._slope, self._since = (
            state["last"].copy(),
            state["slope"].copy(),
            state["since"].copy(),
        )
        self.corrections = list(state.get("corrections", []))

    def reset(self):
        return self.venv.reset()

    def step_wait(self):
        obs, env_rewards, dones, infos = self.venv.step_wait()
        if self.every_k == 1 and not self.reward_model.caps.frames:
            rewards = self._score(infos, env_rewards)  # every env, on its state alone: no frames to drop
        else:
            rewards = self._score_step(infos, env_rewards, dones)
        for info, gt, rm in zip(infos, env_rewards.tolist(), rewards.tolist()):
            info["gt_reward"] = gt
            info["rm_reward"] = rm
        self.steps += self.num_envs
        return obs, rewards, dones, infos

    def _score_step(self, infos: list[dict], env_rewards: np.ndarray, dones: np.ndarray) -> np.ndarray:
        """A step with frames or with every_k > 1: score the envs due, say which were, drop the frames."""
        if self.every_k == 1:
            rewards = self._score(infos, env_rewards)
        else:
            rewards, queried = self._score_every_k(infos, env_rewards, dones)
            for info, q in zip(infos, queried):
                info["rm_queried"] = q
        if self.reward_model.caps.frames:  # frames are large: never carry them into buffers or logs
            for info in infos:
                info.pop("frame", None)
                info.pop("view_frames", None)
        return rewards

    def _score(self, infos: list[dict], env_rewards: np.ndarray, idx=None) -> np.ndarray:
        """One model call for the envs in ``idx`` (all of them when None); returns float32 rewards."""
        picked = infos if idx is None else [infos[i] for i in idx]
        frames, extras = None, {}
        if self.reward_model.caps.frames:
            frames = np.stack([info["frame"] for info in picked])
            if "view_frames" in picked[0]:  # scoring.views: the same states from the ensemble's cameras
                extras["view_frames"] = np.stack([info["view_frames"] for info in picked])
        rewards = env_rewards if idx is None else env_rewards[idx]
        batch = RewardBatch(frames, [info["rm_context"] for info in picked], rewards, extras)
        try:
            raw = self.reward_model.score(batch)
        except RewardModelUnavailable:
            raise
        except Exception as e:  # a bug (expected failures are fallback rewards inside the model)
            name = type(self.reward_model).__name__
            raise RewardModelFailed(f"{name}.score raised {type(e).__name__}: {e}") from e
        scores = self._checked(raw, len(picked))
        self.calls += len(picked)
        return scores

    def _checked(self, scores, n: int) -> np.ndarray:
        """The model's scores as float32 of shape (n,): flattened if they have n elements, else an error."""
        if type(scores) is np.ndarray and scores.dtype is _FLOAT32 and scores.shape == (n,):
            return scores  # what np.asarray would return unchanged, without its call
        scores = np.asarray(scores, dtype=np.float32)
        if scores.shape != (n,):
            scores = scores.reshape(-1)
            if scores.shape != (n,):
                raise RewardModelFailed(
                    f"{type(self.reward_model).__name__}.score returned shape {scores.shape}, expected ({n},)"
                )
        return scores

    def _score_every_k(self, infos: list[dict], env_rewards: np.ndarray, dones: np.ndarray):
        contexts = [info["rm_context"] for info in infos]
        query = np.array([c["episode_step"] % self.every_k == 0 or d for c, d in zip(contexts, dones)])
        rewards = np.empty(self.num_envs, dtype=np.float32)
        idx = np.flatnonzero(query)
        if len(idx):
            scores = self._score(infos, env_rewards, idx)
            fresh = np.array([contexts[i]["episode_start"] for i in idx])
            gap = self._since[idx] + 1  # steps since the previous query: the held ones plus this one
            self._slope[idx] = np.where(fresh, 0.0, (scores - self._last[idx]) / gap)
            if self.fill == "interpolate":
                self._interpolate(idx, gap, fresh)
            self._last[idx], self._since[idx] = scores, 0
            rewards[idx] = scores
        rest = np.flatnonzero(~query)
        self._since[rest] += 1
        rewards[rest] = self._last[rest] + (
            self._slope[rest] * self._since[rest] if self.fill == "extrapolate" else 0
        )
        return rewards, query.tolist()

    def _interpolate(self, idx: np.ndarray, gap: np.ndarray, fresh: np.ndarray) -> None:
        """The corrections that turn the held steps before these queries into the line between
        the previous score and this one (self._slope, set just before)."""
        now = self.steps // self.num_envs  # this vector step's index
        for i, g, f in zip(idx.tolist(), gap.tolist(), fresh.tolist()):
            if f:  # an episode's first query: nothing held before it in this episode
                continue
            for j in range(1, g):
                self.corrections.append((now - g + j, i, float(self._slope[i]) * j))

    def close(self):
        self.reward_model.close()
        self.venv.close()
