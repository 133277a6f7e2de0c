"""2. The reward wrapper's overhead with a zero-cost reward model vs the plain vectorized env.

Three vectorized envs over the same env, stepped with the same actions:
- bare: what an SB3 user would build, DummyVecEnv(Monitor(env)), no part of this framework;
- inputs: our vectorized env (RewardInputs contexts, no frames), stepped directly;
- wrapped: the same through RewardModelVecEnv with a model that returns zeros.
The issue's number is wrapped / inputs - 1 (the wrapper alone); wrapped / bare - 1 is the whole
framework's per-step cost, so that nothing it adds hides in the baseline.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from benchmarks.common import Row, Size, compose, median, random_actions, ratio, roll, side_by_side
from vlmrm_exp.rewards.base import RewardBatch, RewardModel

TITLE = "Reward wrapper overhead (zero-cost model)"


class ZeroReward(RewardModel):
    """Costs nothing, reads only state: what remains is the wrapper's own work."""

    needs_frames = False

    def score(self, batch: RewardBatch) -> np.ndarray:
        return np.zeros(len(batch), dtype=np.float32)


def _bare_vec_env(cfg, n_envs: int):
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from vlmrm_exp.envs import adapter_for

    adapter = adapter_for(cfg.env.name)
    vec = DummyVecEnv([lambda: Monitor(adapter.make(cfg.env, render=False)) for _ in range(n_envs)])
    vec.seed(cfg.seed)
    return vec


def _case(env: str, n_envs: int, steps: int, repeats: int) -> dict:
    from vlmrm_exp.render import make_vec_env
    from vlmrm_exp.wrappers import RewardModelVecEnv

    cfg = compose([f"env={env}", f"n_envs={n_envs}"])
    envs = {
        "bare": _bare_vec_env(cfg, n_envs),
        "inputs": make_vec_env(cfg, need_frames=False),
        "wrapped": RewardModelVecEnv(make_vec_env(cfg, need_frames=False), ZeroReward()),
    }
    for vec in envs.values():
        vec.reset()
    actions = random_actions(envs["bare"], steps)
    times = side_by_side({name: (lambda v=vec: roll(v, actions)) for name, vec in envs.items()}, repeats)
    for vec in envs.values():
        vec.close()
    per_step = {k: median(v) / steps * 1e6 for k, v in times.items()}
    return {
        "overhead": ratio(times, "wrapped", "inputs") - 1,
        "framework": ratio(times, "wrapped", "bare") - 1,
        "bare_us_per_step": per_step["bare"],
        "inputs_us_per_step": per_step["inputs"],
        "wrapped_us_per_step": per_step["wrapped"],
        "wrapper_us_per_env_step": (per_step["wrapped"] - per_step["inputs"]) / n_envs,
    }


def measure(size: Size, work_dir: Path) -> list[Row]:
    rows = []
    for env, n, steps in (("cartpole", 8, 50), ("cartpole", 32, 20), ("fetch_reach", 4, 10)):
        r = _case(env, n, steps * size.pipeline_steps, size.repeats)
        framework = r.pop("framework")
        rows.append(
            Row(f"{env}, {n} envs", "wrapped / inputs time - 1", r.pop("overhead"), "<= 0.05", details=r)
        )
        rows.append(
            Row(
                f"{env}, {n} envs",
                "wrapped / bare SB3 time - 1",
                framework,
                details={"what": "RewardInputs + wrapper vs DummyVecEnv(Monitor(env))"},
            )
        )
    return rows
