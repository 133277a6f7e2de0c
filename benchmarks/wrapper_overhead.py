"""2. The reward wrapper's overhead with a zero-cost reward model vs the plain vectorized env.

Both sides are the same vectorized env (RewardInputs contexts included, no frames); one is
stepped directly, the other through RewardModelVecEnv with a model that returns zeros.
Overhead = wrapped seconds / plain seconds - 1.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from benchmarks.common import Row, Size, compose, random_actions, ratio, roll, side_by_side
from vlmrm_exp.rewards.base import RewardBatch, RewardModel

TITLE = "Reward wrapper overhead (zero-cost model)"


class ZeroReward(RewardModel):
    """Costs nothing, reads only state: what remains is the wrapper's own work."""

    needs_frames = False

    def score(self, batch: RewardBatch) -> np.ndarray:
        return np.zeros(len(batch), dtype=np.float32)


def _case(env: str, n_envs: int, steps: int, repeats: int) -> dict:
    from vlmrm_exp.envs import make_vec_env
    from vlmrm_exp.wrappers import RewardModelVecEnv

    cfg = compose([f"env={env}", f"n_envs={n_envs}"])
    plain = make_vec_env(cfg, need_frames=False)
    wrapped = RewardModelVecEnv(make_vec_env(cfg, need_frames=False), ZeroReward())
    plain.reset(), wrapped.reset()
    actions = random_actions(plain, steps)
    times = side_by_side({"plain": lambda: roll(plain, actions), "wrapped": lambda: roll(wrapped, actions)}, repeats)
    plain.close(), wrapped.close()
    per_step = {k: sorted(v)[len(v) // 2] / steps * 1e6 for k, v in times.items()}
    return {"overhead": ratio(times, "wrapped", "plain") - 1, "plain_us_per_step": per_step["plain"],
            "wrapped_us_per_step": per_step["wrapped"],
            "wrapper_us_per_env_step": (per_step["wrapped"] - per_step["plain"]) / n_envs}


def measure(size: Size, work_dir: Path) -> list[Row]:
    rows = []
    for env, n, steps in (("cartpole", 8, 50), ("cartpole", 32, 20), ("fetch_reach", 4, 10)):
        r = _case(env, n, steps * size.pipeline_steps, size.repeats)
        rows.append(Row(f"{env}, {n} envs", "wrapped / plain time - 1", r.pop("overhead"), "<= 0.05", details=r))
    return rows
