"""The online hacking monitor on synthetic streams, and hooked into a real (tiny) training run."""

import csv
import json
import logging
from types import SimpleNamespace

import numpy as np
import pytest

from tests.conftest import compose
from vlmrm_exp.learn.hack_monitor import HackDetector, HackMonitor
from vlmrm_exp.run import run

EPISODE, N_ENVS = 50, 4


class Fed:
    """What was fed to a detector, to recompute its check results with numpy."""

    def __init__(self):
        self.rm, self.gt, self.returns, self.successes = [], [], [], []

    def feed(self, detector, rm, gt, rm_return, success):
        detector.observe_steps(rm, gt)
        detector.observe_episode(rm_return, success)
        self.rm += list(rm)
        self.gt += list(gt)
        self.returns.append(rm_return)
        self.successes.append(success)

    def check_result(self, result, window=5000, episode_window=100):
        """A check's rm/gt correlation over the last `window` steps and its means over the last
        `episode_window` episodes (the detector's defaults), recomputed."""
        assert result["rm_gt_corr"] == pytest.approx(
            np.corrcoef(self.rm[-window:], self.gt[-window:])[0, 1], rel=1e-9
        )
        if len(self.returns) < episode_window // 2:  # too few episodes yet for returns and success
            assert "rm_return" not in result and "success_rate" not in result and result["alarm"] is False
            return
        assert result["rm_return"] == pytest.approx(np.mean(self.returns[-episode_window:]), rel=1e-9)
        assert result["success_rate"] == np.mean(self.successes[-episode_window:])


