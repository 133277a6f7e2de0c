"""SB3 callbacks: reward-model and ground-truth metrics side by side during training."""

from __future__ import annotations

from collections import deque

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import unwrap_vec_wrapper

from vlmrm_exp.wrappers import RewardModelVecEnv


class RewardMetrics(BaseCallback):
    """Logs ``rm/*`` and ``gt/*`` from the infos the reward wrapper writes, and keeps a
    training curve (timesteps, rolling ground-truth success and returns) for the plots. The reward
    wrapper's counters are read from the training env (under VecNormalize where there is one)."""

    def __init__(self, window: int = 100, curve_every: int = 1000):
        super().__init__()
        self.reward_env = None
        self.window, self.curve_every = window, curve_every
        self.success, self.rm_returns, self.gt_returns = (deque(maxlen=window) for _ in range(3))
        self.curve: list[dict] = []
        self._rm_ret = self._gt_ret = None
        self._next_curve = curve_every

    def state(self) -> dict:
        """Checkpointed (vlmrm_exp/learn/run_state.py) so a resumed run's curve continues, and the
        episodes in flight keep their partial returns."""
        return {
            "success": list(self.success),
            "rm_returns": list(self.rm_returns),
            "gt_returns": list(self.gt_returns),
            "curve": [dict(p) for p in self.curve],
            "next_curve": self._next_curve,
            "rm_ret": _copy(self._rm_ret),
            "gt_ret": _copy(self._gt_ret),
        }

    def load_state(self, state: dict) -> None:
        for name in ("success", "rm_returns", "gt_returns"):
            getattr(self, name).clear()
            getattr(self, name).extend(state[name])
        self.curve, self._next_curve = [dict(p) for p in state["curve"]], state["next_curve"]
        self._rm_ret, self._gt_ret = _copy(state["rm_ret"]), _copy(state["gt_ret"])

    def restart_episodes(self) -> None:
        """The episodes in flight were dropped (a resume whose envs restart fresh episodes)."""
        self._rm_ret = self._gt_ret = None

    def _init_callback(self) -> None:
        self.reward_env = unwrap_vec_wrapper(self.training_env, RewardModelVecEnv)
        if self.reward_env is None:
            raise TypeError(
                f"RewardMetrics needs a RewardModelVecEnv under {type(self.training_env).__name__}"
            )

    def _on_training_start(self):
        if self._rm_ret is None:  # else load_state put back a resumed run's partial returns
            n = self.training_env.num_envs
            self._rm_ret, self._gt_ret = np.zeros(n), np.zeros(n)

    def _on_step(self) -> bool:
        infos, dones = self.locals["infos"], self.locals["dones"]
        rm = np.array([i["rm_reward"] for i in infos])
        gt = np.array([i["gt_reward"] for i in infos])
        self._rm_ret += rm
        self._gt_ret += gt
        self.logger.record_mean("rm/reward", float(rm.mean()))
        self.logger.record_mean("gt/reward", float(gt.mean()))
        for k in np.flatnonzero(dones):
            self.success.append(float(infos[k].get("gt_success", False)))
            self.rm_returns.append(self._rm_ret[k])
            self.gt_returns.append(self._gt_ret[k])
            self._rm_ret[k] = self._gt_ret[k] = 0.0
        if self.success:
            self.logger.record("gt/success_rate", float(np.mean(self.success)))
            self.logger.record("gt/episode_return", float(np.mean(self.gt_returns)))
            self.logger.record("rm/episode_return", float(np.mean(self.rm_returns)))
        self.logger.record("rm/calls", self.reward_env.calls)
        for name, value in self.reward_env.reward_model.stats.items():
            self.logger.record(f"rm/{name}", value)
        if self.num_timesteps >= self._next_curve and self.success:
            self._next_curve += self.curve_every
            self.curve.append(
                {
                    "timesteps": self.num_timesteps,
                    "gt_success_rate": float(np.mean(self.success)),
                    "gt_episode_return": float(np.mean(self.gt_returns)),
                    "rm_episode_return": float(np.mean(self.rm_returns)),
                }
            )
        return True


def _copy(a: np.ndarray | None) -> np.ndarray | None:
    return None if a is None else a.copy()


class InterpolatedRewards(BaseCallback):
    """``scoring.fill=interpolate`` for on-policy learners (the study's Section 5.2 proposal: score
    every k-th step "and interpolate the reward in between"). A rollout holds its rewards until it
    ends, so the held steps between two queries of the rollout get the line between the two
    scores, and the returns and advantages are computed again from the corrected rewards. Steps
    after a rollout's last query keep the held score: their next score comes in the next rollout,
    after this one has been trained on (``rm/interpolate_held`` counts them as that score arrives)."""

    def __init__(self):
        super().__init__()
        self.reward_env = None
        self.applied = self.held = 0

    def state(self) -> dict:
        return {"applied": self.applied, "held": self.held}

    def load_state(self, state: dict) -> None:
        self.applied, self.held = state["applied"], state["held"]

    def _init_callback(self) -> None:
        self.reward_env = unwrap_vec_wrapper(self.training_env, RewardModelVecEnv)
        if self.reward_env is None:
            raise TypeError(
                f"InterpolatedRewards needs a RewardModelVecEnv under {type(self.training_env).__name__}"
            )

    def _on_rollout_start(self) -> None:
        self._start = self.reward_env.steps // self.reward_env.num_envs
        self.reward_env.corrections.clear()  # earlier rollouts' steps are trained on already

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        buffer = self.model.rollout_buffer
        corrections, self.reward_env.corrections = self.reward_env.corrections, []
        for step, env, delta in corrections:
            if step >= self._start:  # else held in the previous rollout, trained on already
                buffer.rewards[step - self._start, env] += delta
                self.applied += 1
            else:
                self.held += 1
        buffer.compute_returns_and_advantage(last_values=self.locals["values"], dones=self.locals["dones"])
        self.logger.record("rm/interpolated_steps", self.applied)
        self.logger.record("rm/interpolate_held", self.held)


class InterpolatedTransitions(BaseCallback):
    """``scoring.fill=interpolate`` for off-policy learners: after every env step the reward
    wrapper's corrections go to the transitions the replay buffer still holds back
    (vlmrm_exp/learn/held_back.py), before any of them is stored or sampled."""

    def _init_callback(self) -> None:
        self.reward_env = unwrap_vec_wrapper(self.training_env, RewardModelVecEnv)
        if self.reward_env is None:
            raise TypeError(
                f"InterpolatedTransitions needs a RewardModelVecEnv under {type(self.training_env).__name__}"
            )
        if not hasattr(self.model.replay_buffer, "correct"):
            raise TypeError("InterpolatedTransitions needs a held-back replay buffer (learn/held_back.py)")

    def _on_step(self) -> bool:
        corrections, self.reward_env.corrections = self.reward_env.corrections, []
        self.model.replay_buffer.correct(corrections)
        self.logger.record("rm/interpolated_steps", self.model.replay_buffer.corrected)
        return True
