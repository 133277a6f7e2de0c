"""Mitigations beyond the study, as wrappers that compose with any reward model.

Both are switched on by rm keys (``conf/rm_common/default.yaml``, hooked in through
``COMPOSERS``) and leave the wrapped model untouched:

- ``rm.views`` (multi-view ensemble): the same state is scored from k cameras and the k
  scores are combined (``rm.combine``: mean or min). The sub-envs put the views' cameras in
  each context (``ctx["views"]``) and, for pixel models, the frames of those views in
  ``RewardBatch.extras["view_frames"]``; the ensemble scores all k*N views in one call. The
  disagreement between views (std over views) is logged as uncertainty (``rm/view_std``).
  ``python -m vlmrm_exp camera=front rm.views=[front,side]``
- ``rm.gt_mix`` (ground-truth verification): a weighted combination of the model's reward
  and a sparse ground-truth check of the state (FetchReach: gripper within 0.05 of the target):
  ``r = (1 - w) * r_model + w * gt_scale * (s - 1)``, s = 1 if the check passes, else 0. So
  w = 0 is the model alone, w = 1 the env's sparse reward (-gt_scale until reached, 0 there);
  ``rm.gt_scale`` puts the check in the model's units (depth_blind: pixels, e.g. 50).
  ``python -m vlmrm_exp rm.gt_mix=0.5 rm.gt_scale=50``
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from vlmrm_exp.envs.cameras import Camera
from vlmrm_exp.rewards.base import RewardBatch, RewardModel, RewardSetup

CAMERA_CONF_DIR = Path(__file__).resolve().parents[2] / "conf" / "camera"
COMBINE = {"mean": np.mean, "min": np.min}


def _config_error(msg: str):
    from vlmrm_exp.config import ConfigError  # late: vlmrm_exp.config imports vlmrm_exp.rewards

    return ConfigError(msg)


def resolve_views(spec, default_camera) -> list[Camera]:
    """Cameras named by ``spec``: a list of camera config names (each contributes the views of
    ``conf/camera/<name>.yaml``; one without views, like ``fixed``, the env's default camera),
    or a dict ``name -> {azimuth, elevation, distance, lookat?}`` (lookat defaults to the env's)."""
    default = OmegaConf.to_container(OmegaConf.create(default_camera), resolve=True)
    spec = OmegaConf.to_container(spec, resolve=True) if OmegaConf.is_config(spec) else spec
    if isinstance(spec, str):
        spec = [spec]
    if isinstance(spec, dict):
        return [Camera.from_dict(str(n), {"lookat": default["lookat"], **v}) for n, v in spec.items()]
    cameras = []
    for name in spec:
        path = CAMERA_CONF_DIR / f"{name}.yaml"
        if not path.is_file():
            known = ", ".join(sorted(p.stem for p in CAMERA_CONF_DIR.glob("*.yaml")))
            raise _config_error(f"camera view {name!r}: no conf/camera/{name}.yaml; allowed: {known}")
        # The camera files look at ${env.default_camera.lookat}: resolve them against this env.
        node = OmegaConf.create({"env": {"default_camera": default}, "camera": OmegaConf.load(path)})
        cam = OmegaConf.to_container(node, resolve=True)["camera"]
        if cam.get("mode") == "random":
            raise _config_error(f"camera view {name!r} draws a new view per episode; name static cameras "
                                "(front, side, split, fixed) or give explicit views")
        views = cam.get("views") or {name: default}
        cameras += [Camera.from_dict(n, v) for n, v in views.items()]
    if not cameras:
        raise _config_error("rm.views is empty: name at least one camera, e.g. rm.views=[front,side]")
    return cameras


def ensemble_views(cfg) -> list[Camera] | None:
    """The cameras each sub-env scores its state from when ``rm.views`` is set, else None."""
    spec = cfg.rm.get("views")
    if not spec:
        return None
    if not cfg.env.get("mujoco", False):
        raise _config_error(f"rm.views: env={cfg.env.name} has one fixed view; multi-view needs a MuJoCo env")
    return resolve_views(spec, cfg.env.default_camera)


class MultiViewEnsemble(RewardModel):
    """Scores each state from every camera in its context's ``views`` and combines the scores."""

    def __init__(self, model: RewardModel, combine: str = "mean"):
        super().__init__()
        if combine not in COMBINE:
            raise _config_error(f"rm.combine={combine!r}: allowed values are {', '.join(COMBINE)}")
        self.model, self.combine = model, combine
        self.needs_frames = model.needs_frames
        self._std_sum, self._std_n = 0.0, 0

    def score(self, batch: RewardBatch) -> np.ndarray:
        n = len(batch)
        if any("views" not in c for c in batch.contexts):
            raise RuntimeError("rm.views is set but the env put no views in its contexts "
                               "(build envs with vlmrm_exp.envs.make_env)")
        k = len(batch.contexts[0]["views"])
        # View-major order: all envs from view 0, then from view 1, ... (one call for k*N views).
        contexts = [{**{key: v for key, v in c.items() if key != "views"}, "camera": c["views"][j]}
                    for j in range(k) for c in batch.contexts]
        frames = None
        if self.model.needs_frames:
            view_frames = batch.extras.get("view_frames")  # (N, k, H, W, 3)
            if view_frames is None:
                raise RuntimeError("rm.views with a pixel model needs the views' frames in batch.extras")
            frames = np.concatenate([view_frames[:, j] for j in range(k)])
        scores = np.asarray(self.model.score(RewardBatch(frames, contexts, np.tile(batch.env_rewards, k))),
                            dtype=np.float32).reshape(k, n)
        spread = scores.std(axis=0)
        self._std_sum += float(spread.sum())
        self._std_n += n
        self.stats.update(self.model.stats)
        self.stats["view_std"] = float(spread.mean())  # this batch
        self.stats["view_std_mean"] = self._std_sum / self._std_n  # whole run
        return COMBINE[self.combine](scores, axis=0).astype(np.float32)

    def close(self) -> None:
        self.model.close()


def _fetch_reach_reached(ctx: dict) -> bool:
    from vlmrm_exp.analysis.hacking import SUCCESS_THRESHOLD

    return bool(np.linalg.norm(np.subtract(ctx["gripper"], ctx["target"])) < SUCCESS_THRESHOLD)


# env name -> the per-state ground-truth check the verification mix uses
SUCCESS_CHECKS = {"fetch_reach": _fetch_reach_reached}


class GroundTruthMix(RewardModel):
    """``(1 - weight) * model + weight * gt_scale * (check - 1)``, the check read from state."""

    def __init__(self, model: RewardModel, weight: float, env_name: str, gt_scale: float = 1.0):
        super().__init__()
        if not 0.0 < weight <= 1.0:
            raise _config_error(f"rm.gt_mix={weight}: must lie in (0, 1] (0 = off)")
        if env_name not in SUCCESS_CHECKS:
            raise _config_error(f"rm.gt_mix: no per-state success check for env={env_name}; "
                                f"allowed envs: {', '.join(SUCCESS_CHECKS)}")
        if gt_scale <= 0:
            raise _config_error(f"rm.gt_scale={gt_scale}: must be > 0")
        self.model, self.weight, self.gt_scale = model, float(weight), float(gt_scale)
        self.check = SUCCESS_CHECKS[env_name]
        self.needs_frames = model.needs_frames
        self._passed, self._seen = 0, 0

    def score(self, batch: RewardBatch) -> np.ndarray:
        model_reward = np.asarray(self.model.score(batch), dtype=np.float64)
        passed = np.array([self.check(c) for c in batch.contexts], dtype=np.float64)
        self._passed += int(passed.sum())
        self._seen += len(passed)
        self.stats.update(self.model.stats)
        self.stats["gt_check_rate"] = self._passed / self._seen
        return ((1 - self.weight) * model_reward + self.weight * self.gt_scale * (passed - 1.0)).astype(np.float32)

    def close(self) -> None:
        self.model.close()


def multi_view(model: RewardModel, views, rm_cfg, setup: RewardSetup) -> RewardModel:
    """COMPOSERS entry for ``rm.views`` (the cameras themselves reach the model via the contexts)."""
    return MultiViewEnsemble(model, combine=rm_cfg.get("combine") or "mean")


def ground_truth_mix(model: RewardModel, weight, rm_cfg, setup: RewardSetup) -> RewardModel:
    """COMPOSERS entry for ``rm.gt_mix``."""
    return GroundTruthMix(model, float(weight), setup.env_name, float(rm_cfg.get("gt_scale", 1.0)))
