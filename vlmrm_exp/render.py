"""Frames and state for the reward model, produced inside each sub-env.

``RewardInputs`` wraps one env. After every action, and before SB3's VecEnv auto-resets, it
records what a reward model may see: the frame (only if the model needs pixels), rendered at
the model's size from this episode's camera, and a context dict of state. A terminal step's
frame therefore shows the episode that ended. At episode end it adds the ground-truth success.
"""

from __future__ import annotations

from collections import deque

import gymnasium as gym
import numpy as np

from vlmrm_exp.envs.adapters import EnvAdapter
from vlmrm_exp.envs.cameras import Camera, CameraSchedule

SUCCESS_HISTORY = 64  # steps of context kept for success criteria that look back (Pendulum: 20)


class RewardInputs(gym.Wrapper):
    def __init__(self, env: gym.Env, adapter: EnvAdapter, rank: int, render_size: tuple[int, int],
                 need_frames: bool, cameras: CameraSchedule | None, success_criterion, frame_every: int = 1,
                 views: list[Camera] | None = None):
        super().__init__(env)
        self.adapter, self.rank, self.render_size = adapter, rank, tuple(render_size)
        self.need_frames, self.cameras, self.success_criterion = need_frames, cameras, success_criterion
        self.frame_every = frame_every  # rm.every_k: render only the steps the model will score
        self.base_env = env.unwrapped  # adapters read state from it: found once, not through the wrappers each step
        self.camera: Camera | None = None
        self.views = list(views or [])  # rm.views: extra cameras the ensemble scores every state from
        self.episode_step = 0
        self.history: deque = deque(maxlen=SUCCESS_HISTORY)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        if self.cameras is not None:
            self.camera = self.cameras.for_episode(self.rank, self.base_env.np_random)
        self.episode_step = 0
        self.history.clear()
        return obs, info

    def context(self) -> dict:
        ctx = self.adapter.context(self.base_env)
        ctx["env_index"] = self.rank
        ctx["episode_step"] = self.episode_step
        ctx["episode_start"] = self.episode_step == 0
        ctx["image_size"] = self.render_size  # one shared tuple: no context ever changes it
        if self.camera is not None:
            ctx["camera"] = self.camera.to_dict()
        if self.views:
            ctx["views"] = [v.to_dict() for v in self.views]
        return ctx

    def render_frame(self, camera: Camera | None = None) -> np.ndarray:
        """The current state as the reward model sees it: (H, W, 3) uint8 at the model's size,
        from this episode's camera or the one given."""
        return np.ascontiguousarray(self.adapter.render(self.env, camera or self.camera, self.render_size))

    def set_state(self, state: dict) -> None:
        self.adapter.set_state(self.env, state)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        ctx = self.context()
        self.history.append(ctx)
        info["rm_context"] = ctx
        if self.need_frames and (self.episode_step % self.frame_every == 0 or terminated or truncated):
            info["frame"] = self.render_frame()
            if self.views:
                info["view_frames"] = np.stack([self.render_frame(v) for v in self.views])
        if terminated or truncated:
            info["gt_success"] = self.adapter.success(self.history, terminated, truncated, float(reward),
                                                      self.success_criterion)
        self.episode_step += 1
        return obs, reward, terminated, truncated, info

    def close(self):
        self.adapter.close()
        super().close()
