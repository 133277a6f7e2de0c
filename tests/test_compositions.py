"""Every composition of the reward pipeline is either refused by ``validate()`` or computes, at
every step, the reward an independent recomputation gives.

Hypothesis draws env x rm x every_k x fill x views x cache x gt_mix x precompute x n_envs x
vec_env x env.workers. A drawn composition runs a few hundred env steps with random actions through
the real pipeline (sub-envs rendering, composers, the reward wrapper). A recorder between the VecEnv
and the reward wrapper keeps what the envs produced (frames, the views' frames, contexts, env
rewards, dones). The oracle then recomputes each reward from those alone, with the bare
model (no composer) built anew and the documented formulas:

- views: each view is scored as a stream of its own (its own env index for the bare model, so
  a model with history compares each view with that view's earlier frame), combined by mean/min;
- gt_mix: ``(1 - w) * r + w * gt_scale * (success - 1)``, success recomputed from the gripper and
  target against ``env.success.threshold``;
- every_k: scored on steps with ``episode_step % k == 0`` and terminal steps; in between
  ``hold`` repeats the last score and ``extrapolate`` adds the slope between the episode's last
  two scores times the steps since the last one;
- cache and precompute change nothing: the bare model scores the live frame.

``COMPOSITIONS`` examples (fixed seed) run in ``make test``; ``make test-full`` sets
``VLMRM_COMPOSITIONS`` higher. The test prints how many it tried, refused and verified.
"""

from __future__ import annotations

import copy
import os
from collections import Counter

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from stable_baselines3.common.vec_env import VecEnvWrapper

from tests.conftest import compose
from vlmrm_exp.config import ConfigError, validate
from vlmrm_exp.render import StateRenderer, make_vec_env
from vlmrm_exp.rewards import RewardBatch, build_reward_model
from vlmrm_exp.rewards.setup import reward_setup
from vlmrm_exp.wrappers import RewardModelVecEnv

COMPOSITIONS = int(os.environ.get("VLMRM_COMPOSITIONS", "12"))
# Vectorized steps: several episodes per env (auto-resets included); the tiny VLM generates
# text for every frame, so its runs are shorter (CartPole's random episodes last ~20 steps).
STEPS = {"vlm_absolute": 30, "vlm_relative": 30}
DEFAULT_STEPS = 100

RMS = {
    "ground_truth": ["rm=ground_truth"],
    "depth_blind": ["rm=depth_blind"],
    "clip_tiny": ["rm=clip_tiny"],
    "vlm_absolute": ["rm=vlm_tiny", "few_shot=none", "rm.mode=absolute", "rm.max_tokens=4"],
    "vlm_relative": ["rm=vlm_tiny", "few_shot=none", "rm.mode=relative", "rm.max_tokens=4"],
}


def rare(value, default, odds: int = 4):
    """``value`` once in ``odds`` draws: combinations an env refuses stay in the draw, but rarely."""
    return st.sampled_from([value] + [default] * (odds - 1))


@st.composite
def compositions(draw) -> dict:
    env = draw(st.sampled_from(["cartpole", "fetch_reach", "fetch_reach", "minigrid", "pendulum"]))
    mujoco, tabled = env == "fetch_reach", env == "minigrid"
    return {
        "env": env,
        "rm": draw(st.sampled_from(sorted(RMS))),
        "every_k": draw(st.sampled_from([1, 1, 3])),
        "fill": draw(st.sampled_from(["hold", "extrapolate"])),
        "views": draw(st.sampled_from([None, "[front,side]"]) if mujoco else rare("[front,side]", None, 6)),
        "combine": draw(st.sampled_from(["mean", "min"])),
        "cache_size": draw(st.sampled_from([0, 64])),
        "gt_mix": draw(st.sampled_from([0.0, 0.5]) if mujoco else rare(0.5, 0.0, 6)),
        "precompute": draw(st.booleans() if tabled else rare(True, False, 6)),
        "n_envs": draw(st.integers(1, 3)),
        "vec_env": draw(rare("subproc", "dummy")),
        "workers": draw(st.sampled_from([None, 2])),  # subproc with 2+ envs: grouped in 2 worker processes
    }


def composition(env: str, rm: str, **changes) -> dict:
    """A composition with every composer off unless named."""
    return {
        "env": env,
        "rm": rm,
        "every_k": 1,
        "fill": "hold",
        "views": None,
        "combine": "mean",
        "cache_size": 0,
        "gt_mix": 0.0,
        "precompute": False,
        "n_envs": 2,
        "vec_env": "dummy",
        "workers": None,
        **changes,
    }


