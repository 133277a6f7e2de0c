"""Every composition of the reward pipeline is refused by ``validate()`` or computes, at every step,
the reward an independent recomputation of its composers gives; which of the two it must be is
decided by the test's own reading of the rules, never by asking ``validate()``.

What the oracle recomputes, and what it takes from the model. A composition runs 30 vectorized
steps (FetchReach 52: one reset) with random actions through the real pipeline (sub-envs rendering, composers, the reward
wrapper). A recorder between the VecEnv and the reward wrapper keeps what the envs produced
(frames, the views' frames, contexts, env rewards, dones). The oracle recomputes every reward
from those alone: the composers from their documented formulas, the base score from the bare
model (no composer, built anew). So this file checks the composers (every_k fill, views and
combine, gt_mix, cache, table) and trusts the base models, which have exact tests of their own
(CLIP against its formula in test_clip.py; depth_blind against a hand projection and the scripted
VLM's answers and their parse in test_base_models.py):

- views: each view is scored as a stream of its own (its own env index for the bare model, so
  a model with history compares each view with that view's earlier frame), combined by mean, min
  or mean - std_weight * std, minus penalty * std;
- rm=ensemble: each member built as a lone run of it (its own rm=... overrides) and scored in one
  call per step like the ensemble's; with scoring.standardize, each member's scores by the mean
  and std of all it scored so far; the members combined as the views are (per view, before them);
- gt_mix: ``(1 - w) * r + w * gt_scale * (success - 1)``, success recomputed from the gripper and
  target against ``env.success.threshold``;
- every_k: scored on steps with ``episode_step % k == 0`` and terminal steps; in between
  ``hold`` repeats the last score and ``extrapolate`` adds the slope between the episode's last
  two scores times the steps since the last one;
- cache and precompute change nothing: the bare model scores the live frame.

Signal. Every VLM arm runs ``rm=vlm_scripted`` (vlmrm_exp/testing/scripted_vlm.py): the real
VLMReward whose backend answers a hash of the query's pixels (relative mode: the sign of the
hash's change between the two frames), so a composer that mixes up frames, envs or views changes
the rewards. A composition verifies only if its rewards vary across the steps of every env and
across envs: a constant can never verify. Rewards that are constant by nature under random actions
(the env's own reward on cartpole, minigrid and fetch_reach; ``scoring.gt_mix=1``) are not drawn;
``LEGAL`` holds such configurations, which ``validate()`` must accept.

Outcomes. ``refusals(c)`` is the test's reading of the documented rules, from the arms' and envs'
declared capabilities (``ARMS``, ``ENVS``): the keys composition ``c`` breaks. None: ``validate()``
must accept it and the oracle verify it; else ``validate()`` must refuse it, in one line naming
one of those keys.

- ``KNOWN``: compositions that were once silently wrong, each with its stated outcome.
- The draw: per arm, compositions from the space the rules accept and from the space they refuse
  (an accepted one with one key broken). ``make test``: a fixed seed, 2 accepted and 3 refused
  per arm (a refused one costs a validate() only); it prints per arm how many verified and how
  many were refused. The slow tier (make test-full) draws ``VLMRM_COMPOSITIONS`` / 6 accepted
  and as many refused per arm (default 60: 10 + 10) from a fresh seed, printed
  (``VLMRM_COMPOSITION_SEED`` repeats a draw).
- ``LEGAL`` / ``REFUSED``: single configurations at the documented edges.

Mutations this file kills (each applied by hand fails a fast test here):

- rewards/vlm/modes.py, ``Relative.frames_to_show``: the history keyed by ``ctx["env_index"]``
  instead of ``stream_of(ctx)``: KNOWN's fetch_reach vlm_relative scoring.views composition differs
  from the oracle from step 1 on (view 0's frame compared with view 1's earlier one).
- rewards/table.py, ``check``: ``not caps.pure`` dropped: KNOWN's minigrid vlm_absolute
  fallback=previous scoring.precompute and REFUSED's entry are accepted, stated refused.
- config.py, ``_check_choices``: the scoring.gt_scale check dropped: REFUSED's ``scoring.gt_scale=0``
  without scoring.gt_mix is accepted.
- rewards/combine.py, ``combine``: the penalty term dropped (``term = 0 * spread``): KNOWN's
  fetch_reach depth_blind scoring.views penalty=0.5 composition differs from the oracle.
- rewards/members.py, ``MemberEnsemble.declare``: ``and not standardize`` dropped from ``pure``:
  KNOWN's cartpole ensemble standardize=true cache_size=64 is accepted, stated refused.
- rewards/combine.py, ``Standardizer.update``: scores standardised by the statistics before the
  batch: the draw's standardised ensembles differ from the oracle.
"""

from __future__ import annotations

import copy
import os
import random
from collections import Counter, defaultdict
from dataclasses import dataclass

import numpy as np
import pytest
from stable_baselines3.common.vec_env import VecEnvWrapper

