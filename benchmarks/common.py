"""What every benchmark shares: the result schema, sizes, side-by-side timing, config and pipeline pieces.

A benchmark module exposes ``TITLE`` and ``measure(size: Size, work_dir: Path) -> list[Row]``
(or raises ``Skip`` with the reason). Ratios are measured side by side in the same process,
interleaved repetition by repetition, and the median ratio is reported: absolute times on a
shared machine drift between runs, ratios of neighbours much less.
"""

from __future__ import annotations

import os
import random
import statistics
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("WANDB_MODE", "offline")

REPO_ROOT = Path(__file__).resolve().parents[1]
CONF_DIR = REPO_ROOT / "conf"
RESULTS_DIR = REPO_ROOT / "benchmarks" / "results"
# Overrides every benchmark config gets: quiet, no logger outputs, no monitors.
QUIET = ["task.progress_bar=false", "verbose=false", "task.callbacks.hack_monitor=null"]


class Skip(Exception):
    """The benchmark cannot run here (a missing optional piece); the message says why."""


@dataclass
class Row:
    """One measured ratio. ``goal`` reads like ">= 0.9" (None: informational); ``details`` holds
    the absolute numbers behind the ratio, for context only (not comparable between runs)."""

    case: str
    metric: str
    value: float | None
    goal: str | None = None
    met: bool | None = None
    details: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.goal is not None and self.value is not None and self.met is None:
            op, threshold = self.goal.split()
            self.met = bool(self.value >= float(threshold) if op == ">=" else self.value <= float(threshold))
        self.details = {k: (round(v, 4) if isinstance(v, float) else v) for k, v in self.details.items()}
        if self.value is not None:
            self.value = round(float(self.value), 4)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Size:
    """How big each benchmark runs. ``smoke`` is for the test suite (seconds, numbers meaningless),
    ``quick`` for a look (a few minutes in all), ``full`` for the record (about 15 minutes on 2 cores)."""

    name: str
    repeats: int  # interleaved repetitions per side-by-side pair (median reported)
    pipeline_steps: int  # vectorized steps per repetition for pipeline timings
    big_models: bool  # include ViT-B-32 (151 M params, ~25 img/s fp32 on 2 cores)
    train_steps: int  # timesteps per training run (items 3 and 4)
    train_repeats: int  # training runs per side (items 3 and 4)
    batch_sizes: tuple[int, ...]  # bf16 vs fp32 (item 7)
    render_frames: int  # frames per repetition (item 8)
    demo_steps: int  # the memory run (item 9)
    vllm_prompts: int  # requests per vLLM measurement (item 6)
    soak_s: float  # seconds of the soak, after its server started (item 12)


SIZES = {
    "smoke": Size(
        "smoke",
        repeats=1,
        pipeline_steps=3,
        big_models=False,
        train_steps=200,
        train_repeats=1,
        batch_sizes=(4,),
        render_frames=5,
        demo_steps=200,
        vllm_prompts=32,
        soak_s=40,
    ),
    "quick": Size(
        "quick",
        repeats=3,
        pipeline_steps=10,
        big_models=True,
        train_steps=1000,
        train_repeats=1,
        batch_sizes=(8, 16, 32, 64),
        render_frames=30,
        demo_steps=1500,
        vllm_prompts=128,
        soak_s=300,
    ),
    "full": Size(
        "full",
        repeats=5,
        pipeline_steps=20,
        big_models=True,
        train_steps=3000,
        train_repeats=2,
        batch_sizes=(8, 16, 32, 64),
        render_frames=60,
        demo_steps=3000,
        vllm_prompts=256,
        soak_s=1200,
    ),
}


def median(values) -> float:
    return float(statistics.median(values))


def side_by_side(
    fns: dict, repeats: int, warmup: bool = True, shuffle_seed: int | None = None
) -> dict[str, list[float]]:
    """Seconds of each callable per repetition, run interleaved (a, b, a, b, ...). With
    ``shuffle_seed`` each repetition runs them in a new order (seeded), so that none always runs
    first or right after the same neighbour: for differences of a percent or two."""
    if warmup:
        for fn in fns.values():
            fn()
    times = {name: [] for name in fns}
    order, rng = list(fns), random.Random(shuffle_seed)
    for _ in range(repeats):
        if shuffle_seed is not None:
            rng.shuffle(order)
        for name in order:
            fn = fns[name]
            start = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - start)
    return times


def ratio(times: dict[str, list[float]], num: str, den: str) -> float:
    """Median over repetitions of times[num] / times[den] (each pair ran back to back)."""
    return median([a / b for a, b in zip(times[num], times[den])])


def compose(overrides: list[str], quiet: list[str] = QUIET):
    """The config exactly as ``python -m vlmrm_exp <overrides>`` composes it, quietened (``quiet``:
    the training task's keys by default; another task needs its own)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    with initialize_config_dir(version_base="1.3", config_dir=str(CONF_DIR)):
        return hydra_compose("config", overrides=list(quiet) + list(overrides))


# ---- model and pipeline pieces -------------------------------------------------------------------------


def vitb32_overrides() -> list[str]:
    """ViT-B-32 with random weights: the real architecture and cost, nothing to download."""
    return ["rm=clip_tiny", "rm.model=ViT-B-32", "rm.batch_size=64"]


def build_rm(cfg, run_dir: Path):
    """The run's reward model and renderer, built as vlmrm_exp.run.train builds them."""
    from vlmrm_exp.config import validate
    from vlmrm_exp.rewards.scorer import Scorer

    validate(cfg)
    scorer = Scorer(cfg, run_dir)
    return scorer.model, scorer.renderer


class Stopwatch:
    """Accumulated seconds and calls of the functions it wraps."""

    def __init__(self):
        self.seconds, self.calls = 0.0, 0

    def wrap(self, fn):
        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - start
                self.calls += 1

        return timed

    def reset(self) -> None:
        self.seconds, self.calls = 0.0, 0


def time_rendering(vec_env) -> Stopwatch:
    """Times every sub-env's ``render_frame`` (DummyVecEnv: the sub-envs live in this process)."""
    watch = Stopwatch()
    for env in vec_env.envs:
        env.render_frame = watch.wrap(env.render_frame)
    return watch


def time_method(obj, name: str) -> Stopwatch:
    """Times ``obj.<name>`` calls (an instance attribute shadows the class's method)."""
    watch = Stopwatch()
    setattr(obj, name, watch.wrap(getattr(obj, name)))
    return watch


def random_actions(vec_env, steps: int, seed: int = 0) -> list[np.ndarray]:
    space = vec_env.action_space
    space.seed(seed)
    return [np.stack([space.sample() for _ in range(vec_env.num_envs)]) for _ in range(steps)]


def roll(vec_env, actions: list[np.ndarray]) -> None:
    for a in actions:
        vec_env.step(a)
