"""Build envs from the config: the env itself, its camera schedule, and the RewardInputs wrapper."""

from __future__ import annotations

import logging
import os

logging.getLogger("OpenGL").setLevel(logging.WARNING)  # PyOpenGL logs a missing accelerator at INFO
# Headless MuJoCo rendering needs an OpenGL platform chosen before mujoco is imported.
os.environ.setdefault("MUJOCO_GL", "egl")
# The pygame envs (CartPole, Pendulum, Taxi) draw frames into memory surfaces, but their
# pygame.init() makes SDL probe a display (Wayland: "error: XDG_RUNTIME_DIR is invalid or not set
# in the environment.") and a sound card (ALSA errors) first. SDL's dummy drivers skip both.
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

from omegaconf import DictConfig  # noqa: E402

from vlmrm_exp.envs.adapters import ADAPTERS, adapter_for  # noqa: E402
from vlmrm_exp.envs.cameras import Camera, CameraSchedule  # noqa: E402

__all__ = ["ADAPTERS", "Camera", "CameraSchedule", "camera_schedule", "make_env", "make_vec_env"]


def camera_schedule(cfg: DictConfig) -> CameraSchedule | None:
    """The run's cameras, or None for envs without MuJoCo (they have one fixed view)."""
    if not cfg.env.get("mujoco", False):
        return None
    cam = cfg.camera
    if cam.name == "fixed":
        return CameraSchedule("static", {"fixed": cfg.env.default_camera})
    return CameraSchedule(cam.mode, dict(cam.get("views") or {}), cam.get("ranges"),
                          lookat=cfg.env.default_camera.lookat, reference=cam.get("reference"))


def make_env(cfg: DictConfig, rank: int = 0, need_frames: bool = True, render: bool | None = None):
    """One env wrapped in Monitor (the env's own returns) and RewardInputs."""
    from stable_baselines3.common.monitor import Monitor

    from vlmrm_exp.render import RewardInputs
    from vlmrm_exp.rewards.ensemble import ensemble_views

    adapter = adapter_for(cfg.env.name)
    env = adapter.make(cfg.env, render=need_frames if render is None else render)
    env = Monitor(env)
    return RewardInputs(env, adapter, rank, tuple(cfg.env.render_size), need_frames,
                        camera_schedule(cfg), cfg.env.success, frame_every=cfg.rm.get("every_k", 1),
                        views=ensemble_views(cfg))


class FreshInfos(list):
    """DummyVecEnv's info list. SB3 deep-copies it every step; our sub-envs return new info
    dicts each step, so a shallow copy is as safe and skips copying every frame and context
    (about 45% of a CartPole step in the benchmark)."""

    def __deepcopy__(self, memo):
        return list(self)


def make_vec_env(cfg: DictConfig, need_frames: bool, n_envs: int | None = None, seed: int | None = None,
                 render: bool | None = None):
    """The vectorized env; SubprocVecEnv when ``env.vec_env=subproc`` (rendering in parallel)."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    n = n_envs or cfg.n_envs
    fns = [(lambda r=r: make_env(cfg, r, need_frames, render)) for r in range(n)]
    if cfg.env.get("vec_env", "dummy") == "subproc":
        vec = SubprocVecEnv(fns)
    else:
        vec = DummyVecEnv(fns)
        vec.buf_infos = FreshInfos(vec.buf_infos)
    vec.seed(cfg.seed if seed is None else seed)
    return vec
