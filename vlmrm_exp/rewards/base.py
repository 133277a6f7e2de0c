"""The one interface every reward model implements.

A reward model gets one batch per vectorized step: the frames the sub-envs rendered (or None
when the model reads only state) and one context dict per env (state the env exposes, the
camera that rendered the frame, episode bookkeeping). It returns one float per env. The
VecEnv wrapper never knows which model it calls.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class RewardBatch:
    """Inputs for one scoring call over a subset of the vectorized envs.

    frames: uint8 array (N, H, W, 3) rendered inside each sub-env before auto-reset, or None
        when the model declared ``needs_frames = False``.
    contexts: one dict per env. Always has ``env_index`` (position in the VecEnv),
        ``episode_step`` (0-based step within the episode that produced the frame) and
        ``episode_start`` (True on the first step of an episode). Env-specific keys follow
        (FetchReach: ``gripper``, ``target``, ``camera``, ``image_size``).
    env_rewards: the environment's own reward for these steps (the ground truth), shape (N,).
    """

    frames: np.ndarray | None
    contexts: list[dict]
    env_rewards: np.ndarray
    extras: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.contexts)


class RewardModel:
    """Base class: subclasses set ``needs_frames`` and implement ``score``.

    Heavy imports (torch, open_clip, transformers, openai) and model loading happen in
    ``__init__`` of the backend, never at module import, so composing a config stays instant.
    """

    #: Whether the sub-envs must render a frame for this model. Models that read only state
    #: (ground truth, depth_blind) set False so the pipeline skips rendering entirely.
    needs_frames: bool = True
    #: Counters a backend wants logged (e.g. ``parse_failures``); the wrapper logs them as rm/<name>.
    stats: dict

    def __init__(self) -> None:
        self.stats = {}

    def score(self, batch: RewardBatch) -> np.ndarray:
        """Return rewards of shape (len(batch),) as float32, in the order of ``batch.contexts``."""
        raise NotImplementedError

    def close(self) -> None:
        """Release servers, GPU memory, files. Called once at the end of a run."""

    def state(self) -> dict | None:
        """Optional: what a checkpoint must keep for an exact resume beyond ``stats`` (score caches,
        running normalisers), as picklable data; None (the default) when there is nothing."""
        return None

    def load_state(self, state: dict) -> None:
        """Optional: restore what ``state()`` returned, on resume, before training continues."""


@dataclass
class RewardSetup:
    """What the pipeline knows at run time and hands to every reward model's constructor.

    Reward-model configs (``conf/rm/*.yaml``) hold only the model's own settings; everything
    that depends on the rest of the run arrives here, as the ``setup`` keyword argument.
    """

    env_name: str  # the env config's name: cartpole, pendulum, minigrid, taxi, fetch_reach
    n_envs: int
    image_size: tuple[int, int]  # (height, width) frames are rendered at
    prompt: dict  # the resolved prompt config (conf/prompt/<env>.yaml)
    few_shot: dict  # the resolved few-shot config (conf/few_shot/<name>.yaml); {} for none
    run_dir: str  # the Hydra run dir: the only place a model may write files
    # render_states(states, env_index=0) -> uint8 (N, H, W, 3): renders env states (as the
    # few-shot/landscape configs write them) with the run's own renderer and the camera of
    # sub-env `env_index`, so examples always look like what the model is shown in training.
    render_states: object = None
    seed: int = 0


class RewardModelUnavailable(RuntimeError):
    """The model cannot answer any more (server gone after all retries). The run saves a
    checkpoint and exits non-zero instead of training on made-up rewards."""