from tests.conftest import compose
from vlmrm_exp.config import ConfigError, validate
from vlmrm_exp.device import set_torch_threads
from vlmrm_exp.render import make_vec_env
from vlmrm_exp.rewards import RewardBatch
from vlmrm_exp.rewards.scorer import Scorer
from vlmrm_exp.wrappers import RewardModelVecEnv

# Vectorized steps per env: each env sees a reset (episodes are cut short below; FetchReach's
# last 50 steps, and each of its frames costs ~11 ms of MuJoCo rendering on a CPU).
STEPS = {"fetch_reach": 52}
DEFAULT_STEPS = 30
# make test: accepted and refused compositions drawn per arm (the refused ones cost a validate() only)
FAST_ACCEPTED, FAST_REFUSED = 2, 3
FAST_SEED = 34713  # draws every arm, env and composer, and refusals of each kind (checked below)
SLOW_COMPOSITIONS = int(os.environ.get("VLMRM_COMPOSITIONS", "60"))
VIEWS = "[front,side]"
VERIFIED = "verified"


# ---- what the rules are read from: the envs' and the arms' declared capabilities


@dataclass(frozen=True)
class Env:
    mujoco: bool = False  # free cameras: camera=split, scoring.views
    table: bool = False  # a finite state table: scoring.precompute
    success: bool = False  # a per-state success check: scoring.gt_mix
    # cut episodes short so a run of STEPS sees several (gym's TimeLimit); pixels small and cheap
    overrides: tuple[str, ...] = ()


ENVS = {
    # CartPole draws its cart at a fixed 100 pixels up: a frame under ~130 pixels shows nothing
    "cartpole": Env(overrides=("env.render_size=[160,160]",)),
    "pendulum": Env(overrides=("env.render_size=[64,64]", "+env.make_kwargs.max_episode_steps=20")),
    "minigrid": Env(
        table=True, overrides=("env.render_size=[60,60]", "+env.make_kwargs.max_episode_steps=15")
    ),
    "fetch_reach": Env(mujoco=True, success=True, overrides=("env.render_size=[64,64]",)),
}


@dataclass(frozen=True)
class Arm:
    """What an rm's reward depends on, as its docs declare it (``Capabilities``)."""

    overrides: tuple[str, ...]
    frames: bool  # scores pixels
    history: bool = False  # compares with earlier frames of the episode (relative mode)
    env_reward: bool = False  # is the env's own reward
    reads_state: bool = False  # reads the env's state or camera beyond the frame
    unreadable: bool = False  # some answers are unreadable (not a VLM's frames): they take rm.fallback
    envs: tuple[str, ...] | None = None  # the envs it works on (None: any)
    signal_envs: tuple[str, ...] | None = None  # where its reward varies under random actions
    # rm=ensemble: each member's overrides as a lone run of it (the arm's capabilities are theirs combined)
    members: tuple[tuple[str, ...], ...] = ()

    def pure(self, c: dict) -> bool:
        """A frame's or state's reward never depends on earlier answers (fallback=previous does, and
        standardised members, by their running statistics)."""
        return (
            not self.history
            and not ((self.frames or self.unreadable) and c["fallback"] == "previous")
            and not (self.members and c["standardize"])
        )

    def frame_only(self, c: dict) -> bool:
        """A function of the frame's pixels alone: an exact frame cache holds."""
        return self.frames and self.pure(c) and not (self.reads_state or self.env_reward)

    def state_function(self, c: dict) -> bool:
        """A function of the state alone: a table over the states holds."""
        return self.pure(c) and not self.env_reward


VLM = ("rm=vlm_scripted", "few_shot=none")
ARMS = {
    "ground_truth": Arm(("rm=ground_truth",), frames=False, env_reward=True, signal_envs=("pendulum",)),
    "depth_blind": Arm(("rm=depth_blind",), frames=False, reads_state=True, envs=("fetch_reach",)),
    "clip_tiny": Arm(("rm=clip_tiny",), frames=True),
    "vlm_absolute": Arm((*VLM, "rm.mode=absolute"), frames=True),
    "vlm_relative": Arm((*VLM, "rm.mode=relative"), frames=True, history=True),
    # two architectures, each a function of the frame (the VLM with a numeric fallback): the
    # ensemble is one too, unless scoring.standardize makes it depend on the scores before
    "ensemble": Arm(
        ("rm=ensemble", "rm.members=[clip_tiny,{rm:vlm_scripted,fallback:0}]", "few_shot=none"),
        frames=True,
        members=(("rm=clip_tiny",), (*VLM, "rm.fallback=0")),
    ),
    # a VLM's error sources as knobs, each on: per-state lateral error, saturation, perspective, and
    # a quarter of the answers unreadable (through rm.fallback); unrounded, so 64-px frames vary
    "surrogate": Arm(
        (
            "rm=surrogate",
            "rm.depth_sensitivity=0.5",
            "rm.lateral_noise_px=2",
            "rm.saturation_px=30",
            "rm.perspective_error=0.5",
            "rm.parse_failure_rate=0.25",
            "rm.integer=false",
        ),
        frames=False,
        reads_state=True,
        unreadable=True,
        envs=("fetch_reach",),
    ),
}


