"""Evaluation episodes recorded to MP4 in ``<run_dir>/videos``.

Each video shows, side by side, what the reward model saw (the episode's own camera, at the
model's image size) and, for MuJoCo envs, the env's fixed overview camera (FetchReach: the
default ``fixed`` view), so a gripper parked on the model camera's line of sight is visible as
such. Episode k runs in env rank k (a split camera alternates front/side) with the same seed as
the first evaluation episode of eval env k.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from vlmrm_exp.envs import Camera
from vlmrm_exp.envs.cameras import FIXED, named_views
from vlmrm_exp.evaluate import EVAL_SEED_OFFSET
from vlmrm_exp.render import make_env

VIDEO_DIR = "videos"


def _overview_camera(cfg: DictConfig) -> Camera | None:
    if not cfg.env.get("mujoco", False):
        return None  # one fixed view only: the model's frame already is the overview
    return Camera.from_dict(FIXED, named_views(cfg.env)[FIXED])


def _batch_of_one(obs):
    if isinstance(obs, dict):
        return {k: np.asarray(v)[None] for k, v in obs.items()}
    return np.asarray(obs)[None]


def record_episode(
    cfg: DictConfig, policy, rank: int, seed: int, obs_normalizer=None
) -> tuple[np.ndarray, str]:
    """Frames (T, H, W', 3) of one deterministic episode and the name of the model's camera."""
    env = make_env(cfg, rank=rank, need_frames=False, render=True)
    overview = _overview_camera(cfg)
    try:
        obs, _ = env.reset(seed=seed)

        def frame() -> np.ndarray:
            views = [env.render_frame()]
            if overview is not None:
                views.append(np.ascontiguousarray(env.adapter.render(env.env, overview, env.render_size)))
            return np.concatenate(views, axis=1)

        frames, done = [frame()], False
        while not done:
            # Predict on a batch of one, as in training (scalar observations such as Taxi's too).
            batch = _batch_of_one(obs)
            actions, _ = policy.predict(
                obs_normalizer(batch) if obs_normalizer else batch, deterministic=True
            )
            action = actions[0]
            obs, _, terminated, truncated, _ = env.step(action)
            frames.append(frame())
            done = terminated or truncated
        camera = env.camera.name if env.camera is not None else FIXED
    finally:
        env.close()
    return np.stack(frames), camera


def pad_to_blocks(frames: np.ndarray, block: int = 16) -> np.ndarray:
    """(T, H, W, 3) frames padded with black at the bottom and right to multiples of ``block``."""
    h, w = frames.shape[1:3]
    pad_h, pad_w = -h % block, -w % block
    if not (pad_h or pad_w):
        return frames
    return np.pad(frames, ((0, 0), (0, pad_h), (0, pad_w), (0, 0)))


def record_videos(
    cfg: DictConfig, policy, run_dir: Path, n_episodes: int, obs_normalizer=None, fps: int = 25
) -> list[Path]:
    """Record ``n_episodes`` evaluation episodes; returns the MP4 paths (none when n_episodes is 0)."""
    import imageio.v2 as imageio

    paths = []
    out = Path(run_dir) / VIDEO_DIR
    for k in range(n_episodes):
        frames, camera = record_episode(cfg, policy, k, cfg.seed + EVAL_SEED_OFFSET + k, obs_normalizer)
        out.mkdir(parents=True, exist_ok=True)
        path = out / f"eval_{k}_{camera}.mp4"
        # Padded here to whole 16-pixel macro blocks: imageio-ffmpeg would otherwise rescale them
        # (and warn on every video), e.g. Taxi's 536x456 frames.
        imageio.mimwrite(path, pad_to_blocks(frames), fps=fps, macro_block_size=16)
        paths.append(path)
    return paths
