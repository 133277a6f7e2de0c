"""The pipeline: env -> renderer -> reward model -> learner -> evaluation -> metrics.json."""

from __future__ import annotations

import contextlib
import json
import logging
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from hydra.utils import get_method
from omegaconf import DictConfig, OmegaConf

from vlmrm_exp.config import validate
from vlmrm_exp.device import resolve_device, set_torch_threads
from vlmrm_exp.presets import protocol_notes
from vlmrm_exp.render import StateRenderer

log = logging.getLogger("vlmrm_exp")
PROTOCOL_FILE = "protocol.txt"  # under a study preset: which settings are the paper's, which ours


def run(cfg: DictConfig, run_dir: str | Path) -> dict:
    """Validate the config, then run the selected task (``cfg.task._target_``) in ``run_dir``."""
    validate(cfg)
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    notes = protocol_notes(cfg)  # a study preset says what is the paper's and what is ours
    if notes:
        (run_dir / PROTOCOL_FILE).write_text("\n".join(notes) + "\n")
        if cfg.verbose:
            print("\n".join(notes), flush=True)
    return get_method(cfg.task._target_)(cfg, run_dir)


def build_callbacks(cfg: DictConfig) -> dict:
    """The training callbacks of ``task.callbacks`` by name, in config order, each built from its
    ``_target_`` (a null entry is off). One with ``state()``/``load_state()`` is checkpointed under
    its name. Cheap to build, so a wrong entry is refused before the env and model are built."""
    from hydra.errors import InstantiationException
    from hydra.utils import instantiate

    from vlmrm_exp.errors import ConfigError
    from vlmrm_exp.rewards.scoring import Scoring

    callbacks = {}
    scoring = Scoring.of(cfg)
    if scoring.interpolates:
        from vlmrm_exp.learn.callbacks import InterpolatedRewards, InterpolatedTransitions

        # on-policy: the rollout is corrected before it trains; off-policy: transitions are held
        # back from the replay buffer until their next score (learn/held_back.py)
        on_policy = cfg.algo.get("on_policy", False)
        callbacks["interpolate"] = InterpolatedRewards() if on_policy else InterpolatedTransitions()
    for name, node in (cfg.task.get("callbacks") or {}).items():
        if name == "interpolate":
            raise ConfigError(
                "task.callbacks.interpolate: the name is scoring.fill=interpolate's own; use another"
            )
        if node is None:
            continue
        try:
            callbacks[name] = instantiate(node)
        except InstantiationException as e:
            raise ConfigError(f"task.callbacks.{name}: {' '.join(str(e).split())}") from None
    return callbacks


def find_resume_checkpoint(cfg: DictConfig, run_dir: Path):
    """The run dir's checkpoint to continue from (None: start fresh). Checked before anything
    heavy starts: corrupt -> CheckpointError, another run's -> ConfigError."""
    from vlmrm_exp.errors import ConfigError
    from vlmrm_exp.learn import checkpoint as ckpt

    found = ckpt.find(run_dir)
    if found is None:
        return None
    if OmegaConf.select(cfg, "task.checkpoint.resume", default="auto") == "never":
        raise ConfigError(
            f"task.checkpoint.resume=never: {run_dir} already has {found.path.name}; "
            "use another hydra.run.dir or task.checkpoint.resume=auto"
        )
    found.check_compatible(cfg)
    return found


def train(cfg: DictConfig, run_dir: Path) -> dict:
    """Train (or resume, when ``run_dir`` has a checkpoint), evaluate, write metrics.json and plots:
    build the pipeline, learn, finish. A stop (signal, reward model lost) leaves a checkpoint,
    closes everything, says so in one line and exits non-zero."""
    start = time.time()
    with exits_on_stop():
        resume = resume_point(cfg, run_dir)
        done = run_dir / "metrics.json"
        if resume is not None and resume.complete(cfg.total_timesteps) and done.exists():
            log.info("%s is complete (%d steps): nothing to do", run_dir, resume.num_timesteps)
            return json.loads(done.read_text())
        record_run(cfg, run_dir, resume)
        with Pipeline.build(cfg, run_dir, resume) as pipeline:
            train_time = learn(pipeline)
            metrics = finish(pipeline, train_time, start)
    if cfg.verbose:
        print_table(cfg, metrics, run_dir)
    return metrics


def resume_point(cfg: DictConfig, run_dir: Path):
    """The checkpoint to continue from (None: start fresh), with config mistakes found first."""
    from vlmrm_exp.tracking import wandb_settings

    wandb_settings(cfg)
    return find_resume_checkpoint(cfg, run_dir)


@contextlib.contextmanager
def exits_on_stop():
    """How a run that stops early ends: RunInterrupted (a SystemExit with the exit status) after
    its one line on stderr and, for a signal, the handler before ours called (under submitit the
    job requeues there). A checkpoint that cannot be read (found at start, loaded, or verified
    after a write) ends the run this way with exit 2 and the reader's message as the line."""
    from vlmrm_exp.errors import EXIT_CORRUPT_CHECKPOINT, RunInterrupted
    from vlmrm_exp.learn.checkpoint import CheckpointError

    try:
        try:
            yield
        except CheckpointError as e:
            raise RunInterrupted(EXIT_CORRUPT_CHECKPOINT, str(e)) from e
    except RunInterrupted as stop:
        print(stop.message, file=sys.stderr, flush=True)
        stop.forward_signal()
        raise