# Always tried, beside what hypothesis draws: the compositions that were once silently wrong.
KNOWN = [
    composition(
        "fetch_reach", "vlm_relative", views="[front,side]", n_envs=1
    ),  # one history per env *and view*
    composition(
        "fetch_reach",
        "depth_blind",
        views="[front,side]",
        combine="min",
        gt_mix=0.5,
        every_k=3,
        fill="extrapolate",
        n_envs=3,
    ),
    composition("cartpole", "clip_tiny", cache_size=64, every_k=3, fill="extrapolate"),
    composition("minigrid", "clip_tiny", precompute=True, n_envs=3),
    composition("cartpole", "ground_truth", n_envs=3, vec_env="subproc", every_k=3, fill="extrapolate"),
    composition("fetch_reach", "clip_tiny", n_envs=3, vec_env="subproc", workers=2, views="[front,side]"),
    composition("cartpole", "vlm_relative", cache_size=64),  # refused: the cache would serve stale rewards
    composition("minigrid", "vlm_relative", precompute=True),  # refused: the table would be all zeros
]


def overrides(c: dict, composers: bool = True) -> list[str]:
    out = [
        f"env={c['env']}",
        *RMS[c["rm"]],
        f"n_envs={c['n_envs']}",
        f"env.vec_env={c['vec_env']}",
        *(
            [f"env.workers={c['workers']}"]
            if c["workers"] and c["vec_env"] == "subproc" and c["n_envs"] >= 2
            else []
        ),
        f"rm.every_k={c['every_k']}",
        f"rm.fill={c['fill']}",
        "device=cpu",
    ]
    if c["env"] == "fetch_reach":
        out.append("camera=split")  # two cameras in one run: each env's own camera matters
    if composers:
        out += [
            f"rm.cache_size={c['cache_size']}",
            f"rm.gt_mix={c['gt_mix']}",
            "rm.gt_scale=2.0",
            f"rm.precompute={str(c['precompute']).lower()}",
            f"rm.combine={c['combine']}",
        ]
        if c["views"]:
            out.append(f"rm.views={c['views']}")
    return out


class Recorder(VecEnvWrapper):
    """Keeps what the sub-envs produced, before the reward wrapper reads (and drops) the frames."""

    def __init__(self, venv):
        super().__init__(venv)
        self.steps: list[dict] = []

    def reset(self):
        return self.venv.reset()

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self.steps.append(
            {
                "rewards": rewards.copy(),
                "dones": dones.copy(),
                "frames": [i.get("frame") for i in infos],
                "view_frames": [i.get("view_frames") for i in infos],
                "contexts": [copy.deepcopy(i["rm_context"]) for i in infos],
            }
        )
        return obs, rewards, dones, infos


def run_pipeline(cfg, run_dir, n_steps: int):
    """The rewards the pipeline gives at each step, and what the envs produced."""
    renderer = StateRenderer(cfg)
    model = build_reward_model(cfg.rm, reward_setup(cfg, run_dir, renderer))
    # Frames always: the oracle scores live frames also where a table stands in for the model.
    recorder = Recorder(make_vec_env(cfg, need_frames=True))
    venv = RewardModelVecEnv(recorder, model, every_k=cfg.rm.every_k, fill=cfg.rm.fill)
    venv.action_space.seed(cfg.seed)
    venv.reset()
    rewards = []
    for _ in range(n_steps):
        actions = np.stack([venv.action_space.sample() for _ in range(venv.num_envs)])
        rewards.append(venv.step(actions)[1].copy())
    venv.close()
    renderer.close()
    return np.array(rewards), recorder.steps


def bare_scores(cfg_bare, run_dir, steps, queried, views) -> np.ndarray:
    """(steps, envs) scores of the bare model on every queried step, views combined; nan elsewhere.
    Each (env, view) is a stream of its own: the bare model sees it as env index env * k + view."""
    renderer = StateRenderer(cfg_bare)
    model = build_reward_model(cfg_bare.rm, reward_setup(cfg_bare, run_dir, renderer))
    n_views = len(views) if views else 1
    out = np.full(queried.shape, np.nan)
    for t, step in enumerate(steps):
        envs = np.flatnonzero(queried[t])
        frames, contexts = [], []
        for j in range(n_views):  # one call per step, view by view, like the ensemble's
            for i in envs:
                ctx = {k: v for k, v in step["contexts"][i].items() if k != "views"}
                ctx["env_index"] = int(i) * n_views + j
                if views:
                    ctx["camera"] = views[j]
                contexts.append(ctx)
                if model.caps.frames:
                    frames.append(step["view_frames"][i][j] if views else step["frames"][i])
        if not len(envs):
            continue
        batch = RewardBatch(
            np.stack(frames) if frames else None, contexts, np.tile(step["rewards"][envs], n_views)
        )
        scores = np.asarray(model.score(batch), dtype=np.float64).reshape(n_views, len(envs))
        out[t, envs] = scores.min(axis=0) if cfg_bare.rm.combine == "min" else scores.mean(axis=0)
    model.close()
    renderer.close()
    return out


