"""2. The reward wrapper's overhead with a zero-cost reward model vs the plain vectorized env.

Stepped with the same actions, interleaved repetition by repetition:
- bare: what an SB3 user would build, DummyVecEnv(Monitor(env)), no part of this framework;
- inputs: our vectorized env (RewardInputs contexts, no frames), stepped directly;
- floor: inputs through a pass-through VecEnvWrapper that only forwards step_wait: what any
  Python VecEnv wrapper pays (one more Python call for step_async and one for step_wait);
- least: inputs through the least RewardModelVecEnv's contract needs for a state-only model:
  read each env's context, build a RewardBatch, call the model, put gt_reward and rm_reward in
  each info (no float32 or shape checks, no counters, no every_k or frame branches);
- wrapped: inputs through RewardModelVecEnv, with the same zero-cost model.
floor, least and wrapped wrap the very env object that inputs is, so the ratios compare the
wrappers alone, not two env instances. The issue's number is wrapped / inputs - 1 (the wrapper
alone); wrapped / bare - 1 is the whole framework's per-step cost, so that nothing it adds hides
in the baseline. The floor and least rows (CartPole cases) put beside it what no Python wrapper,
and no wrapper with this contract, goes below on the same machine in the same repetitions.

CartPole with 8 envs steps in about 0.1 ms, so 5% is a few microseconds: the CartPole cases run
many short repetitions, each in a new order, and report the median ratio of neighbours. On a
shared 2-core machine under load the same env against itself still reads a percent or two off.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper

from benchmarks.common import Row, Size, compose, median, random_actions, ratio, roll, side_by_side
from vlmrm_exp.rewards.base import Capabilities, RewardBatch, RewardModel

TITLE = "Reward wrapper overhead (zero-cost model)"


class ZeroReward(RewardModel):
    """Costs nothing, reads only state: what remains is the wrapper's own work."""

    @classmethod
    def declare(cls, kwargs: dict) -> Capabilities:
        return Capabilities(frames=False, context=False, history=False, pure=True, env_reward=False)

    def score(self, batch: RewardBatch) -> np.ndarray:
        return np.zeros(len(batch), dtype=np.float32)


class PassThrough(VecEnvWrapper):
    """The least a Python VecEnv wrapper does: forward step_wait, unpack its tuple, return it."""

    def reset(self):
        return self.venv.reset()

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        return obs, rewards, dones, infos


class LeastReward(VecEnvWrapper):
    """The least RewardModelVecEnv's contract needs for a state-only model, every env scored."""

    def __init__(self, venv, reward_model: RewardModel):
        super().__init__(venv)
        self.reward_model = reward_model

    def reset(self):
        return self.venv.reset()

    def step_wait(self):
        obs, env_rewards, dones, infos = self.venv.step_wait()
        batch = RewardBatch(None, [info["rm_context"] for info in infos], env_rewards, {})
        rewards = self.reward_model.score(batch)
        for info, gt, rm in zip(infos, env_rewards.tolist(), rewards.tolist()):
            info["gt_reward"] = gt
            info["rm_reward"] = rm
        return obs, rewards, dones, infos


def _bare_vec_env(cfg, n_envs: int):
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from vlmrm_exp.envs import adapter_for

    adapter = adapter_for(cfg.env.name)
    vec = DummyVecEnv([lambda: Monitor(adapter.make(cfg.env, render=False)) for _ in range(n_envs)])
    vec.seed(cfg.seed)
    return vec


def _case(env: str, n_envs: int, steps: int, repeats: int, floors: bool) -> dict:
    from vlmrm_exp.render import make_vec_env
    from vlmrm_exp.wrappers import RewardModelVecEnv

    cfg = compose([f"env={env}", f"n_envs={n_envs}"])
    bare, inputs = _bare_vec_env(cfg, n_envs), make_vec_env(cfg, need_frames=False)
    envs = {"bare": bare, "inputs": inputs, "wrapped": RewardModelVecEnv(inputs, ZeroReward())}
    if floors:
        envs.update(floor=PassThrough(inputs), least=LeastReward(inputs, ZeroReward()))
    bare.reset()
    inputs.reset()
    actions = random_actions(bare, steps)
    fns = {name: (lambda v=vec: roll(v, actions)) for name, vec in envs.items()}
    times = side_by_side(fns, repeats, shuffle_seed=0)
    bare.close()
    inputs.close()
    us = {k: median(v) / steps * 1e6 for k, v in times.items()}
    return {
        "overhead": ratio(times, "wrapped", "inputs") - 1,
        "framework": ratio(times, "wrapped", "bare") - 1,
        **{key: ratio(times, key, "inputs") - 1 for key in FLOORS if key in times},
        **{f"{k}_us_per_step": v for k, v in us.items()},
        "wrapper_us_per_env_step": (us["wrapped"] - us["inputs"]) / n_envs,
        "steps": steps,
        "repeats": repeats,
    }


FLOORS = {
    "floor": ("floor: a pass-through VecEnvWrapper", "pass-through / inputs time - 1"),
    "least": ("least: contexts, RewardBatch, model, 2 info keys", "least / inputs time - 1"),
}
# (env, n_envs, vectorized steps per repetition per pipeline step, repetitions per size.repeats,
# whether to measure the floors: not where a step takes milliseconds and the wrapper microseconds)
CASES = (("cartpole", 8, 5, 80, True), ("cartpole", 32, 5, 12, True), ("fetch_reach", 4, 10, 1, False))


def measure(size: Size, work_dir: Path) -> list[Row]:
    rows = []
    for env, n, steps, more, with_floors in CASES:
        r = _case(env, n, steps * size.pipeline_steps, size.repeats * more, with_floors)
        overhead, framework = r.pop("overhead"), r.pop("framework")
        floors = {key: r.pop(key) for key in FLOORS if key in r}
        case = f"{env}, {n} envs"
        # The floors' overheads from the same repetitions sit in the details, beside the wrapper's.
        details = {**r, **floors}
        if overhead > 0.05 and floors:
            details["why"] = (
                f"in this run a pass-through wrapper costs {floors['floor']:+.1%} and the least a reward "
                f"wrapper does (contexts, batch, model call, 2 info keys per env) {floors['least']:+.1%}"
            )
        rows.append(Row(case, "wrapped / inputs time - 1", overhead, "<= 0.05", details=details))
        for key, value in floors.items():
            what, metric = FLOORS[key]
            rows.append(
                Row(
                    f"{case}, {what}",
                    metric,
                    value,
                    details={  # µs per vectorized step over inputs, from the ratios
                        f"{key}_us": value * r["inputs_us_per_step"],
                        "wrapper_us": overhead * r["inputs_us_per_step"],
                    },
                )
            )
        rows.append(
            Row(
                case,
                "wrapped / bare SB3 time - 1",
                framework,
                details={"what": "RewardInputs + wrapper vs DummyVecEnv(Monitor(env))"},
            )
        )
    return rows