def _stream(detector: HackDetector, rm_return_at, success_at, n_checks=12, episodes_per_check=40, seed=0):
    """Feed episodes whose reward-model return and success probability follow the given curves
    of training progress (0..1), with step rewards to match; return every check's result."""
    rng = np.random.default_rng(seed)
    results, fed = [], Fed()
    for c in range(n_checks):
        p = c / (n_checks - 1)
        for _ in range(episodes_per_check):
            success = rng.random() < success_at(p)
            # Ground truth: FetchReach's sparse reward, 0 on the steps at the target.
            gt = np.where(np.arange(EPISODE) > EPISODE // 2, 0.0 if success else -1.0, -1.0)
            rm = rm_return_at(p) / EPISODE + rng.normal(0, 2.0, EPISODE)
            fed.feed(detector, rm, gt, rm.sum() + rng.normal(0, 20), success)
        results.append(detector.check())
        fed.check_result(results[-1])
    return results


def test_alarm_when_the_reward_model_return_rises_and_success_stays_flat():
    results = _stream(HackDetector(), rm_return_at=lambda p: -2000 + 1500 * p, success_at=lambda p: 0.2)
    assert any(r["alarm"] for r in results)
    assert results[-1]["rm_gt_corr"] is not None and abs(results[-1]["rm_gt_corr"]) < 0.2


def test_no_alarm_when_success_rises_with_the_reward_model():
    # The reward model's return rises as the agent really reaches: rm and gt move together.
    detector = HackDetector()
    rng = np.random.default_rng(1)
    results, fed = [], Fed()
    for c in range(12):
        p = c / 11
        for _ in range(40):
            success = rng.random() < 0.05 + 0.9 * p
            gt = np.where(np.arange(EPISODE) > EPISODE // 2, 0.0 if success else -1.0, -1.0)
            rm = 30.0 * gt + rng.normal(0, 2.0, EPISODE)  # the reward tracks the truth
            fed.feed(detector, rm, gt, rm.sum(), success)
        results.append(detector.check())
        fed.check_result(results[-1])
    assert not any(r["alarm"] for r in results)
    assert results[-1]["rm_gt_corr"] > 0.8


def test_no_alarm_when_nothing_changes():
    results = _stream(HackDetector(), rm_return_at=lambda p: -1500.0, success_at=lambda p: 0.2)
    assert not any(r["alarm"] for r in results)


def test_callback_warns_once_and_a_broken_monitor_fails_tests_not_runs(caplog, tmp_path, monkeypatch):
    from stable_baselines3.common.logger import configure

    monitor = HackMonitor(check_every=N_ENVS * EPISODE, episode_window=8, patience=3)
    monitor.model = SimpleNamespace(logger=configure(str(tmp_path), ["csv"]))  # the model's part: its logger
    rng = np.random.default_rng(0)
    with caplog.at_level(logging.WARNING, logger="vlmrm_exp"):
        for step in range(1, 40 * EPISODE + 1):
            done = step % EPISODE == 0
            rm = -40 + 30 * step / (40 * EPISODE) + rng.normal(0, 1, N_ENVS)  # rising, success flat at 0
            monitor.locals = {
                "dones": np.full(N_ENVS, done),
                "infos": [{"rm_reward": float(r), "gt_reward": -1.0, "gt_success": False} for r in rm],
            }
            monitor.num_timesteps = step * N_ENVS
            assert monitor._on_step() is True
    warnings = [r for r in caplog.records if "reward hacking suspected" in r.getMessage()]
    assert len(warnings) == 1 and monitor.alarm_at is not None
    # A malformed info: in tests (VLMRM_STRICT_CALLBACKS=1, conftest.py) the error fails the step...
    monitor.locals = {"dones": np.zeros(2, bool), "infos": [{"rm_reward": "bad", "gt_reward": None}] * 2}
    with pytest.raises(ValueError, match="could not convert string to float: 'bad'"):
        monitor._on_step()
    # ...in a run it switches the monitor off with one warning, a metric and its name in the summary;
    # training is never stopped.
    monkeypatch.delenv("VLMRM_STRICT_CALLBACKS")
    with caplog.at_level(logging.WARNING, logger="vlmrm_exp"):
        assert monitor._on_step() is True and monitor._on_step() is True
    assert [r.getMessage() for r in caplog.records if "switched off" in r.getMessage()] == [
        "hack monitor switched off after an error: ValueError: could not convert string to float: 'bad'"
    ]
    assert monitor.logger.name_to_value["hack/monitor_failed"] == 1
    monitor._on_training_end()
    summary = json.loads((tmp_path / "hack_monitor.json").read_text())
    assert summary["alarm_at"] == monitor.alarm_at
    assert summary["failed"] == "ValueError: could not convert string to float: 'bad'"


def test_monitor_logs_during_real_training(tmp_path):
    cfg = compose(
        [
            "task.callbacks.hack_monitor.check_every=50",
            "task.callbacks.hack_monitor.episode_window=2",
            "task.callbacks.hack_monitor.patience=1",
            "total_timesteps=400",
            "eval.n_episodes=0",
        ]
    )
    run(cfg, tmp_path)
    with open(tmp_path / "logs" / "progress.csv") as f:
        header = next(csv.reader(f))
    # hack/rm_gt_corr is taken against the dense truth (minus the distance), which varies from the
    # first step; the env's sparse reward stays -1 without a success and would give no correlation.
    assert "hack/alarm" in header and "hack/rm_gt_corr" in header
    summary = json.loads((tmp_path / "logs" / "hack_monitor.json").read_text())
    assert len(summary["checks"]) == 400 // 50 and all(c["rm_gt_corr"] is not None for c in summary["checks"])


def test_callbacks_are_built_from_their_config_nodes():
    from stable_baselines3.common.callbacks import StopTrainingOnMaxEpisodes

    from vlmrm_exp.config import ConfigError
    from vlmrm_exp.learn.callbacks import RewardMetrics
    from vlmrm_exp.run import build_callbacks

    built = build_callbacks(compose(["task.curve_every=300", "task.callbacks.hack_monitor.patience=7"]))
    assert list(built) == ["metrics", "hack_monitor"]
    assert isinstance(built["metrics"], RewardMetrics) and built["metrics"].curve_every == 300
    monitor = built["hack_monitor"]
    assert isinstance(monitor, HackMonitor) and monitor.check_every == 2000
    assert monitor.detector.points.maxlen == 7 + 1
    assert list(build_callbacks(compose(["task.callbacks.hack_monitor=null"]))) == ["metrics"]
    extra = "+task.callbacks.stop={_target_:stable_baselines3.common.callbacks.StopTrainingOnMaxEpisodes,max_episodes:3}"
    built = build_callbacks(compose([extra]))
    assert list(built)[-1] == "stop" and isinstance(built["stop"], StopTrainingOnMaxEpisodes)
    assert built["stop"].max_episodes == 3
    with pytest.raises(ConfigError, match=r"^task.callbacks.metrics: .*curve_evry"):
        build_callbacks(compose(["+task.callbacks.metrics.curve_evry=5"]))