def composition(env: str, rm: str, **changes) -> dict:
    """A composition with every composer off unless named."""
    return {
        "env": env,
        "rm": rm,
        "fallback": "previous" if rm.startswith("vlm") or ARMS[rm].unreadable else None,  # their default
        "every_k": 1,
        "fill": "hold",
        "views": None,
        "combine": "mean",
        "std_weight": 1.0,
        "penalty": 0.0,
        "standardize": False,
        "cache_size": 0,
        "gt_mix": 0.0,
        "gt_scale": 2.0,
        "precompute": False,
        "n_envs": 2,
        "vec_env": "dummy",
        "workers": None,
        "camera": "split" if ENVS[env].mujoco else "fixed",  # two cameras in one run: each env's own matters
        **changes,
    }


def refusals(c: dict) -> list[str]:
    """The keys composition ``c`` breaks, by the documented rules (empty: it must run)."""
    env, arm = ENVS[c["env"]], ARMS[c["rm"]]
    broken = {
        f"rm={c['rm']}": arm.envs is not None and c["env"] not in arm.envs,
        f"camera={c['camera']}": c["camera"] != "fixed" and not env.mujoco,
        "env.workers": c["workers"] is not None
        and (c["vec_env"] != "subproc" or not 1 <= c["workers"] <= c["n_envs"]),
        "scoring.gt_scale": not c["gt_scale"] > 0,
        "scoring.cache_size": c["cache_size"] != 0 and not arm.frame_only(c),
        "scoring.precompute": c["precompute"] and not (env.table and arm.state_function(c)),
        "scoring.views": c["views"] is not None and not env.mujoco,
        "scoring.gt_mix": c["gt_mix"] != 0 and not (env.success and 0 < c["gt_mix"] <= 1),
        "scoring.every_k": c["every_k"] > 1 and arm.history,
        "scoring.standardize": c["standardize"] and not arm.members,
        # a disagreement needs two scores: two members, or two views (VIEWS names two)
        "scoring.penalty": c["penalty"] != 0 and len(arm.members) < 2 and not c["views"],
    }
    return [key for key, bad in broken.items() if bad]


def overrides(c: dict) -> list[str]:
    out = [
        f"env={c['env']}",
        *ENVS[c["env"]].overrides,
        *ARMS[c["rm"]].overrides,
        f"camera={c['camera']}",
        f"n_envs={c['n_envs']}",
        f"env.vec_env={c['vec_env']}",
        f"scoring.every_k={c['every_k']}",
        f"scoring.fill={c['fill']}",
        f"scoring.cache_size={c['cache_size']}",
        f"scoring.gt_mix={c['gt_mix']}",
        f"scoring.gt_scale={c['gt_scale']}",
        f"scoring.precompute={str(c['precompute']).lower()}",
        f"scoring.combine={c['combine']}",
        f"scoring.std_weight={c['std_weight']}",
        f"scoring.penalty={c['penalty']}",
        f"scoring.standardize={str(c['standardize']).lower()}",
        "device=cpu",
    ]
    if c["fallback"] is not None:
        out.append(f"rm.fallback={c['fallback']}")
    if c["workers"] is not None:
        out.append(f"env.workers={c['workers']}")
    if c["views"]:
        out.append(f"scoring.views={c['views']}")
    return out


# ---- the pipeline, recorded, and the oracle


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


def run_pipeline(cfg, run_dir, n_steps: int, need_frames: bool):
    """The rewards the pipeline gives at each step, and what the envs produced."""
    set_torch_threads(cfg.get("torch_threads"))  # as run() does (1: tiny models gain nothing from more)
    scorer = Scorer(cfg, run_dir)
    model = scorer.model
    # Frames whenever the bare model reads them: the oracle scores live frames where a table stands in.
    recorder = Recorder(make_vec_env(cfg, need_frames=need_frames, frame_every=cfg.scoring.every_k))
    venv = RewardModelVecEnv(recorder, model, every_k=cfg.scoring.every_k, fill=cfg.scoring.fill)
    venv.action_space.seed(cfg.seed)
    venv.reset()
    rewards = []
    for _ in range(n_steps):
        actions = np.stack([venv.action_space.sample() for _ in range(venv.num_envs)])
        rewards.append(venv.step(actions)[1].copy())
    venv.close()  # closes the model
    scorer.renderer.close()
    return np.array(rewards), recorder.steps


def bare_config(cfg):
    """The run's config with every composer off: the model the oracle takes base scores from."""
    bare = copy.deepcopy(cfg)
    bare.scoring.cache_size, bare.scoring.gt_mix, bare.scoring.precompute, bare.scoring.views = (
        0,
        0.0,
        False,
        None,
    )
    return bare


