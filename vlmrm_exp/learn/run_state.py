"""What the rest of a run depends on besides the networks: gathered from the objects that hold
it (each through its own ``state()`` / ``load_state()``), frozen in a ``Snapshot``, put back.

A snapshot holds:
- the RNG states: python, numpy, torch (and CUDA), the action space's;
- every sub-env mid-episode, ``RewardInputs.state()`` (simulator, goal, ``np_random``, the
  gymnasium / Monitor wrappers' counters, episode step, history, camera), read through
  ``env_method`` so that envs in worker processes answer from there;
- the reward wrapper's ``state()`` and the reward model's ``stats`` and ``state()``;
- VecNormalize (pickled: statistics; plus its per-env discounted returns, which its pickle drops);
- the ``state()`` of every callback that has one;
- SB3's collection state (``compat.SB3_ROLLOUT_ATTRS``): last observations, episode starts, episode count,
  episode-info buffers, step count. SB3's own ``save()`` stores these too; checkpoint.py saves the
  model with the snapshot's values set, so that its zip agrees with the snapshot.

Taking one must stay cheap, since on-policy runs keep one from each rollout's start (the policy
does not change while a rollout is collected) and write it when a signal arrives mid-rollout. So
our objects' ``state()`` returns copies that later steps do not change, pickled only when
written; what may hand out live objects (the reward model's ``state()``, VecNormalize, SB3's
buffers) is pickled at once.
"""

from __future__ import annotations

import contextlib
import pickle
import random
from dataclasses import dataclass

import numpy as np

from vlmrm_exp import compat


@dataclass(frozen=True)
class Snapshot:
    num_timesteps: int
    model_attrs: bytes  # pickled SB3 collection state (compat.sb3_rollout_state)
    state: dict  # the checkpoint's state.pkl
    vecnormalize: bytes | None  # pickled VecNormalize (without its venv), None without one
    envs_saved: bool  # False: the sub-envs restart at fresh episodes on resume


def _torch_rng() -> dict:
    import torch

    state = {"cpu": torch.get_rng_state()}
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def _set_torch_rng(state: dict) -> None:
    import torch

    torch.set_rng_state(state["cpu"])
    if "cuda" in state and torch.cuda.is_available() and torch.cuda.device_count() == len(state["cuda"]):
        torch.cuda.set_rng_state_all(state["cuda"])


def rng_state(model) -> dict:
    return {
        "python": random.getstate(),
        "numpy": np.random.get_state(),
        "torch": _torch_rng(),
        "action_space": model.action_space.np_random.bit_generator.state,
    }


def set_rng_state(model, rng: dict) -> None:
    random.setstate(rng["python"])
    np.random.set_state(rng["numpy"])
    _set_torch_rng(rng["torch"])
    model.action_space.np_random.bit_generator.state = rng["action_space"]


def take(model, vec_normalize, reward_env, callbacks: dict, envs: bool = True) -> Snapshot:
    """Freeze everything listed in the module docstring now. ``envs=False`` leaves the sub-envs
    out (they stepped past what the model recorded): a resumed run restarts their episodes."""
    rm = reward_env.reward_model
    state = {
        "rng": rng_state(model),
        "envs": reward_env.env_method("state") if envs else None,
        "reward_env": reward_env.state(),
        "reward_model": {"stats": dict(rm.stats), "state": _pickle(rm.state())},
        "vecnormalize_returns": None if vec_normalize is None else vec_normalize.returns.copy(),
        "callbacks": {name: cb.state() for name, cb in callbacks.items() if hasattr(cb, "state")},
    }
    return Snapshot(
        num_timesteps=int(model.num_timesteps),
        model_attrs=_pickle(compat.sb3_rollout_state(model)),
        state=state,
        vecnormalize=None if vec_normalize is None else _pickle(vec_normalize),
        envs_saved=envs,
    )


def _pickle(obj) -> bytes:
    return pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)


@contextlib.contextmanager
def model_at(model, snapshot: Snapshot):
    """The model's collection state set to the snapshot's for the duration (SB3's ``save``)."""
    now = compat.sb3_rollout_state(model)
    compat.set_sb3_rollout_state(model, pickle.loads(snapshot.model_attrs))
    try:
        yield
    finally:
        compat.set_sb3_rollout_state(model, now)


def restore(model, reward_env, callbacks: dict, state: dict) -> None:
    """Put a snapshot's state back, after SB3 loaded the model (with its collection state) and
    VecNormalize; the RNGs last, so that nothing here draws from them afterwards."""
    if state["envs"] is not None:
        for i, env_state in enumerate(state["envs"]):
            reward_env.env_method("load_state", env_state, indices=[i])
    else:  # fresh, deterministic episodes, different from the ones the run started with
        compat.sb3_reset_on_next_rollout(model)
        reward_env.seed(
            int(np.random.SeedSequence([int(model.seed or 0), int(model.num_timesteps)]).generate_state(1)[0])
        )
    reward_env.load_state(state["reward_env"])
    rm = reward_env.reward_model
    rm.stats.update(state["reward_model"]["stats"])  # public counters, in place: composers share the dict
    rm_state = pickle.loads(state["reward_model"]["state"])
    if rm_state is not None:
        rm.load_state(rm_state)
    vec_normalize = model.get_vec_normalize_env()
    if vec_normalize is not None and state["vecnormalize_returns"] is not None:
        vec_normalize.returns = state["vecnormalize_returns"].copy()  # SB3's: its pickle drops them
    for name, cb_state in state["callbacks"].items():
        if name in callbacks and hasattr(callbacks[name], "load_state"):
            callbacks[name].load_state(cb_state)
    if state["envs"] is None:
        for cb in callbacks.values():
            if hasattr(cb, "restart_episodes"):
                cb.restart_episodes()
    set_rng_state(model, state["rng"])
