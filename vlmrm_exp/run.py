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


def set_torch_threads(n: int | None) -> None:
    if n:
        import torch

        torch.set_num_threads(int(n))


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
        """A state may name its own ``camera`` (azimuth/elevation/distance/lookat), e.g. few-shot
        examples whose pixel-distance labels hold for one view; else sub-env ``env_index``'s camera."""
        from vlmrm_exp.envs import Camera

        env = self.env(env_index)
        frames = []
        for state in states:
            env.set_state(state)
            camera = Camera.from_dict("state", state["camera"]) if state.get("camera") else None
            frames.append(env.render_frame(camera))
        return np.stack(frames)

    def close(self) -> None:
        for env in self._envs.values():
            env.close()
        self._envs.clear()


def reward_setup(cfg: DictConfig, run_dir: Path, renderer: StateRenderer):
    from functools import partial

    from vlmrm_exp.envs.adapters import adapter_for
    from vlmrm_exp.rewards import RewardSetup
    from vlmrm_exp.rewards.vlm.views import run_cameras

    adapter = adapter_for(cfg.env.name)
    criterion = OmegaConf.to_container(cfg.env.success, resolve=True)
    state_success = partial(adapter.state_success, criterion=criterion) if adapter.has_state_success else None
    return RewardSetup(env_name=cfg.env.name, n_envs=cfg.n_envs, image_size=tuple(cfg.env.render_size),
                       prompt=OmegaConf.to_container(cfg.prompt, resolve=True),
                       few_shot=OmegaConf.to_container(cfg.few_shot, resolve=True),
                       run_dir=str(run_dir), render_states=renderer, seed=cfg.seed, state_success=state_success,
                       cameras=run_cameras(cfg))


def build_callbacks(cfg: DictConfig, reward_env) -> dict:
    """The training callbacks by name, in call order; add one line per callback (None = off).
    A callback with ``state()``/``load_state()`` is checkpointed under its name."""
    from vlmrm_exp.learn.callbacks import RewardMetrics
    from vlmrm_exp.learn.hack_monitor import HackMonitor

    callbacks = {
        "metrics": RewardMetrics(reward_env, curve_every=cfg.task.curve_every),
        # Online reward-hacking monitor (issue 5; task.hack_monitor.enabled switches it).
        "hack_monitor": HackMonitor.from_config(cfg.task.get("hack_monitor")),
    }
    return {name: cb for name, cb in callbacks.items() if cb is not None}


def find_resume_checkpoint(cfg: DictConfig, run_dir: Path):
    """The run dir's checkpoint to continue from (None: start fresh). Checked before anything
    heavy starts: corrupt -> CheckpointError, another run's -> ConfigError."""
    from vlmrm_exp.errors import ConfigError
    from vlmrm_exp.learn import checkpoint as ckpt

    found = ckpt.find(run_dir)
    if found is None:
        return None
    if OmegaConf.select(cfg, "task.checkpoint.resume", default="auto") == "never":
        raise ConfigError(f"task.checkpoint.resume=never: {run_dir} already has {found.path.name}; "
                          "use another hydra.run.dir or task.checkpoint.resume=auto")
    found.check_compatible(cfg)
    return found