def lone_configs(c: dict, cfg, run_dir) -> list:
    """The configs of the bare models the oracle takes base scores from: the run's own with every
    composer off, or for rm=ensemble each member's as a lone run of it (its own rm=... overrides)."""
    arm = ARMS[c["rm"]]
    if not arm.members:
        return [bare_config(cfg)]
    rest = [o for o in overrides(c) if o not in arm.overrides]
    return [bare_config(compose([*rest, *member, f"scoring.table_dir={run_dir}"])) for member in arm.members]


def combined(scores: np.ndarray, scoring) -> np.ndarray:
    """The documented combine over axis 0: mean, min or mean - std_weight * std, minus penalty * std
    (std over axis 0, population)."""
    std = scores.std(axis=0)
    rule = {
        "mean": scores.mean(axis=0),
        "min": scores.min(axis=0),
        "mean_minus_std": scores.mean(axis=0) - scoring.std_weight * std,
    }[scoring.combine]
    return rule - scoring.penalty * std


def standardized(history: list, scores: np.ndarray) -> np.ndarray:
    """A member's scores of one call by the mean and std of all it scored so far, this call included
    (std 1 while it is 0); ``history`` keeps them."""
    history.extend(scores.tolist())
    std = np.std(history)
    return (scores - np.mean(history)) / (std if std > 0 else 1.0)


def model_scores(cfg, run_dir, steps, queried, views) -> list:
    """Per step: the scores of one bare model (view-major, (views * queried envs,)) in one call like
    the ensemble's, or None where no env was queried. Each (env, view) is a stream of its own: the
    bare model sees it as env index env * k + view."""
    scorer = Scorer(cfg, run_dir)
    model = scorer.model
    n_views = len(views) if views else 1
    out = []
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
            out.append(None)
            continue
        batch = RewardBatch(
            np.stack(frames) if frames else None, contexts, np.tile(step["rewards"][envs], n_views)
        )
        out.append(np.asarray(model.score(batch), dtype=np.float64).reshape(-1))
    scorer.close()
    return out


def bare_scores(c: dict, cfg, run_dir, steps, queried, views) -> np.ndarray:
    """(steps, envs) scores on every queried step, members (rm=ensemble: standardised if asked, then
    combined) and views combined; nan elsewhere."""
    per_model = [model_scores(lone, run_dir, steps, queried, views) for lone in lone_configs(c, cfg, run_dir)]
    histories = [[] for _ in per_model]
    n_views = len(views) if views else 1
    out = np.full(queried.shape, np.nan)
    for t in range(len(steps)):
        if per_model[0][t] is None:
            continue
        members = [m[t] for m in per_model]
        if cfg.scoring.standardize:
            members = [standardized(h, m) for h, m in zip(histories, members)]
        # the ensemble is a reward model: its rewards are float32, as every model's
        scores = (
            combined(np.stack(members), cfg.scoring).astype(np.float32)
            if ARMS[c["rm"]].members
            else members[0]
        )
        out[t, queried[t]] = combined(scores.reshape(n_views, -1), cfg.scoring)
    return out


def oracle(c: dict, cfg, run_dir, steps) -> tuple[np.ndarray, np.ndarray]:
    """The expected reward at every (step, env), and the size of what it is computed from."""
    k = cfg.scoring.every_k
    n_steps, n_envs = len(steps), len(steps[0]["dones"])
    step_of = np.array([[c["episode_step"] for c in s["contexts"]] for s in steps])
    dones = np.array([s["dones"] for s in steps])
    queried = (step_of % k == 0) | dones
    views = steps[0]["contexts"][0].get("views")
    scores = bare_scores(c, cfg, run_dir, steps, queried, views)
    if cfg.scoring.gt_mix:
        w, scale, threshold = cfg.scoring.gt_mix, cfg.scoring.gt_scale, cfg.env.success.threshold
        success = np.array(
            [
                [np.linalg.norm(np.subtract(c["gripper"], c["target"])) < threshold for c in s["contexts"]]
                for s in steps
            ],
            dtype=np.float64,
        )
        scores = (1 - w) * scores + w * scale * (success - 1.0)
    expected = np.empty((n_steps, n_envs))
    # the size of what each reward is computed from: rewards are float32, so an extrapolated one is
    # exact only up to the rounding of the two scores it is drawn from (large ones can cancel)
    scale = np.empty((n_steps, n_envs))
    for i in range(n_envs):
        last = prev = None  # (episode step, score) of the episode's last two queries
        for t in range(n_steps):
            if step_of[t, i] == 0:
                last = prev = None
            if queried[t, i]:
                prev, last = last, (step_of[t, i], scores[t, i])
                expected[t, i] = scale[t, i] = scores[t, i]
            elif cfg.scoring.fill == "hold" or prev is None:
                expected[t, i] = scale[t, i] = last[1]
            else:
                slope = (last[1] - prev[1]) / (last[0] - prev[0])
                expected[t, i] = last[1] + slope * (step_of[t, i] - last[0])
                scale[t, i] = max(abs(last[1]), abs(prev[1]), abs(expected[t, i]))
    return expected, np.abs(scale)


