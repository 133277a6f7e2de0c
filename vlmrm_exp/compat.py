"""Every use of a dependency's private API, in one place, with the versions it was written for.

Each function here reads or sets something its library does not offer publicly (there is no
public way to do it). They were written against ``WRITTEN_FOR``; the first use under another
installed version logs one warning naming the function and both versions, so a dependency
upgrade shows where to look (``tests/test_architecture.py`` checks that no other module reads
another object's private attribute or imports a private name, and that the installed versions
are the ones written for). Our own VecEnv subclass (vec_env.py) uses the protected members SB3's
``VecEnv`` base class gives its subclasses, as SB3's own subclasses do.
"""

from __future__ import annotations

import logging
from functools import cache
from importlib.metadata import PackageNotFoundError, version

log = logging.getLogger("vlmrm_exp")

# distribution -> the version prefix this module's uses of it were written and tested against
WRITTEN_FOR = {
    "stable-baselines3": "2.9.2",
    "gymnasium-robotics": "1.4.2",
    "submitit": "1.5.4",
    "torch": "2.14",
    "open_clip_torch": "4.3",
}

# SB3's collection state (OffPolicyAlgorithm/OnPolicyAlgorithm): what changes while the algorithm
# collects steps, beyond its networks and optimisers. SB3 saves none of it mid-rollout.
SB3_ROLLOUT_ATTRS = (
    "num_timesteps",
    "_last_obs",
    "_last_original_obs",
    "_last_episode_starts",
    "_episode_num",
    "ep_info_buffer",
    "ep_success_buffer",
    "_current_progress_remaining",
)


@cache
def _checked(distribution: str, use: str) -> None:
    """Warn once per use when the installed version is not the one written for."""
    try:
        installed = version(distribution)
    except PackageNotFoundError:
        installed = None
    wanted = WRITTEN_FOR[distribution]
    if installed is None or not installed.startswith(wanted):
        log.warning(
            "vlmrm_exp.compat.%s uses private API of %s %s, installed: %s; check it still holds",
            use,
            distribution,
            wanted,
            installed,
        )


# ---- stable-baselines3


def sb3_rollout_state(model) -> dict:
    """The algorithm's collection state, ``SB3_ROLLOUT_ATTRS`` by name."""
    _checked("stable-baselines3", "sb3_rollout_state")
    return {name: getattr(model, name) for name in SB3_ROLLOUT_ATTRS}


def set_sb3_rollout_state(model, state: dict) -> None:
    _checked("stable-baselines3", "set_sb3_rollout_state")
    for name, value in state.items():
        setattr(model, name, value)


def sb3_reset_on_next_rollout(model) -> None:
    """Make the next rollout reset the envs (``learn`` resets only when ``_last_obs`` is None)."""
    _checked("stable-baselines3", "sb3_reset_on_next_rollout")
    model._last_obs = None


def sb3_n_updates(model) -> int:
    """Gradient updates done so far (0 for an algorithm that keeps no count)."""
    _checked("stable-baselines3", "sb3_n_updates")
    return int(getattr(model, "_n_updates", 0))


def set_reset_seeds(vec_env, seeds: list, options: list) -> None:
    """What ``VecEnv.seed`` and ``set_options`` store for the next ``reset`` (DummyVecEnv reads them)."""
    _checked("stable-baselines3", "set_reset_seeds")
    vec_env._seeds, vec_env._options = seeds, options


# ---- gymnasium-robotics


def place_fetch_target_site(fetch_env) -> None:
    """Move the red target site to the env's current goal, as its own render does before drawing
    (``MujocoRobotEnv._render_callback``): frames from our renderer then show the target."""
    _checked("gymnasium-robotics", "place_fetch_target_site")
    fetch_env._render_callback()


# ---- torch


def module_view(module):
    """A shallow copy of a torch module with its own submodule table, so that replacing one
    submodule of the copy leaves the original untouched (``nn.Module`` has no public copy)."""
    import copy

    _checked("torch", "module_view")
    view = copy.copy(module)
    view._modules = dict(module._modules)
    return view


# ---- open_clip


def open_clip_weight_file_names(filename: str) -> list[str]:
    """The file names open_clip accepts for a tag's weights, safer formats (safetensors) first."""
    from open_clip.pretrained import _get_safe_alternatives

    _checked("open_clip_torch", "open_clip_weight_file_names")
    return [*_get_safe_alternatives(filename), filename]


# ---- submitit


def submitit_watcher_delay(watcher) -> float:
    """The refresh delay of submitit's SLURM job watcher, to install ours with the same one."""
    _checked("submitit", "submitit_watcher_delay")
    return watcher._delay_s
