"""The pipeline: env -> renderer -> reward model -> learner -> evaluation -> metrics.json."""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

import numpy as np
from hydra.utils import get_method
from omegaconf import DictConfig, OmegaConf

from vlmrm_exp.config import validate

log = logging.getLogger("vlmrm_exp")


def run(cfg: DictConfig, run_dir: str | Path) -> dict:
    """Validate the config, then run the selected task (``cfg.task._target_``) in ``run_dir``."""
    validate(cfg)
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    return get_method(cfg.task._target_)(cfg, run_dir)


def resolve_device(device: str) -> str:
    if device != "auto":
        return device
    import torch

    return "cuda" if torch.cuda.is_available() else "cpu"


class StateRenderer:
    """Renders env states with the run's own renderer and cameras (few-shot examples, probes)."""

    def __init__(self, cfg: DictConfig):
        self.cfg, self._envs = cfg, {}

    def env(self, env_index: int = 0):
        from vlmrm_exp.envs import make_env

        if env_index not in self._envs:
            env = make_env(self.cfg, rank=env_index, need_frames=True)
            env.reset(seed=self.cfg.seed + env_index)
            self._envs[env_index] = env
        return self._envs[env_index]

    def __call__(self, states: list[dict], env_index: int = 0) -> np.ndarray:
        env = self.env(env_index)
        frames = []
        for state in states:
            env.set_state(state)
            frames.append(env.render_frame())
        return np.stack(frames)

    def close(self) -> None:
        for env in self._envs.values():
            env.close()
        self._envs.clear()


def reward_setup(cfg: DictConfig, run_dir: Path, renderer: StateRenderer):
    from vlmrm_exp.rewards import RewardSetup

    return RewardSetup(env_name=cfg.env.name, n_envs=cfg.n_envs, image_size=tuple(cfg.env.render_size),
                       prompt=OmegaConf.to_container(cfg.prompt, resolve=True),
                       few_shot=OmegaConf.to_container(cfg.few_shot, resolve=True),
                       run_dir=str(run_dir), render_states=renderer, seed=cfg.seed)


def train(cfg: DictConfig, run_dir: Path) -> dict:
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import VecNormalize

    from vlmrm_exp.analysis.plots import plot_training_curve
    from vlmrm_exp.envs import make_vec_env
    from vlmrm_exp.evaluate import run_episodes, summarize, write_final_offsets, write_plots
    from vlmrm_exp.learn import build_model
    from vlmrm_exp.learn.callbacks import RewardMetrics
    from vlmrm_exp.learn.hack_monitor import HackMonitor
    from vlmrm_exp.rewards import build_reward_model
    from vlmrm_exp.wrappers import RewardModelVecEnv

    start = time.time()
    OmegaConf.save(cfg, run_dir / "config.yaml", resolve=True)
    set_random_seed(cfg.seed)
    device = resolve_device(cfg.device)
    renderer = StateRenderer(cfg)
    reward_model = build_reward_model(cfg.rm, reward_setup(cfg, run_dir, renderer))
    reward_env = RewardModelVecEnv(make_vec_env(cfg, reward_model.needs_frames), reward_model,
                                   every_k=cfg.rm.every_k, fill=cfg.rm.fill)
    env = VecNormalize(reward_env, norm_obs=True, norm_reward=False) if cfg.env.get("normalize_obs") else reward_env
    model = build_model(cfg, env, device)
    model.set_logger(configure(str(run_dir / "logs"), list(cfg.logger.formats)))
    metrics_cb = RewardMetrics(reward_env, curve_every=cfg.task.curve_every)
    # Online reward-hacking monitor (issue 5; task.hack_monitor.enabled switches it).
    hack_cb = HackMonitor.from_config(cfg.task.get("hack_monitor"))
    log.info("training %s on %s with rm=%s camera=%s for %d steps (%d envs, %s)", cfg.algo.name, cfg.env.id,
             cfg.rm.name, cfg.camera.name, cfg.total_timesteps, cfg.n_envs, device)
    model.learn(total_timesteps=cfg.total_timesteps, callback=[metrics_cb, *([hack_cb] if hack_cb else [])],
                progress_bar=cfg.task.progress_bar)
    train_time = time.time() - start
    if cfg.task.save_model:
        model.save(run_dir / "model.zip")
        if isinstance(env, VecNormalize):
            env.save(str(run_dir / "vecnormalize.pkl"))

    metrics = {"total_timesteps": int(model.num_timesteps), "train_time_s": train_time,
               "rm_calls": int(reward_env.calls), "rm_calls_per_step": reward_env.calls / max(reward_env.steps, 1)}
    if cfg.eval.n_episodes > 0:
        normalizer = env.normalize_obs if isinstance(env, VecNormalize) else None
        rollout = run_episodes(cfg, model, reward_model, cfg.eval.n_episodes, normalizer, progress=True)
        metrics.update(summarize(cfg, rollout))
        if "gripper" in rollout["episodes"][0]["final_context"]:
            write_final_offsets(rollout["episodes"], run_dir / "final_offsets.csv")
        write_plots(cfg, rollout["episodes"], run_dir)
    metrics.update({f"rm/{k}": v for k, v in reward_model.stats.items()})
    metrics["wall_time_s"] = time.time() - start
    (run_dir / "training_curve.json").write_text(json.dumps(metrics_cb.curve))
    plot_training_curve(metrics_cb.curve, run_dir / "training_curve.png")
    (run_dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
    env.close()
    renderer.close()
    if cfg.verbose:
        print_table(cfg, metrics, run_dir)
    return metrics


def print_table(cfg: DictConfig, metrics: dict, run_dir: Path) -> None:
    rows = [("env", cfg.env.id), ("reward model", cfg.rm.name), ("camera", cfg.camera.name),
            ("algo", cfg.algo.name), ("seed", cfg.seed)]
    for key in ("total_timesteps", "success_rate", "within_0_12", "corridor_fraction", "axis_share",
                "axis_cosine", "mean_final_distance", "rm_gt_pearson", "gt_return_mean", "rm_return_mean",
                "rm_calls", "wall_time_s"):
        if key in metrics:
            v = metrics[key]
            rows.append((key, "n/a" if v is None else f"{v:.3f}" if isinstance(v, float) else v))
    width = max(len(k) for k, _ in rows)
    print("\n".join(f"  {k:<{width}}  {v}" for k, v in rows))
    print(f"  run dir: {run_dir}")