def record_run(cfg: DictConfig, run_dir: Path, resume) -> None:
    """The resolved config, the manifest, the seeds and threads: before anything is built."""
    from stable_baselines3.common.utils import set_random_seed

    from vlmrm_exp.manifest import write_manifest

    OmegaConf.save(cfg, run_dir / "config.yaml", resolve=True)
    write_manifest(run_dir, run_dir / "config.yaml", resume.num_timesteps if resume else None)
    set_random_seed(cfg.seed)
    set_torch_threads(cfg.get("torch_threads"))


@dataclass
class Pipeline:
    """One run's env -> renderer -> reward model -> learner, closed together when the run ends."""

    cfg: DictConfig
    run_dir: Path
    renderer: StateRenderer
    reward_env: object  # RewardModelVecEnv
    env: object  # reward_env, or the VecNormalize around it
    model: object  # the SB3 algorithm
    callbacks: dict
    wandb_run: object
    resume: object = None  # the Checkpoint resumed from
    result: tuple = ()  # (metrics, videos) once finished, for W&B

    @classmethod
    def build(cls, cfg: DictConfig, run_dir: Path, resume) -> Pipeline:
        from hydra.utils import get_class
        from stable_baselines3.common.vec_env import VecNormalize

        from vlmrm_exp.learn import build_model
        from vlmrm_exp.render import make_vec_env
        from vlmrm_exp.rewards.scorer import Scorer
        from vlmrm_exp.tracking import build_logger, start_wandb
        from vlmrm_exp.wrappers import RewardModelVecEnv

        device = resolve_device(cfg.device)
        callbacks = build_callbacks(cfg)
        scorer = Scorer(cfg, run_dir)  # the reward wrapper closes the model, the pipeline the renderer
        renderer, reward_model = scorer.renderer, scorer.model
        scoring = scorer.scoring
        reward_env = RewardModelVecEnv(
            make_vec_env(cfg, reward_model.caps.frames, frame_every=scoring.every_k),
            reward_model,
            every_k=scoring.every_k,
            fill=scoring.fill,
        )
        normalize = bool(cfg.env.get("normalize_obs"))
        if resume is not None:
            env = resume.load_vecnormalize(reward_env) if normalize else reward_env
            model = resume.load_model(get_class(cfg.algo._target_), env, device)
        else:
            env = VecNormalize(reward_env, norm_obs=True, norm_reward=False) if normalize else reward_env
            model = build_model(cfg, env, device)
        wandb_run = start_wandb(cfg, run_dir)
        model.set_logger(build_logger(cfg, run_dir, resume.num_timesteps if resume else None, wandb_run))
        if resume is not None:
            resume.restore(model, reward_env, callbacks)
        log.info(
            "training %s on %s with rm=%s camera=%s for %d steps (%d envs, %s)%s",
            cfg.algo.name,
            cfg.env.id,
            cfg.rm.name,
            cfg.camera.name,
            cfg.total_timesteps,
            cfg.n_envs,
            device,
            f", resuming at step {model.num_timesteps}" if resume else "",
        )
        return cls(cfg, run_dir, renderer, reward_env, env, model, callbacks, wandb_run, resume)

    @property
    def vec_normalize(self):
        from stable_baselines3.common.vec_env import VecNormalize

        return self.env if isinstance(self.env, VecNormalize) else None

    def __enter__(self) -> Pipeline:
        return self

    def __exit__(self, *exc) -> None:
        from vlmrm_exp.tracking import finish_wandb

        self.env.close()
        self.renderer.close()
        finish_wandb(self.wandb_run, *self.result)