def assert_signal(c: dict, rewards: np.ndarray) -> None:
    """A constant verifies nothing: every env's rewards vary over the steps, and the envs differ."""
    flat = [i for i in range(rewards.shape[1]) if np.unique(rewards[:, i]).size == 1]
    assert not flat, f"{c}: env(s) {flat} got one reward at every step ({rewards[0, flat[0]]})"
    if rewards.shape[1] > 1:
        assert any(not np.array_equal(rewards[:, 0], rewards[:, i]) for i in range(1, rewards.shape[1])), (
            f"{c}: every env got the same rewards"
        )


def outcome(c: dict, run_dir) -> str:
    """``VERIFIED``, or the refusal's message; fails if the pipeline differs from the oracle."""
    cfg = compose([*overrides(c), f"scoring.table_dir={run_dir}"])
    try:
        validate(cfg)
    except ConfigError as e:
        return str(e)
    n_steps = STEPS.get(c["env"], DEFAULT_STEPS)
    rewards, steps = run_pipeline(cfg, run_dir, n_steps, need_frames=ARMS[c["rm"]].frames)
    expected, scale = oracle(c, cfg, run_dir, steps)
    pixels = c["rm"] in ("clip_tiny", "ensemble")  # float noise between batch sizes; everything else is exact
    tol = 1e-5 if pixels else 1e-6
    bad = np.argwhere(np.abs(rewards - expected.astype(np.float32)) > tol * (1 + scale))
    assert not len(bad), (
        f"{c}: {len(bad)} rewards differ from the oracle, first at (step, env) "
        f"{tuple(bad[0])}: pipeline {rewards[tuple(bad[0])]} oracle {expected[tuple(bad[0])]}"
    )
    assert_signal(c, rewards)
    return VERIFIED


def check(c: dict, run_dir) -> str:
    """Runs ``c`` and fails unless the outcome is the one the rules give: verified when
    ``refusals(c)`` is empty, else one line that starts with one of its keys. Returns the outcome."""
    want = refusals(c)
    got = outcome(c, run_dir)
    if not want:
        assert got == VERIFIED, f"{c}: the rules accept it, validate() refused it: {got}"
        return VERIFIED
    assert got != VERIFIED, f"{c}: the rules refuse it ({', '.join(want)}), validate() accepted it"
    assert "\n" not in got, got
    assert any(got.startswith(key) for key in want), f"{c}: refused for {got!r}, the rules name {want}"
    return "refused"


# ---- the compositions that were once silently wrong, each with its stated outcome


KNOWN = [
    # one history per env *and view*: relative mode under scoring.views
    (composition("fetch_reach", "vlm_relative", views=VIEWS), VERIFIED),
    (
        composition(
            "fetch_reach",
            "depth_blind",
            views=VIEWS,
            combine="min",
            gt_mix=0.5,
            every_k=3,
            fill="extrapolate",
            n_envs=3,
        ),
        VERIFIED,
    ),
    (composition("cartpole", "clip_tiny", cache_size=64, every_k=3, fill="extrapolate"), VERIFIED),
    (composition("minigrid", "clip_tiny", precompute=True, n_envs=3), VERIFIED),
    (composition("pendulum", "ground_truth", n_envs=3, every_k=3, fill="extrapolate"), VERIFIED),
    # the one composition in make test with worker processes (each costs seconds to start)
    (
        composition("fetch_reach", "vlm_absolute", n_envs=3, vec_env="subproc", workers=2, views=VIEWS),
        VERIFIED,
    ),
    # an absolute VLM with a numeric fallback is a function of the state: cached and tabled exactly
    (composition("minigrid", "vlm_absolute", fallback=0, precompute=True, cache_size=64), VERIFIED),
    # the cache would serve stale rewards: relative mode, and fallback=previous (earlier answers)
    (composition("cartpole", "vlm_relative", cache_size=64), "scoring.cache_size"),
    (composition("cartpole", "vlm_absolute", cache_size=64), "scoring.cache_size"),
    # a table holds one reward per state: relative mode (it would be all zeros), and an absolute
    # VLM with fallback=previous (its reward depends on the answers before it)
    (composition("minigrid", "vlm_relative", precompute=True), "scoring.precompute"),
    (composition("minigrid", "vlm_absolute", precompute=True), "scoring.precompute"),
    (composition("fetch_reach", "vlm_relative", every_k=3), "scoring.every_k"),
    (composition("fetch_reach", "depth_blind", gt_mix=0.5, gt_scale=0), "scoring.gt_scale"),
    # the views' scores under Coste et al.'s rule and the disagreement penalty
    (
        composition(
            "fetch_reach", "depth_blind", views=VIEWS, combine="mean_minus_std", std_weight=0.5, penalty=0.5
        ),
        VERIFIED,
    ),
    # members that are functions of the frame: the ensemble is one, cached exactly; standardised, it is not
    (
        composition("cartpole", "ensemble", cache_size=64, every_k=3, fill="extrapolate", combine="min"),
        VERIFIED,
    ),
    (composition("cartpole", "ensemble", standardize=True, cache_size=64), "scoring.cache_size"),
]


