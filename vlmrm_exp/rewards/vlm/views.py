"""Few-shot examples per camera view, with labels that hold for the view they are shown from.

FetchReach's examples are labelled with pixel distances (the study's A.3 prompt: "the negative
distance in pixels between the end effector and the red target sphere"), which depend on the
camera. A few-shot config that says ``labels: pixel_distance`` is therefore rendered from every
static camera the run's reward model sees frames from (``RunViews.static``, envs/cameras.py), and each view's labels
are recomputed there: each example state is placed once, rendered from every view, and its label
is minus the pixel distance between the gripper (where it actually landed) and the target
projected into that view, exactly what ``rm=depth_blind`` answers. Relative pairs get the sign of
the change in that distance, 0 within ``label_tie`` pixels. The labels stored in the config are
the ones of its own ``camera`` (the front view); they are used when the run has no cameras
(non-MuJoCo envs, a hand-built ``RewardSetup``).

Each query then takes the example set of its own camera (context ``camera``, matched by name),
so the prompt holds one prefix per view and a server's prefix cache keeps one per view.
``camera=random`` draws a new view per episode, which no example set was rendered from: its
queries take the set of the NEAREST static view (smallest angle between the viewing
directions) among the views its camera config lists (``conf/camera/random.yaml``: front and
side), so its labels hold for that view, not exactly for the drawn one.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from vlmrm_exp.envs.cameras import Camera
from vlmrm_exp.errors import ConfigError

if TYPE_CHECKING:
    from vlmrm_exp.rewards.vlm.modes import Mode

LABEL_KINDS = ("pixel_distance",)


def nearest(cameras: list[Camera], camera: dict | None) -> Camera:
    """The camera of ``cameras`` named like ``camera``, else the one looking most nearly the same way."""
    if camera is None:
        return cameras[0]
    for cam in cameras:
        if cam.name == camera.get("name"):
            return cam
    forward = Camera.from_dict("query", camera).forward
    return max(cameras, key=lambda c: float(c.forward @ forward))


def pixel_distance_label(context: dict, camera: Camera, image_size) -> float:
    """Minus the pixel distance between the gripper and the target in ``camera``'s image:
    rm=depth_blind's answer for this state seen from this camera."""
    from vlmrm_exp.rewards.base import RewardBatch
    from vlmrm_exp.rewards.depth_blind import DepthBlindReward

    ctx = {**context, "camera": camera.to_dict(), "image_size": tuple(image_size)}
    return float(DepthBlindReward().score(RewardBatch(None, [ctx], np.zeros(1)))[0])


def render_per_view(
    render_states, shots: list[dict], mode: Mode, cameras: list[Camera], tie: float = 0.0
) -> dict[str, list[tuple[list[np.ndarray], float]]]:
    """view name -> [(frames, label), ...] in the shots' order (``mode.view_examples``: absolute
    shots give one frame and minus its pixel distance; relative pairs give (before, after) and the
    sign of the change in reward, 0 within ``tie`` pixels). Each state is placed once and
    rendered from every view."""
    env_of = getattr(render_states, "env", None)
    if env_of is None:
        raise ConfigError(
            "few_shot.labels=pixel_distance needs the run's StateRenderer (RewardSetup.render_states)"
        )
    env = env_of(0)

    def observe(state: dict):
        env.set_state(state)
        ctx = env.context()
        return (
            [env.render_frame(cam) for cam in cameras],
            [pixel_distance_label(ctx, cam, env.render_size) for cam in cameras],
        )

    out: dict[str, list] = {cam.name: [] for cam in cameras}
    for shot in shots:
        for cam, example in zip(cameras, mode.view_examples(shot, observe, tie)):
            out[cam.name].append(example)
    return out