def train(cfg: DictConfig, run_dir: Path) -> dict:
    """Train (or resume, when ``run_dir`` has a checkpoint), evaluate, write metrics.json and plots."""
    from hydra.utils import get_class
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import VecNormalize

    from vlmrm_exp.envs import make_vec_env
    from vlmrm_exp.learn import build_model
    from vlmrm_exp.learn import checkpoint as ckpt
    from vlmrm_exp.manifest import write_manifest
    from vlmrm_exp.rewards import RewardModelUnavailable, build_reward_model
    from vlmrm_exp.tracking import build_logger, dump_final_step, finish_wandb, start_wandb, wandb_settings
    from vlmrm_exp.wrappers import RewardModelVecEnv

    start = time.time()
    wandb_settings(cfg)  # config mistakes first
    try:
        resume = find_resume_checkpoint(cfg, run_dir)
    except ckpt.CheckpointError as e:
        ckpt.report(e)
        raise
    if resume is not None and resume.meta["final"] and resume.num_timesteps >= cfg.total_timesteps \
            and (run_dir / "metrics.json").exists():
        log.info("%s is complete (%d steps): nothing to do", run_dir, resume.num_timesteps)
        return json.loads((run_dir / "metrics.json").read_text())
    OmegaConf.save(cfg, run_dir / "config.yaml", resolve=True)
    write_manifest(run_dir, run_dir / "config.yaml", resume.num_timesteps if resume else None)
    set_random_seed(cfg.seed)
    set_torch_threads(cfg.get("torch_threads"))
    device = resolve_device(cfg.device)
    renderer = StateRenderer(cfg)
    reward_model = build_reward_model(cfg.rm, reward_setup(cfg, run_dir, renderer))
    reward_env = RewardModelVecEnv(make_vec_env(cfg, reward_model.needs_frames), reward_model,
                                   every_k=cfg.rm.every_k, fill=cfg.rm.fill)
    normalize = bool(cfg.env.get("normalize_obs"))
    if resume is not None:
        env = resume.load_vecnormalize(reward_env) if normalize else reward_env
        model = resume.load_model(get_class(cfg.algo._target_), env, device)
    else:
        env = VecNormalize(reward_env, norm_obs=True, norm_reward=False) if normalize else reward_env
        model = build_model(cfg, env, device)
    wandb_run = start_wandb(cfg, run_dir)
    model.set_logger(build_logger(cfg, run_dir, resume.num_timesteps if resume else None, wandb_run))
    callbacks = build_callbacks(cfg, reward_env)
    if resume is not None:
        resume.restore(model, reward_env, callbacks)
    remaining = max(int(cfg.total_timesteps) - model.num_timesteps, 0)
    log.info("training %s on %s with rm=%s camera=%s for %d steps (%d envs, %s)%s", cfg.algo.name, cfg.env.id,
             cfg.rm.name, cfg.camera.name, cfg.total_timesteps, cfg.n_envs, device,
             f", resuming at step {model.num_timesteps}" if resume else "")

    def stop(exc: ckpt.RunInterrupted, signals=None):
        env.close()
        renderer.close()
        finish_wandb(wandb_run)
        ckpt.report(exc)
        if signals is not None:
            signals.forward()  # under submitit: requeue the job (it exits there)
        raise exc

    vec_normalize = env if isinstance(env, VecNormalize) else None
    every = OmegaConf.select(cfg, "task.checkpoint.every", default=0)
    trained_before = resume.meta.get("train_time_s", 0.0) if resume else 0.0
    target = cfg.total_timesteps
    with ckpt.SignalCatcher() as signals:
        checkpointer = ckpt.Checkpointer(run_dir / ckpt.CHECKPOINT_NAME, cfg, vec_normalize, reward_env,
                                         callbacks, every, signals, train_time_before=trained_before)
        try:
            if remaining > 0:
                model.learn(total_timesteps=remaining, callback=[*callbacks.values(), checkpointer],
                            progress_bar=cfg.task.progress_bar, reset_num_timesteps=resume is None)
                dump_final_step(model.logger, model.num_timesteps)
                checkpointer.save(final=True)
        except ckpt.Preempted as p:
            message = ckpt.stop_message(p.signum, checkpointer.saved_at, target, run_dir)
            stop(ckpt.RunInterrupted(128 + p.signum, message), signals)
        except RewardModelUnavailable as e:
            steps = checkpointer.save(inside_step=True)
            stop(ckpt.RunInterrupted(ckpt.EXIT_RM_UNAVAILABLE,
                                     f"reward model unavailable ({e}): checkpoint at step {steps}/{target} "
                                     f"saved; rerun with hydra.run.dir={run_dir} once it is back"))
    train_time = checkpointer.train_time()
    if cfg.task.save_model:
        model.save(run_dir / "model.zip")
        if vec_normalize is not None:
            vec_normalize.save(str(run_dir / "vecnormalize.pkl"))
    try:
        metrics, videos = evaluate_and_report(cfg, run_dir, model, vec_normalize, reward_env,
                                              callbacks["metrics"])
    except RewardModelUnavailable as e:
        stop(ckpt.RunInterrupted(ckpt.EXIT_RM_UNAVAILABLE,
                                 f"reward model unavailable during evaluation ({e}); training is saved: "
                                 f"rerun with hydra.run.dir={run_dir} to evaluate"))
    metrics["train_time_s"] = train_time
    metrics["wall_time_s"] = time.time() - start
    (run_dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
    env.close()
    renderer.close()
    finish_wandb(wandb_run, metrics, videos)
    if cfg.verbose:
        print_table(cfg, metrics, run_dir)
    return metrics


def evaluate_and_report(cfg: DictConfig, run_dir: Path, model, vec_normalize, reward_env, curve_cb):
    """Evaluation episodes, videos, final offsets, plots and the training curve; returns (metrics, videos)."""
    from vlmrm_exp.analysis.plots import plot_training_curve
    from vlmrm_exp.evaluate import run_episodes, summarize, write_final_offsets, write_plots
    from vlmrm_exp.video import record_videos

    reward_model = reward_env.reward_model
    metrics = {"total_timesteps": int(model.num_timesteps), "train_time_s": None,
               "rm_calls": int(reward_env.calls), "rm_calls_per_step": reward_env.calls / max(reward_env.steps, 1)}
    # rm/* describe training, like rm_calls: taken before evaluation adds its own calls
    metrics.update({f"rm/{k}": v for k, v in reward_model.stats.items()})
    normalizer = vec_normalize.normalize_obs if vec_normalize is not None else None
    if cfg.eval.n_episodes > 0:
        rollout = run_episodes(cfg, model, reward_model, cfg.eval.n_episodes, normalizer, progress=True)
        metrics.update(summarize(cfg, rollout))
        metrics["eval_rm_calls"] = rollout["rm_calls"]
        if "gripper" in rollout["episodes"][0]["final_context"]:
            write_final_offsets(rollout["episodes"], run_dir / "final_offsets.csv")
        write_plots(cfg, rollout["episodes"], run_dir)
    n_videos = int(OmegaConf.select(cfg, "task.video.n_episodes", default=0))
    videos = record_videos(cfg, model, run_dir, n_videos, normalizer,
                           fps=int(OmegaConf.select(cfg, "task.video.fps", default=25)))
    (run_dir / "training_curve.json").write_text(json.dumps(curve_cb.curve))
    plot_training_curve(curve_cb.curve, run_dir / "training_curve.png")
    return metrics, videos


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
