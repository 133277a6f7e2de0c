"""8. FetchReach frames rendered at the reward model's resolution (224x224, the pipeline's reused
``mujoco.Renderer``) vs 480x480: the same renderer path at 480, and gymnasium's own
``env.render()`` at its default 480x480 (what rendering the env and resizing would start from).
Then 4 envs stepping and rendering at 224 in one process (DummyVecEnv) vs one process each
(``env.vec_env=subproc``): how much parallel rendering gives on this machine's cores.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from benchmarks.common import Row, Size, compose, random_actions, ratio, roll, side_by_side

TITLE = "FetchReach rendering: model resolution vs 480x480"


def _renders(env, actions, render) -> None:
    for a in actions:
        if any(env.step(a)[2:4]):  # terminated or truncated (FetchReach: 50-step episodes)
            env.reset()
        render()


def measure(size: Size, work_dir: Path) -> list[Row]:
    import gymnasium as gym

    from vlmrm_exp.render import make_env

    envs = {}
    for px in (224, 480):
        cfg = compose(["env=fetch_reach", f"env.render_size=[{px},{px}]"])
        env = make_env(cfg, need_frames=False)  # frames only from the explicit render_frame below
        env.reset(seed=0)
        envs[px] = env
    own = gym.make("FetchReach-v4", render_mode="rgb_array")  # the env's own renderer, 480x480
    own.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = [rng.uniform(-1, 1, 4) for _ in range(size.render_frames)]
    times = side_by_side(
        {
            "224": lambda: _renders(envs[224], actions, envs[224].render_frame),
            "480": lambda: _renders(envs[480], actions, envs[480].render_frame),
            "gym480": lambda: _renders(own, actions, own.render),
        },
        size.repeats,
    )
    shape = envs[224].render_frame().shape
    for env in (*envs.values(), own):
        env.close()
    fps = {k: size.render_frames / float(np.median(v)) for k, v in times.items()}
    details = {
        "step_render_fps_224": fps["224"],
        "step_render_fps_480": fps["480"],
        "step_render_fps_gym_480": fps["gym480"],
        "frame_shape": "x".join(map(str, shape)),
    }
    return [
        Row(
            "FetchReach step+render, pipeline renderer",
            "480 / 224 time",
            ratio(times, "480", "224"),
            None,
            details=details,
        ),
        Row(
            "FetchReach step+render, gym env.render() 480 vs pipeline 224",
            "gym480 / 224 time",
            ratio(times, "gym480", "224"),
            None,
        ),
        _subproc_row(size),
    ]


def _subproc_row(size: Size) -> Row:
    from vlmrm_exp.render import make_vec_env

    n_envs = 4
    envs = {
        kind: make_vec_env(
            compose(["env=fetch_reach", f"n_envs={n_envs}", f"env.vec_env={kind}"]), need_frames=True
        )
        for kind in ("dummy", "subproc")
    }
    for vec in envs.values():
        vec.reset()
    actions = random_actions(envs["dummy"], max(2, size.render_frames // 2))
    times = side_by_side({kind: (lambda v=vec: roll(v, actions)) for kind, vec in envs.items()}, size.repeats)
    for vec in envs.values():
        vec.close()
    steps_s = {kind: len(actions) / float(np.median(v)) for kind, v in times.items()}
    return Row(
        f"FetchReach {n_envs} envs step+render 224, DummyVecEnv vs SubprocVecEnv",
        "dummy / subproc time",
        ratio(times, "dummy", "subproc"),
        None,
        details={
            "dummy_steps_s": steps_s["dummy"],
            "subproc_steps_s": steps_s["subproc"],
            "cpus": os.cpu_count(),
        },
    )
