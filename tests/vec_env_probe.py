"""A test-only env for the VecEnv contract tests: every answer says which env gave it.

It lives in its own small module because workers import an env's module to unpickle it, and
this one imports nothing heavy (a test module would run its collection-time code in each worker).
"""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class Probe(gym.Env):
    """Env ``rank``: observations drawn from ``space`` (seeded by reset like a real env), rewards
    from its own RNG, episodes of ``2 + rank`` steps, ended by termination on even ranks and by
    truncation on odd ones, so the envs of a batch reset at different steps."""

    metadata = {"render_modes": ["rgb_array", "human"]}

    def __init__(self, rank: int, space: spaces.Space | None = None, render_mode: str = "rgb_array"):
        self.rank, self.render_mode = rank, render_mode
        # Its own copy: envs built from one space object would share its RNG in one process but
        # not across processes, so seeded envs would differ between VecEnv classes.
        self.observation_space = copy.deepcopy(space) if space else spaces.Box(0.0, 1.0, (2,), np.float32)
        self.action_space = spaces.Discrete(2)
        self.t = self.renders = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is not None:
            self.observation_space.seed(seed)
        self.t = 0
        return self.observation_space.sample(), {"rank": self.rank, "seed": seed, "options": options}

    def step(self, action):
        self.t += 1
        end = self.t == 2 + self.rank
        reward = float(self.np_random.random()) + int(action)
        obs = self.observation_space.sample()
        return obs, reward, end and self.rank % 2 == 0, end and self.rank % 2 == 1, {"t": self.t}

    def render(self):
        self.renders += 1
        if self.render_mode == "rgb_array":
            return np.full((4, 5, 3), 40 * self.rank, np.uint8)
        return None

    def whoami(self, x, scale=1):
        return self.rank, x * scale


def make_probe(rank: int, monitored: bool = False, **kwargs) -> gym.Env:
    """A Probe, in SB3's Monitor if ``monitored`` (for env_is_wrapped)."""
    from stable_baselines3.common.monitor import Monitor

    env = Probe(rank, **kwargs)
    return Monitor(env) if monitored else env
