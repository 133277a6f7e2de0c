"""Checks on the composed config that catch mistakes before any env or model is built.

Hydra already rejects unknown group options and unknown keys. This adds wrong types,
incompatible choices and reward-model arguments that the model's constructor does not take,
each as one line naming the key, the value and what is allowed.
"""

from __future__ import annotations

import inspect

from hydra.utils import get_class
from omegaconf import DictConfig, OmegaConf

from vlmrm_exp.errors import ConfigError
from vlmrm_exp.presets import check_presets
from vlmrm_exp.resolvers import CALIBRATION_KEY, read_calibration
from vlmrm_exp.rewards import declared_capabilities
from vlmrm_exp.rewards.members import MEMBERS, compose_members
from vlmrm_exp.rewards.scoring import Scoring

__all__ = ["ConfigError", "validate"]

# key -> (type, lower bound) for values a user commonly overrides on the command line
TYPED_KEYS = {
    "seed": (int, None),
    "total_timesteps": (int, 1),
    "n_envs": (int, 1),
    "eval.n_episodes": (int, 0),
    "eval.n_envs": (int, 1),
    "torch_threads": (int, 1),
}


def _check_types(cfg: DictConfig) -> None:
    for key, (typ, low) in TYPED_KEYS.items():
        value = OmegaConf.select(cfg, key)
        if value is None:
            continue
        if not isinstance(value, typ) or isinstance(value, bool):
            raise ConfigError(f"{key}={value!r}: expected {typ.__name__}")
        if low is not None and value < low:
            raise ConfigError(f"{key}={value}: must be >= {low}")


def _check_choices(cfg: DictConfig) -> None:
    env, algo, camera = cfg.env, cfg.algo, cfg.camera
    if "hack_monitor" in cfg.task:  # Hydra's hint for the old key (+task.hack_monitor...) would add a no-op
        raise ConfigError(
            "task.hack_monitor moved to task.callbacks.hack_monitor "
            "(task.callbacks.hack_monitor=null turns the monitor off)"
        )
    if not env.get("mujoco", False) and (camera.get("views") or camera.mode != "static"):
        raise ConfigError(f"camera={camera.name}: env={env.name} has no MuJoCo camera; allowed: camera=fixed")
    spaces = list(algo.get("action_spaces") or [])
    if spaces and env.action_space not in spaces:
        raise ConfigError(
            f"algo={algo.name} needs {'/'.join(spaces)} actions, env={env.name} has "
            f"{env.action_space} actions; try algo={env.default_algo}"
        )
    if env.get("vec_env", "dummy") not in ("dummy", "subproc"):
        raise ConfigError(f"env.vec_env={env.get('vec_env')!r}: allowed values are dummy, subproc")
    workers = env.get("workers")
    if workers is not None and env.get("vec_env", "dummy") != "subproc":
        raise ConfigError(
            f"env.workers={workers}: needs env.vec_env=subproc (dummy steps every env in this process)"
        )
    if workers is not None and not 1 <= workers <= cfg.n_envs:
        raise ConfigError(f"env.workers={workers}: allowed values are 1 to n_envs={cfg.n_envs}")
    if env.get("mujoco", False):
        from vlmrm_exp.envs.cameras import run_views

        run_views(cfg)  # every view the run scores from (scoring.views too), each name one view


def algo_kwargs(cfg: DictConfig) -> dict:
    """The algo's kwargs with the env's per-algo tuning (``env.algo_kwargs.<algo>``) on top."""
    kwargs = OmegaConf.to_container(cfg.algo.kwargs, resolve=True) or {}
    tuned = OmegaConf.select(cfg, f"env.algo_kwargs.{cfg.algo.name}")
    if tuned:
        kwargs.update(OmegaConf.to_container(tuned, resolve=True))
    return kwargs


def algo_setting(cfg: DictConfig, key: str):
    """What the learner gets for ``key``: its kwargs (the env's tuning included), else the SB3
    class's own default."""
    kwargs = algo_kwargs(cfg)
    if key in kwargs:
        return kwargs[key]
    return inspect.signature(get_class(cfg.algo._target_)).parameters[key].default


def _check_capabilities(cfg: DictConfig) -> None:
    """The rules every key that changes what the reward means derives from the model's declaration."""
    caps = declared_capabilities(cfg)  # the composers' own checks run here
    scoring = Scoring.of(cfg)
    every_k = scoring.every_k
    if every_k > 1 and caps.history:
        raise ConfigError(
            f"scoring.every_k={every_k} with rm={cfg.rm.name}: its reward depends on {caps.depends_on()}, "
            "which every_k does not render; use scoring.every_k=1 (or rm.mode=absolute)"
        )
    if scoring.interpolates and not cfg.algo.get("on_policy", False):
        held, starts = (every_k - 1) * cfg.n_envs, algo_setting(cfg, "learning_starts")
        if starts < held:  # SB3 would sample an empty replay buffer
            raise ConfigError(
                f"scoring.fill=interpolate with scoring.every_k={every_k}: {held} transitions (every_k - 1 "
                f"steps of n_envs={cfg.n_envs}) wait outside the replay buffer, so algo={cfg.algo.name}'s "
                f"learning_starts={starts} would train on an empty one; set "
                f"env.algo_kwargs.{cfg.algo.name}.learning_starts >= {held}"
            )
    if cfg.algo.get("her") and not (caps.equals_env_reward and every_k == 1):
        raise ConfigError(
            f"algo={cfg.algo.name} with rm={cfg.rm.name}: HER relabels goals through the env's "
            "compute_reward, which is the training reward only for the env's own reward scored every "
            "step (rm=ground_truth, scoring.every_k=1, no scoring.gt_mix); else use algo=sac"
        )


