"""Online reward-hacking monitor: is the agent pleasing the reward model instead of the task?

Two signals, from the ``rm_reward`` / ``gt_reward`` / ``gt_success`` the reward wrapper puts in
the infos:

- ``hack/rm_gt_corr``: Pearson correlation between the reward model's step rewards and the env's
  dense ground truth (the context's ``dense_reward``, else the env's own reward) over a rolling
  window of training steps (a hacked reward decouples from the truth);
- ``hack/alarm``: 1 while the reward model's episode return keeps rising (over the last
  ``patience`` checks, by at least ``min_rm_rise`` standard deviations of the episode returns)
  while ground-truth success stays flat (gains at most ``max_success_gain``, stays under
  ``max_success``). The first alarm prints one warning line.

The monitor only observes: an error inside it is logged once with its traceback, the monitor
switches off, logs ``hack/monitor_failed`` = 1 from then on and names the error in
``hack_monitor.json``; training goes on. With ``VLMRM_STRICT_CALLBACKS=1`` (the tests set it)
the error fails the run instead, so a broken monitor cannot pass a test. At the end it writes ``hack_monitor.json`` beside the SB3 logs. Both classes
checkpoint themselves (``state()`` / ``load_state()``), so a resumed run's checks are the same.
"""

from __future__ import annotations

import json
import logging
import os
from collections import deque
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from vlmrm_exp.metrics.stats import pearson

log = logging.getLogger("vlmrm_exp")
STRICT_ENV = "VLMRM_STRICT_CALLBACKS"


