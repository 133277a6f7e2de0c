"""Precomputed reward tables for discrete envs (``rm.precompute=true``; the study's Section 4:
MiniGrid training went from over 10 hours to minutes).

Every reachable state (Taxi: all 500; MiniGrid: every cell the agent can stand on x 4
directions) is rendered once with the run's own renderer, scored in batches by the inner
model, and stored as JSON under ``rm.table_dir``. Training then looks rewards up by the
state in each step's context: no rendering and no model calls.

A table's file name carries a hash of the reward model's settings, the prompts, the env and
a spread sample of the rendered frames, so any change to the model, the prompt or the rendering (size,
tiles, layout) gives a new table instead of stale rewards.

Taxi draws the taxi facing its last move, so its table has each of the 500 states in each of
the 4 orientations (2,000 frames): a look-up is exactly what scoring the live frame gives.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from pathlib import Path

import numpy as np

from vlmrm_exp.config import ConfigError
from vlmrm_exp.rewards.base import RewardBatch, RewardModel, RewardSetup

log = logging.getLogger("vlmrm_exp")

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_TABLE_DIR = REPO_ROOT / "outputs" / "reward_tables"
SCORE_BATCH = 64  # states per call to the inner model while building
KEY_FRAMES = 32  # frames rendered to fingerprint the rendering in a table's key
# Settings that change where or how fast a model runs, not what it answers: not part of the key.
KEY_EXCLUDED = ("device", "batch_size")


class TaxiStates:
    """Taxi-v4: state = ((row * 5 + col) * 5 + passenger) * 4 + destination, 500 in all, each
    drawn with the taxi facing one of 4 ways."""

    def states(self, env) -> list[dict]:
        return [{"state": s, "taxi_orientation": o} for s in range(int(env.unwrapped.observation_space.n))
                for o in range(4)]

    def key(self, context: dict):
        return int(context["state"]), int(context["taxi_orientation"])


class MiniGridStates:
    """MiniGrid: the agent on every cell it can occupy (empty or overlappable, e.g. the goal) x 4 directions.
    The layout must be fixed across episodes (Empty-NxN); the key is position and direction only."""

    def cells(self, env) -> list[tuple[int, int]]:
        grid = env.unwrapped.grid
        return [(x, y) for y in range(grid.height) for x in range(grid.width)
                if (obj := grid.get(x, y)) is None or obj.can_overlap()]

    def states(self, env) -> list[dict]:
        return [{"agent_pos": [x, y], "agent_dir": d} for x, y in self.cells(env) for d in range(4)]

    def key(self, context: dict):
        x, y = context["agent_pos"]
        return int(x), int(y), int(context["agent_dir"])


STATE_SPACES = {"taxi": TaxiStates(), "minigrid": MiniGridStates()}


def observe(renderer, states: list[dict], need_frames: bool, env_index: int = 0):
    """Frames (or None) and reward-model contexts of ``states``, rendered by the run's renderer."""
    env = renderer.env(env_index)
    frames = renderer(states, env_index) if need_frames else None
    contexts = []
    for state in states:
        env.set_state(state)
        contexts.append(env.context())
    return frames, contexts


def table_key(rm_kwargs: dict, setup: RewardSetup, states: list[dict], frames: np.ndarray | None) -> str:
    settings = {"rm": {k: v for k, v in rm_kwargs.items() if k not in KEY_EXCLUDED}, "prompt": setup.prompt,
                "few_shot": setup.few_shot, "env": setup.env_name, "image_size": list(setup.image_size),
                "states": states}
    h = hashlib.sha256(json.dumps(settings, sort_keys=True, default=str).encode())
    if frames is not None:
        h.update(np.ascontiguousarray(frames).data)
    return h.hexdigest()


def build_table(model: RewardModel, setup: RewardSetup, rm_kwargs: dict, rm_name: str, space,
                table_dir: Path) -> tuple[dict, Path, bool]:
    """(key -> reward, the table's file, whether it was computed now rather than loaded)."""
    renderer = setup.render_states
    if not hasattr(renderer, "env"):
        raise ConfigError("rm.precompute=true needs the run's StateRenderer in setup.render_states")
    states = space.states(renderer.env(0))
    # The key fingerprints the rendering with a spread sample of frames: rendering all of them
    # just to find a stored table took longer than training (Taxi: 2,000 frames, 12 s).
    sample = states[:: max(1, len(states) // KEY_FRAMES)]
    sample_frames, _ = observe(renderer, sample, model.needs_frames)
    key = table_key(rm_kwargs, setup, states, sample_frames)
    path = Path(table_dir) / f"{setup.env_name}_{rm_name}_{key[:16]}.json"
    built = not path.is_file()
    if built:
        log.info("precomputing %d %s rewards with rm=%s -> %s", len(states), setup.env_name, rm_name, path)
        frames, contexts = observe(renderer, states, model.needs_frames)
        rewards = []
        for start in range(0, len(states), SCORE_BATCH):
            end = min(start + SCORE_BATCH, len(states))
            batch = RewardBatch(None if frames is None else frames[start:end], contexts[start:end],
                                np.zeros(end - start, dtype=np.float32))
            rewards.extend(float(r) for r in np.asarray(model.score(batch), dtype=np.float32).reshape(-1))
        record = {"key": key, "env": setup.env_name, "rm": rm_name, "rm_kwargs": rm_kwargs, "prompt": setup.prompt,
                  "image_size": list(setup.image_size), "states": states, "rewards": rewards}
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")  # parallel sweep jobs may build the same table
        tmp.write_text(json.dumps(record))
        tmp.replace(path)
    else:
        record = json.loads(path.read_text())
        log.info("loaded %d %s rewards from %s", len(record["states"]), setup.env_name, path)
    table = {space.key(s): np.float32(r) for s, r in zip(record["states"], record["rewards"])}
    return table, path, built


class PrecomputedReward(RewardModel):
    """Rewards looked up by the state in each context; needs no frames."""

    needs_frames = False

    def __init__(self, table: dict, space, path: Path, stats: dict):
        super().__init__()
        self.table, self.space, self.path = table, space, path
        self.stats = stats

    def score(self, batch: RewardBatch) -> np.ndarray:
        out = np.empty(len(batch), dtype=np.float32)
        for i, ctx in enumerate(batch.contexts):
            key = self.space.key(ctx)
            if key not in self.table:
                raise RuntimeError(f"state {key} is not in the reward table {self.path} "
                                   "(the env's layout differs from the one the table was built for)")
            out[i] = self.table[key]
        return out


def wrap(model: RewardModel, value, rm_cfg, setup: RewardSetup) -> RewardModel:
    """COMPOSERS hook: ``rm.precompute=true`` (discrete envs only)."""
    from vlmrm_exp.rewards import model_kwargs

    if value is not True:
        raise ConfigError(f"rm.precompute={value!r}: allowed values are true, false")
    space = STATE_SPACES.get(setup.env_name)
    if space is None:
        raise ConfigError(f"rm.precompute=true: env={setup.env_name} has no finite state table; allowed for env="
                          f"{','.join(STATE_SPACES)}")
    table_dir = Path(rm_cfg.get("table_dir") or DEFAULT_TABLE_DIR).expanduser()
    if not table_dir.is_absolute():
        table_dir = REPO_ROOT / table_dir  # never relative to the working dir
    table, path, built = build_table(model, setup, model_kwargs(rm_cfg), rm_cfg.name, space, table_dir)
    stats = dict(model.stats, table_states=len(table), table_built=int(built))
    model.close()  # training only looks rewards up: free the model (GPU memory, servers) now
    return PrecomputedReward(table, space, path, stats)