def _check_reward_model(cfg: DictConfig) -> None:
    kwargs = OmegaConf.to_container(cfg.rm, resolve=True)
    _check_model_node(kwargs, "rm", f"rm={cfg.rm.name}")
    for i, member in enumerate(kwargs.get(MEMBERS) or []):  # rm=ensemble: each member as a lone rm
        _check_model_node(dict(member), f"rm.{MEMBERS}.{i}", f"rm.{MEMBERS}.{i}={member.get('name')}")
    scoring = Scoring.of(cfg)
    if scoring.standardize and MEMBERS not in kwargs:
        raise ConfigError(
            f"scoring.standardize=true: it standardises the members of rm=ensemble, and rm={cfg.rm.name} "
            "has none; use rm=ensemble rm.members=[...] or scoring.standardize=false"
        )
    views = scoring.views or []
    if scoring.penalty and len(kwargs.get(MEMBERS) or []) < 2 and len(views) < 2:
        raise ConfigError(
            f"scoring.penalty={scoring.penalty}: it penalises the disagreement across scoring.views or "
            "rm.members, and this run has fewer than two of either; set two or more, or scoring.penalty=0"
        )


def _check_model_node(kwargs: dict, key: str, label: str) -> None:
    """A model node names an importable class in ``_target_`` and only arguments its constructor takes."""
    target = kwargs.pop("_target_", None)
    if not target:
        raise ConfigError(f"{label}: the config has no _target_ naming the reward-model class")
    try:
        cls = get_class(target)
    except Exception as e:  # noqa: BLE001 - any import failure is a config problem here
        raise ConfigError(f"{key}._target_={target}: cannot import it ({e})") from None
    params = inspect.signature(cls.__init__).parameters
    if not any(p.kind is p.VAR_KEYWORD for p in params.values()):
        allowed = sorted(p for p in params if p not in ("self", "setup"))
        for arg in kwargs:
            if arg not in params:
                raise ConfigError(
                    f"{key}.{arg}: {cls.__name__} takes no such argument; allowed: {', '.join(allowed)}"
                )


def _check_model_can_serve(cfg: DictConfig) -> None:
    """The model's own check of the run (``RewardModel.check``: a VLM's prompt length, its GPU layout)."""
    nodes = [
        OmegaConf.to_container(n, resolve=True) if n is not None else {}
        for n in (cfg.rm, cfg.get("few_shot"))
    ]
    get_class(cfg.rm._target_).check(nodes[0], nodes[1], OmegaConf.to_container(cfg.env, resolve=True))


def _check_prompt(cfg: DictConfig) -> None:
    """A model that reads rm.prompt (the VLMs) gets a prompt.style its env and mode allow
    (rm=ensemble: each member that reads one)."""
    from vlmrm_exp.rewards.vlm.prompting import prompt_style

    for rm in _model_nodes(cfg):
        prompt = rm.get("prompt")
        if prompt is None:
            continue
        prompt = OmegaConf.to_container(prompt, resolve=True) if OmegaConf.is_config(prompt) else prompt
        prompt_style(prompt, rm.get("mode", "absolute"), cfg.env.name, bool(rm.get("logprobs", False)))


def _model_nodes(cfg: DictConfig) -> list:
    """The rm node, and rm=ensemble's members (composed into it by compose_members)."""
    return [cfg.rm, *(cfg.rm.get(MEMBERS) or [])] if MEMBERS in cfg.rm.keys() else [cfg.rm]


def _check_calibration(cfg: DictConfig) -> None:
    """A calibration file the rm config reads (${calibrated:...}) is checked before anything
    resolves, so a missing one is one line, not an interpolation traceback (rm=ensemble: each
    member's too)."""
    for node in _model_nodes(cfg):
        path = node.get(CALIBRATION_KEY)
        if path is not None:
            read_calibration(path)


def validate(cfg: DictConfig) -> None:
    """Raise ConfigError (one line) on the first mistake found. It first composes rm=ensemble's
    members into the rm node (in place: every check, and the run, read them there)."""
    compose_members(cfg)
    _check_calibration(cfg)
    _check_types(cfg)
    Scoring.of(cfg)  # the scoring node's own checks; old rm.<key>s refused with where they moved
    _check_choices(cfg)
    _check_reward_model(cfg)
    _check_prompt(cfg)
    _check_capabilities(cfg)
    _check_model_can_serve(cfg)
    check_presets(cfg)  # experiment presets' own rules (experiment=study_scale)