def _known_id(case) -> str:
    c, want = case
    changed = [
        f"{k}={v}" for k, v in c.items() if k not in ("env", "rm") and v != composition(c["env"], c["rm"])[k]
    ]
    return "-".join([c["env"], c["rm"], *changed, want])


@pytest.mark.parametrize("case", KNOWN, ids=_known_id)
def test_known_composition_has_its_stated_outcome(case, tmp_path):
    c, want = case
    assert refusals(c) == ([] if want == VERIFIED else [want]), "the rules disagree with the stated outcome"
    got = check(c, tmp_path)
    assert got == (VERIFIED if want == VERIFIED else "refused")


# ---- the draw: from the compositions the rules accept, and from those they refuse


def draw_accepted(rng: random.Random, rm: str, subproc: bool) -> dict:
    """A composition of ``rm`` that the rules accept and whose reward carries signal; worker
    processes (env.vec_env=subproc) only if ``subproc``."""
    arm = ARMS[rm]
    env = rng.choice([e for e in ENVS if e in (arm.signal_envs or arm.envs or ENVS)])
    c = composition(env, rm)
    if rm == "vlm_absolute" or arm.unreadable:
        c["fallback"] = rng.choice(["previous", 0])
    n_envs = rng.randint(1, 3)
    vec_env = rng.choice(["dummy"] * 5 + ["subproc"]) if subproc else "dummy"
    c.update(
        n_envs=n_envs,
        vec_env=vec_env,
        workers=rng.choice([None, 2]) if vec_env == "subproc" and n_envs >= 2 else None,
        fill=rng.choice(["hold", "extrapolate"]),
        every_k=1 if arm.history else rng.choice([1, 3]),
    )
    if arm.members:  # drawn first: standardised members are impure (no cache, no table)
        c["standardize"] = rng.choice([False, True])
    if arm.frame_only(c):
        c["cache_size"] = rng.choice([0, 64])
    if ENVS[env].table and arm.state_function(c):
        c["precompute"] = rng.choice([False, True, True])
    if ENVS[env].mujoco:
        c.update(views=rng.choice([None, VIEWS]), combine=rng.choice(["mean", "min"]))
    if ENVS[env].success:
        c.update(gt_mix=rng.choice([0.0, 0.25, 0.5]), gt_scale=rng.choice([1.0, 2.0]))
    if arm.members or c["views"]:  # scores to combine: the rule, its lambda and the penalty
        c.update(
            combine=rng.choice(["mean", "min", "mean_minus_std"]),
            std_weight=rng.choice([0.5, 2.0]),
            penalty=rng.choice([0.0, 0.5]),
        )
    assert not refusals(c), (c, refusals(c))
    return c


def breaks(c: dict) -> dict[str, list[dict]]:
    """rule -> the ways to break it in accepted composition ``c``, each a change of one or two keys."""
    env, arm = ENVS[c["env"]], ARMS[c["rm"]]
    out = {
        "values": [{"gt_scale": 0}, {"gt_scale": -1.0}, {"gt_mix": 1.5}, {"gt_mix": -0.5}],
        "workers": [{"vec_env": "dummy", "workers": 1}, {"vec_env": "subproc", "workers": c["n_envs"] + 1}],
    }
    if not arm.frame_only(c):
        out["cache"] = [{"cache_size": 64}]
    if not (env.table and arm.state_function(c)):
        out["precompute"] = [{"precompute": True}]
    if not env.mujoco:
        out["cameras"] = [{"views": VIEWS}, {"camera": "split"}]
    if not env.success:
        out["gt_mix"] = [{"gt_mix": 0.5}]
    if arm.history:
        out["every_k"] = [{"every_k": 3}]
    if arm.envs is not None:
        out["env"] = [{"env": next(e for e in ENVS if e not in arm.envs)}]
    if not arm.members:
        out["standardize"] = [{"standardize": True}]
        if not c["views"]:
            out["penalty"] = [{"penalty": 0.5}]
    return out


def draw_refused(rng: random.Random, rm: str) -> dict:
    """An accepted composition of ``rm`` with one rule broken (refused before anything starts)."""
    c = draw_accepted(rng, rm, subproc=True)
    options = breaks(c)
    c.update(rng.choice(options[rng.choice(sorted(options))]))
    assert refusals(c), c
    return c