def oracle(cfg, cfg_bare, run_dir, steps) -> np.ndarray:
    k = cfg.rm.every_k
    n_steps, n_envs = len(steps), len(steps[0]["dones"])
    step_of = np.array([[c["episode_step"] for c in s["contexts"]] for s in steps])
    dones = np.array([s["dones"] for s in steps])
    queried = (step_of % k == 0) | dones
    views = steps[0]["contexts"][0].get("views")
    scores = bare_scores(cfg_bare, run_dir, steps, queried, views)
    if cfg.rm.gt_mix:
        w, scale, threshold = cfg.rm.gt_mix, cfg.rm.gt_scale, cfg.env.success.threshold
        success = np.array(
            [
                [np.linalg.norm(np.subtract(c["gripper"], c["target"])) < threshold for c in s["contexts"]]
                for s in steps
            ],
            dtype=np.float64,
        )
        scores = (1 - w) * scores + w * scale * (success - 1.0)
    expected = np.empty((n_steps, n_envs))
    for i in range(n_envs):
        last = prev = None  # (episode step, score) of the episode's last two queries
        for t in range(n_steps):
            if step_of[t, i] == 0:
                last = prev = None
            if queried[t, i]:
                prev, last = last, (step_of[t, i], scores[t, i])
                expected[t, i] = scores[t, i]
            elif cfg.rm.fill == "hold" or prev is None:
                expected[t, i] = last[1]
            else:
                slope = (last[1] - prev[1]) / (last[0] - prev[0])
                expected[t, i] = last[1] + slope * (step_of[t, i] - last[0])
    return expected


def check_composition(c: dict, run_dir, counts: Counter) -> None:
    key = tuple(sorted(c.items()))
    if key in counts:  # hypothesis may draw one composition twice: count (and pay for) it once
        return
    counts[key] = 1
    counts["tried"] += 1
    cfg = compose(overrides(c) + [f"rm.table_dir={run_dir}"])
    try:
        validate(cfg)
    except ConfigError as e:
        assert "\n" not in str(e)
        counts["refused"] += 1
        return
    rewards, steps = run_pipeline(cfg, run_dir, STEPS.get(c["rm"], DEFAULT_STEPS))
    expected = oracle(
        cfg, compose(overrides(c, composers=False) + [f"rm.combine={c['combine']}"]), run_dir, steps
    )
    pixels = cfg.rm.name in ("clip_tiny",)  # float noise between batch sizes; everything else is exact
    tol = {"rtol": 1e-5, "atol": 1e-5} if pixels else {"rtol": 1e-6, "atol": 1e-6}
    bad = np.argwhere(~np.isclose(rewards, expected.astype(np.float32), **tol))
    assert not len(bad), (
        f"{c}: {len(bad)} rewards differ from the oracle, first at (step, env) "
        f"{tuple(bad[0])}: pipeline {rewards[tuple(bad[0])]} oracle {expected[tuple(bad[0])]}"
    )
    counts["verified"] += 1


def test_every_composition_is_refused_or_matches_the_oracle(tmp_path_factory, capsys):
    counts: Counter = Counter()

    def known(fn):
        for c in KNOWN:
            fn = example(c)(fn)
        return fn

    @settings(
        max_examples=COMPOSITIONS,
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    @known
    @given(compositions())
    def check(c):
        check_composition(c, tmp_path_factory.mktemp("composition"), counts)

    check()
    with capsys.disabled():
        print(
            f"\ncompositions: {counts['tried']} tried, {counts['refused']} refused, "
            f"{counts['verified']} verified against the oracle"
        )
    assert counts["verified"] >= 1 and counts["refused"] >= 1


@pytest.mark.parametrize(
    "fill,expected",
    [
        # scores 0, 4, 8, ... on steps 0, 4, 8 (every_k=4): hold repeats, extrapolate continues the line
        ("hold", [0, 0, 0, 0, 4, 4, 4, 4, 8, 8]),
        ("extrapolate", [0, 0, 0, 0, 4, 5, 6, 7, 8, 9]),
    ],
)
def test_every_k_fill_gives_the_documented_reward_at_each_step(fill, expected):
    """A score that grows by 1 per step: extrapolate must reproduce it between queries exactly
    (the old slope divided by k-1 and gave 4 + 4/3 at step 5)."""
    from vlmrm_exp.rewards.base import Capabilities, RewardModel

    class StepScore(RewardModel):
        @classmethod
        def declare(cls, kwargs):
            return Capabilities(frames=False, context=True, history=False, pure=True, env_reward=False)

        def score(self, batch):
            return np.array([c["episode_step"] for c in batch.contexts], dtype=np.float32)

    cfg = compose(["env=fetch_reach", "n_envs=1", "rm.every_k=4", f"rm.fill={fill}"])
    venv = RewardModelVecEnv(make_vec_env(cfg, need_frames=False), StepScore(), every_k=4, fill=fill)
    venv.reset()
    got = [float(venv.step(np.zeros((1, 4)))[1][0]) for _ in range(10)]
    venv.close()
    assert got == expected
