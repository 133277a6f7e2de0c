"""The multi-view ensemble (``rm.views``), a mitigation beyond the study that composes with any
reward model and leaves it untouched.

The same state is scored from k cameras and the k scores are combined (``rm.combine``: mean
or min). The sub-envs put the views' cameras in each context (``ctx["views"]``) and, for pixel
models, the frames of those views in ``RewardBatch.extras["view_frames"]``; the ensemble
scores all k*N views in one call. Each view is a stream of its own (``ctx["stream"]`` =
(env, view)), so a model with per-episode history (relative mode) compares each view's frame
with that view's earlier frame. The disagreement between views (std over views) is logged as
uncertainty (``rm/view_std``).  ``python -m vlmrm_exp camera=front rm.views=[front,side]``
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from vlmrm_exp.envs.cameras import Camera
from vlmrm_exp.errors import ConfigError
from vlmrm_exp.rewards.base import Capabilities, RewardBatch, RewardModel, RewardSetup, stream_of

CAMERA_CONF_DIR = Path(__file__).resolve().parents[2] / "conf" / "camera"
COMBINE = {"mean": np.mean, "min": np.min}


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
            raise ConfigError(f"camera view {name!r}: no conf/camera/{name}.yaml; allowed: {known}")
        # The camera files look at ${env.default_camera.lookat}: resolve them against this env.
        node = OmegaConf.create({"env": {"default_camera": default}, "camera": OmegaConf.load(path)})
        cam = OmegaConf.to_container(node, resolve=True)["camera"]
        if cam.get("mode") == "random":
            raise ConfigError(f"camera view {name!r} draws a new view per episode; name static cameras "
                                "(front, side, split, fixed) or give explicit views")
        views = cam.get("views") or {name: default}
        cameras += [Camera.from_dict(n, v) for n, v in views.items()]
    if not cameras:
        raise ConfigError("rm.views is empty: name at least one camera, e.g. rm.views=[front,side]")
    return cameras


def ensemble_views(cfg) -> list[Camera] | None:
    """The cameras each sub-env scores its state from when ``rm.views`` is set, else None."""
    spec = cfg.rm.get("views")
    if not spec or not cfg.env.get("mujoco", False):  # validate() refuses views off MuJoCo envs
        return None
    return resolve_views(spec, cfg.env.default_camera)


class MultiViewEnsemble(RewardModel):
    """Scores each state from every camera in its context's ``views`` and combines the scores."""

    def __init__(self, model: RewardModel, combine: str = "mean"):
        super().__init__()
        _check_combine(combine)
        self.caps = model.caps.but(context=True)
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
        contexts = [{**{key: v for key, v in c.items() if key != "views"}, "camera": c["views"][j],
                     "stream": (stream_of(c), j)} for j in range(k) for c in batch.contexts]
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

    def state(self) -> dict:
        return {"std": (self._std_sum, self._std_n), "inner": self.model.state()}

    def load_state(self, state: dict) -> None:
        self._std_sum, self._std_n = state["std"]
        if state["inner"] is not None:
            self.model.load_state(state["inner"])

    def close(self) -> None:
        self.model.close()


def _check_combine(combine) -> None:
    if combine not in COMBINE:
        raise ConfigError(f"rm.combine={combine!r}: allowed values are {', '.join(COMBINE)}")


def check(caps: Capabilities, views, rm_cfg, adapter) -> Capabilities:
    """COMPOSERS check for ``rm.views``: any model composes (history is kept per view)."""
    if not adapter.mujoco:
        raise ConfigError(f"rm.views: env={adapter.name} has one fixed view; multi-view needs a MuJoCo env")
    _check_combine(rm_cfg.get("combine") or "mean")
    return caps.but(context=True)


def wrap(model: RewardModel, views, rm_cfg, setup: RewardSetup) -> RewardModel:
    """COMPOSERS hook for ``rm.views`` (the cameras themselves reach the model via the contexts)."""
    return MultiViewEnsemble(model, combine=rm_cfg.get("combine") or "mean")