def run_draw(
    seed: int, accepted: int, refused: int, subproc: bool, tmp_path_factory, record_property
) -> tuple[dict[str, Counter], list]:
    """Draws and checks ``accepted`` accepted and ``refused`` refused compositions per arm; prints
    the counts per arm. Returns them, and the (composition, outcome) pairs."""
    rng = random.Random(seed)
    counts: dict[str, Counter] = defaultdict(Counter)
    checked, seen = [], set()
    for rm in ARMS:
        draws = [draw_accepted(rng, rm, subproc) for _ in range(accepted)]
        draws += [draw_refused(rng, rm) for _ in range(refused)]
        for c in draws:
            key = tuple(sorted(c.items()))
            if key in seen:  # one composition drawn twice: count (and pay for) it once
                continue
            seen.add(key)
            checked.append((c, check(c, tmp_path_factory.mktemp("composition"))))
            counts[rm][checked[-1][1]] += 1
    total = sum(counts.values(), Counter())
    lines = [f"compositions drawn (seed {seed}): {total[VERIFIED]} verified, {total['refused']} refused"]
    lines += [f"  {rm}: {counts[rm][VERIFIED]} verified, {counts[rm]['refused']} refused" for rm in ARMS]
    record_property("summary", "\n".join(lines))  # conftest prints it at the end, xdist workers too
    return counts, checked


def test_drawn_compositions_are_refused_or_verified_as_the_rules_say(tmp_path_factory, record_property):
    """make test's draw: a fixed seed, FAST_ACCEPTED accepted and FAST_REFUSED refused compositions
    per arm, in this process (KNOWN has the one with worker processes)."""
    counts, checked = run_draw(
        FAST_SEED, FAST_ACCEPTED, FAST_REFUSED, False, tmp_path_factory, record_property
    )
    for rm in ARMS:
        assert counts[rm][VERIFIED] == FAST_ACCEPTED and counts[rm]["refused"] >= 2, (rm, counts[rm])
    # what the seed was chosen for: every env, each composer, and refusals of each kind
    ran = [c for c, got in checked if got == VERIFIED]
    assert {c["env"] for c in ran} == set(ENVS)
    for composer in ("cache_size", "precompute", "views", "gt_mix"):
        assert any(c[composer] for c in ran), composer
    assert any(c["every_k"] > 1 and c["fill"] == "extrapolate" for c in ran)
    refused = {key.split("=")[0] for c, got in checked if got != VERIFIED for key in refusals(c)}
    assert refused >= {
        "scoring.cache_size",
        "scoring.precompute",
        "scoring.gt_mix",
        "scoring.every_k",
        "rm",
        "env.workers",
        "scoring.standardize",
        "scoring.penalty",
    }
    # the ensemble: standardised, composed with a cache or table, under views, with the penalty
    members = [c for c in ran if c["rm"] == "ensemble"]
    assert any(c["standardize"] for c in members)
    assert any(c["cache_size"] or c["precompute"] for c in members)
    assert any(c["views"] for c in members) and any(c["penalty"] for c in members)
    assert any(c["views"] and c["penalty"] for c in ran if c["rm"] != "ensemble")
    assert any(c["combine"] == "mean_minus_std" for c in ran)


@pytest.mark.slow
def test_a_fresh_draw_of_compositions(tmp_path_factory, record_property):
    """make test-full: VLMRM_COMPOSITIONS accepted compositions (and as many refused) from a new seed."""
    seed = int(os.environ.get("VLMRM_COMPOSITION_SEED") or random.SystemRandom().randrange(2**31))
    per_arm = SLOW_COMPOSITIONS // len(ARMS)
    counts, _ = run_draw(seed, per_arm, per_arm, True, tmp_path_factory, record_property)
    assert all(counts[rm][VERIFIED] and counts[rm]["refused"] for rm in ARMS), f"seed {seed}: {counts}"


# ---- single configurations at the documented edges


LEGAL = [
    ["env=fetch_reach", "scoring.gt_mix=1.0"],  # documented: 1 = the env's sparse ground truth alone
    ["env=fetch_reach", "scoring.gt_mix=1"],
    ["env=fetch_reach", "scoring.gt_mix=0.5", "scoring.gt_scale=50"],  # the gt_mix docstring's example
    ["env=fetch_reach", "scoring.gt_mix=0.5", "scoring.gt_scale=0.001"],
    [
        "env=fetch_reach",
        "rm=ground_truth",
        "scoring.gt_mix=0.5",
    ],  # constant under random actions, still legal
    [
        "env=fetch_reach",
        "rm=vlm_scripted",
        "rm.mode=relative",
        "scoring.views=[front,side]",
        "scoring.gt_mix=1.0",
    ],
    ["env=fetch_reach", "camera=front", "scoring.views=[front,side]"],  # the ensemble docstring's example
    ["env=fetch_reach", "scoring.views=[front]", "scoring.combine=min"],
    ["env=fetch_reach", "scoring.every_k=3", "scoring.fill=extrapolate"],
    ["env=fetch_reach", "algo=ddpg_her", "rm=ground_truth"],
    ["env=cartpole", "rm=clip_tiny", "scoring.cache_size=1"],  # the smallest cache
    ["env=cartpole", "rm=vlm_scripted", "rm.fallback=0", "scoring.cache_size=4096"],
    ["env=cartpole", "rm=vlm_scripted", "rm.mode=relative", "scoring.every_k=1"],
    ["env=minigrid", "rm=clip_tiny", "scoring.precompute=true", "scoring.cache_size=64"],
    ["env=taxi", "rm=vlm_scripted", "rm.fallback=0", "scoring.precompute=true"],
    ["env=cartpole", "n_envs=3", "env.vec_env=subproc", "env.workers=3"],  # workers = n_envs
    ["env=cartpole", "n_envs=3", "env.vec_env=subproc", "env.workers=1"],
]