def learn(pipeline: Pipeline) -> float:
    """Train for the steps that remain, checkpointing as configured; the seconds spent training
    (over every segment of a resumed run). Pre-emption and a lost reward model checkpoint, then
    raise RunInterrupted; a bug in the reward model checkpoints, then raises its own exception."""
    from vlmrm_exp.errors import EXIT_RM_LOST, RunInterrupted, signal_exit_code
    from vlmrm_exp.learn.checkpoint import CHECKPOINT_NAME
    from vlmrm_exp.learn.checkpointer import Checkpointer
    from vlmrm_exp.learn.requeue import requeue_after_loss
    from vlmrm_exp.learn.signals import Preempted, SignalCatcher, stop_message
    from vlmrm_exp.rewards.base import RewardModelFailed, RewardModelUnavailable
    from vlmrm_exp.tracking import dump_final_step

    cfg, model, run_dir, resume = pipeline.cfg, pipeline.model, pipeline.run_dir, pipeline.resume
    remaining = max(int(cfg.total_timesteps) - model.num_timesteps, 0)
    every = cfg.task.checkpoint.every
    trained_before = resume.meta.get("train_time_s", 0.0) if resume else 0.0
    with SignalCatcher() as signals:
        checkpointer = Checkpointer(
            run_dir / CHECKPOINT_NAME,
            cfg,
            pipeline.vec_normalize,
            pipeline.reward_env,
            pipeline.callbacks,
            every,
            signals,
            train_time_before=trained_before,
        )
        try:
            if remaining > 0:
                model.learn(
                    total_timesteps=remaining,
                    callback=[*pipeline.callbacks.values(), checkpointer],
                    progress_bar=cfg.task.progress_bar,
                    reset_num_timesteps=resume is None,
                )
                dump_final_step(model.logger, model.num_timesteps)
                checkpointer.save(final=True)
        except Preempted as p:
            message = stop_message(p.signum, checkpointer.saved_at, cfg.total_timesteps, run_dir)
            raise RunInterrupted(signal_exit_code(p.signum), message, signals.forward) from None
        except RewardModelFailed as e:  # a bug: keep what was learned, then fail with its traceback
            steps = checkpointer.save(inside_step=True)
            log.error("%s: checkpoint at step %d saved in %s", e, steps, run_dir)
            raise (e.__cause__ or e) from None
        except RewardModelUnavailable as e:
            steps = checkpointer.save(inside_step=True)
            if signals.received is not None:  # pre-empted while the server was waited for: a signal's stop
                message = stop_message(signals.received, steps, cfg.total_timesteps, run_dir)
                raise RunInterrupted(signal_exit_code(signals.received), message, signals.forward) from None
            requeued = requeue_after_loss(cfg)
            raise RunInterrupted(
                EXIT_RM_LOST,
                f"reward model unavailable ({e}): checkpoint at step {steps}/"
                f"{cfg.total_timesteps} saved; rerun with hydra.run.dir={run_dir} "
                f"once it is back{requeued}",
            ) from None
    return checkpointer.train_time()


def finish(pipeline: Pipeline, train_time: float, start: float) -> dict:
    """Save the policy, evaluate it, write metrics.json (and hand W&B the result)."""
    from vlmrm_exp.errors import EXIT_RM_LOST, RunInterrupted
    from vlmrm_exp.evaluate import evaluate_run
    from vlmrm_exp.learn.requeue import requeue_after_loss
    from vlmrm_exp.rewards.base import RewardModelFailed, RewardModelUnavailable
    from vlmrm_exp.video import record_videos

    cfg, run_dir, model = pipeline.cfg, pipeline.run_dir, pipeline.model
    if cfg.task.save_model:
        model.save(run_dir / "model.zip")
        if pipeline.vec_normalize is not None:
            pipeline.vec_normalize.save(str(run_dir / "vecnormalize.pkl"))
    normalizer = pipeline.vec_normalize.normalize_obs if pipeline.vec_normalize is not None else None
    try:
        metrics = evaluate_run(
            cfg,
            run_dir,
            model,
            pipeline.vec_normalize,
            pipeline.reward_env,
            pipeline.callbacks["metrics"].curve if "metrics" in pipeline.callbacks else [],
        )
    except RewardModelFailed as e:  # a bug: training is saved; fail with the model's own error
        raise (e.__cause__ or e) from None
    except RewardModelUnavailable as e:
        requeued = requeue_after_loss(cfg)
        raise RunInterrupted(
            EXIT_RM_LOST,
            f"reward model unavailable during evaluation ({e}); training is saved: "
            f"rerun with hydra.run.dir={run_dir} to evaluate{requeued}",
        ) from None
    videos = record_videos(
        cfg,
        model,
        run_dir,
        int(OmegaConf.select(cfg, "task.video.n_episodes", default=0)),
        normalizer,
        fps=int(OmegaConf.select(cfg, "task.video.fps", default=25)),
    )
    metrics["train_time_s"] = train_time
    metrics["wall_time_s"] = time.time() - start
    (run_dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
    pipeline.result = (metrics, videos)
    return metrics


def print_table(cfg: DictConfig, metrics: dict, run_dir: Path) -> None:
    rows = [
        ("env", cfg.env.id),
        ("reward model", cfg.rm.name),
        ("camera", cfg.camera.name),
        ("algo", cfg.algo.name),
        ("seed", cfg.seed),
    ]
    for key in (
        "total_timesteps",
        "success_rate",
        "within_0_12",
        "corridor_fraction",
        "axis_share",
        "axis_cosine",
        "mean_final_distance",
        "rm_gt_pearson",
        "gt_return_mean",
        "rm_return_mean",
        "rm_calls",
        "wall_time_s",
    ):
        if key in metrics:
            v = metrics[key]
            rows.append((key, "n/a" if v is None else f"{v:.3f}" if isinstance(v, float) else v))
    width = max(len(k) for k, _ in rows)
    print("\n".join(f"  {k:<{width}}  {v}" for k, v in rows))
    print(f"  run dir: {run_dir}")