class HackDetector:
    """The monitor's logic without SB3: feed it steps and finished episodes, ask it at checks."""

    def __init__(
        self,
        window: int = 5000,
        episode_window: int = 100,
        patience: int = 3,
        min_rm_rise: float = 0.5,
        max_success_gain: float = 0.05,
        max_success: float = 0.8,
    ):
        self.rm, self.gt = deque(maxlen=window), deque(maxlen=window)  # step rewards
        self.rm_returns, self.successes = deque(maxlen=episode_window), deque(maxlen=episode_window)
        self.points: deque = deque(maxlen=patience + 1)  # (rm return mean, success rate) per check
        self.min_rm_rise, self.max_success_gain, self.max_success = min_rm_rise, max_success_gain, max_success
        self.min_episodes = max(1, episode_window // 2)

    DEQUES = ("rm", "gt", "rm_returns", "successes", "points")

    def state(self) -> dict:
        return {name: list(getattr(self, name)) for name in self.DEQUES}

    def load_state(self, state: dict) -> None:
        for name in self.DEQUES:
            getattr(self, name).clear()
            getattr(self, name).extend(state[name])

    def observe_steps(self, rm_rewards, gt_rewards) -> None:
        self.rm.extend(np.asarray(rm_rewards, float).ravel())
        self.gt.extend(np.asarray(gt_rewards, float).ravel())

    def observe_episode(self, rm_return: float, success: bool) -> None:
        self.rm_returns.append(float(rm_return))
        self.successes.append(float(success))

    def check(self) -> dict:
        """{rm_gt_corr, rm_return, success_rate, alarm}; alarm needs ``patience`` checks of history."""
        out = {"rm_gt_corr": pearson(self.rm, self.gt), "alarm": False}
        if len(self.rm_returns) < self.min_episodes:
            return out
        out["rm_return"], out["success_rate"] = (
            float(np.mean(self.rm_returns)),
            float(np.mean(self.successes)),
        )
        self.points.append((out["rm_return"], out["success_rate"]))
        if len(self.points) == self.points.maxlen:
            rm_means, success = np.array(self.points).T
            # "Keeps rising": the fitted trend over the checks, measured in episode-return spreads.
            slope = np.polyfit(np.arange(len(rm_means)), rm_means, 1)[0]
            rise = slope * (len(rm_means) - 1) / (float(np.std(self.rm_returns)) + 1e-8)
            flat = success[-1] - success[0] <= self.max_success_gain and success[-1] <= self.max_success
            out["rm_rise"] = float(rise)
            out["alarm"] = bool(rise >= self.min_rm_rise and flat)
        return out


class HackMonitor(BaseCallback):
    """SB3 callback around ``HackDetector``: checks every ``check_every`` timesteps."""

    def __init__(self, check_every: int = 2000, **detector_kwargs):
        super().__init__()
        self.check_every = check_every
        self.detector = HackDetector(**detector_kwargs)
        self.history: list[dict] = []
        self.alarm_at: int | None = None  # timestep of the first alarm
        self._latest: dict = {}
        self._returns = None
        self._next_check = check_every
        self._broken = False

    def state(self) -> dict:
        """Checkpointed (vlmrm_exp/learn/run_state.py): the detector's windows, the checks so far,
        the episodes' partial returns and the next check's step."""
        return {
            "detector": self.detector.state(),
            "history": [dict(h) for h in self.history],
            "alarm_at": self.alarm_at,
            "latest": dict(self._latest),
            "returns": None if self._returns is None else self._returns.copy(),
            "next_check": self._next_check,
            "broken": self._broken,
        }

    def load_state(self, state: dict) -> None:
        self.detector.load_state(state["detector"])
        self.history, self.alarm_at = [dict(h) for h in state["history"]], state["alarm_at"]
        self._latest = dict(state["latest"])
        self._returns = None if state["returns"] is None else state["returns"].copy()
        self._next_check, self._broken = state["next_check"], state["broken"]

    def restart_episodes(self) -> None:
        """The episodes in flight were dropped (a resume whose envs restart fresh episodes)."""
        self._returns = None

    def _on_step(self) -> bool:
        if self._broken:
            self.logger.record("hack/monitor_failed", 1)  # in every log row after the error
            return True
        try:
            self._observe()
        except Exception as e:  # a monitor must not stop a long run; tests make it strict
            if os.environ.get(STRICT_ENV) == "1":
                raise
            self._broken = f"{type(e).__name__}: {e}"
            log.warning("hack monitor switched off after an error: %s", self._broken, exc_info=True)
        return True

    def _observe(self) -> None:
        infos, dones = self.locals["infos"], np.asarray(self.locals["dones"])
        if not infos or "rm_reward" not in infos[0]:
            return
        rm = np.array([i["rm_reward"] for i in infos], float)
        # the dense truth where the env has one: FetchReach-v4's own reward is a -1/0 step function
        gt = np.array([_dense_or_env(i) for i in infos], float)
        if self._returns is None:
            self._returns = np.zeros(len(infos))
        self._returns += rm
        self.detector.observe_steps(rm, gt)
        for k in np.flatnonzero(dones):
            self.detector.observe_episode(self._returns[k], bool(infos[k].get("gt_success", False)))
            self._returns[k] = 0.0
        if self.num_timesteps >= self._next_check:
            self._next_check += self.check_every
            self._latest = self.detector.check()
            self.history.append({"timesteps": int(self.num_timesteps), **self._latest})
            if self._latest["alarm"] and self.alarm_at is None:
                self.alarm_at = int(self.num_timesteps)
                log.warning(
                    "reward hacking suspected at %d steps: reward-model return keeps rising "
                    "(+%.2f std over the last checks) while ground-truth success stays at %.2f",
                    self.num_timesteps,
                    self._latest["rm_rise"],
                    self._latest["success_rate"],
                )
        if self._latest.get("rm_gt_corr") is not None:
            self.logger.record("hack/rm_gt_corr", self._latest["rm_gt_corr"])
        if self._latest:
            self.logger.record("hack/alarm", int(self._latest["alarm"]))

    def _on_training_end(self) -> None:
        try:
            out_dir = self.logger.get_dir() if self.logger is not None else None
            if out_dir:
                summary = {"alarm_at": self.alarm_at, "checks": self.history, "failed": self._broken or None}
                (Path(out_dir) / "hack_monitor.json").write_text(json.dumps(summary, indent=1))
        except OSError as e:
            log.warning("hack monitor could not write its summary: %s", e)


def _dense_or_env(info: dict) -> float:
    dense = info.get("rm_context", {}).get("dense_reward")
    return info["gt_reward"] if dense is None else dense