@pytest.mark.parametrize("config", LEGAL, ids=" ".join)
def test_legal_configuration_passes_validate(config):
    validate(compose(config))


REFUSED = [
    # scoring.gt_scale weighs the success check: 0 drops it, with or without scoring.gt_mix on
    (["env=fetch_reach", "scoring.gt_scale=0"], "scoring.gt_scale=0: allowed values are numbers > 0"),
    (
        ["env=fetch_reach", "scoring.gt_mix=0.5", "scoring.gt_scale=0"],
        "scoring.gt_scale=0: allowed values are numbers > 0",
    ),
    (
        ["env=fetch_reach", "scoring.gt_mix=0.5", "scoring.gt_scale=-1"],
        "scoring.gt_scale=-1: allowed values are numbers > 0",
    ),
    (["env=fetch_reach", "scoring.gt_mix=1.01"], "scoring.gt_mix=1.01: must lie in [0, 1] (0 = off)"),
    (["env=fetch_reach", "scoring.gt_mix=-0.5"], "scoring.gt_mix=-0.5: must lie in [0, 1] (0 = off)"),
    # an absolute VLM with fallback=previous: its reward depends on the answers before it
    (
        ["env=minigrid", "rm=vlm_scripted", "scoring.precompute=true"],
        "scoring.precompute=true: a table holds one reward per state, and this rm's reward depends on "
        "earlier answers (rm.fallback=previous); use scoring.precompute=false (a VLM: rm.mode=absolute "
        "with a numeric rm.fallback, e.g. rm.fallback=0)",
    ),
    (
        ["env=taxi", "rm=vlm_scripted", "rm.fallback=previous", "scoring.precompute=true"],
        "rm.fallback=previous",
    ),
    (["env=cartpole", "n_envs=2", "env.vec_env=subproc", "env.workers=3"], "env.workers=3"),
    # standardize and the penalty act on views or members: a run with neither would ignore them
    (
        ["env=cartpole", "rm=clip_tiny", "scoring.standardize=true"],
        "scoring.standardize=true: it standardises the members of rm=ensemble, and rm=clip_tiny has none",
    ),
    (
        ["env=fetch_reach", "scoring.views=[front,side]", "scoring.standardize=true"],
        "scoring.standardize=true",
    ),
    (
        ["env=cartpole", "rm=clip_tiny", "scoring.penalty=0.5"],
        "scoring.penalty=0.5: it penalises the disagreement across scoring.views or rm.members",
    ),
    (["env=fetch_reach", "scoring.views=[front,side]", "scoring.penalty=-1"], "scoring.penalty=-1: must be"),
    (["env=fetch_reach", "scoring.combine=max"], "scoring.combine='max': allowed values are mean, min, "),
    # rm=ensemble's members: a name that is no rm config, a key the member does not have, no members
    (
        ["rm=ensemble", "rm.members=[depth_blind,nope]"],
        "rm.members.1=nope: no such rm config; allowed: clip,",
    ),
    (
        ["rm=ensemble", "rm.members=[{rm:depth_blind,scal:2}]"],
        "rm.members.0.scal: rm=depth_blind has no such key",
    ),
    (["rm=ensemble"], "rm.members is not set: name the reward models to combine"),
    (["rm=ensemble", "rm.members=[ensemble]"], "rm.members.0=ensemble: an ensemble cannot be a member"),
    # the capabilities of the members: relative mode is history, which every_k cannot render
    (
        [
            "env=cartpole",
            "rm=ensemble",
            "rm.members=[clip_tiny,{rm:vlm_scripted,mode:relative}]",
            "scoring.every_k=2",
        ],
        "scoring.every_k=2 with rm=ensemble: its reward depends on earlier frames of the episode",
    ),
    (
        ["env=cartpole", "rm=ensemble", "rm.members=[depth_blind,clip_tiny]"],
        "rm=ensemble works only on env=fetch_reach",
    ),
]


@pytest.mark.parametrize("config,message", REFUSED, ids=[" ".join(c) for c, _ in REFUSED])
def test_refused_configuration_is_one_line_naming_the_key(config, message):
    with pytest.raises(ConfigError) as e:
        validate(compose(config))
    assert message in str(e.value) and "\n" not in str(e.value), str(e.value)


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
    from tests.test_mutants import StepScore  # the episode step as the score

    cfg = compose(["env=fetch_reach", "n_envs=1", "scoring.every_k=4", f"scoring.fill={fill}"])
    venv = RewardModelVecEnv(make_vec_env(cfg, need_frames=False), StepScore(), every_k=4, fill=fill)
    venv.reset()
    got = [float(venv.step(np.zeros((1, 4)))[1][0]) for _ in range(10)]
    venv.close()
    assert got == expected
