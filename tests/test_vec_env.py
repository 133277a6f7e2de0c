"""env.workers: W processes each stepping a group of envs give what one process stepping all gives."""

from __future__ import annotations

import os

import numpy as np
import pytest

from tests.conftest import compose
from vlmrm_exp.errors import ConfigError
from vlmrm_exp.render import make_vec_env
from vlmrm_exp.vec_env import GroupedSubprocVecEnv


def assert_same(got, want, where: str = "") -> None:
    """Equal to the bit, recursively; Monitor's wall times (an episode's ``t``, ``episode_times``) may differ."""
    if isinstance(want, dict):
        assert set(got) == set(want), where
        for key in want:
            if not ((key == "t" and where.endswith("episode")) or key == "episode_times"):
                assert_same(got[key], want[key], f"{where}.{key}")
    elif isinstance(want, (list, tuple)):
        assert len(got) == len(want), where
        for i, (g, w) in enumerate(zip(got, want)):
            assert_same(g, w, f"{where}[{i}]")
    elif isinstance(want, np.ndarray):
        assert got.dtype == want.dtype and np.array_equal(got, want), where
    else:
        assert got == want, where


def step_both(dummy, grouped, actions) -> int:
    """Steps both with the same actions, comparing everything each returns; returns the episodes ended."""
    assert_same(grouped.reset(), dummy.reset(), "reset obs")
    assert_same(grouped.reset_infos, dummy.reset_infos, "reset infos")
    ended = 0
    for t, action in enumerate(actions):
        got, want = grouped.step(action), dummy.step(action)
        for name, g, w in zip(("obs", "rewards", "dones", "infos"), got, want):
            assert_same(g, w, f"step {t} {name}")
        assert_same(grouped.reset_infos, dummy.reset_infos, f"step {t} reset infos")
        ended += int(want[2].sum())
    return ended


@pytest.mark.parametrize(
    "env, n, workers, steps, extra",
    [
        (
            "cartpole",
            5,
            2,
            60,
            [],
        ),  # uneven groups (2 + 3), CartPole ends episodes early: auto-reset mid-group
        pytest.param(  # 50-step truncation, a new random camera per episode
            "fetch_reach", 3, 2, 55, ["camera=random"], marks=pytest.mark.slow
        ),
    ],
)
def test_grouped_workers_step_like_one_process(env, n, workers, steps, extra):
    cfg = compose([f"env={env}", f"n_envs={n}", "rm=clip_tiny", *extra])
    grouped_cfg = compose(
        [f"env={env}", f"n_envs={n}", "rm=clip_tiny", "env.vec_env=subproc", f"env.workers={workers}", *extra]
    )
    dummy, grouped = make_vec_env(cfg, need_frames=True), make_vec_env(grouped_cfg, need_frames=True)
    try:
        assert isinstance(grouped, GroupedSubprocVecEnv) and grouped.workers == workers
        assert grouped.get_attr("rank") == list(range(n))  # each env answers from its worker, in order
        dummy.action_space.seed(0)
        actions = [np.stack([dummy.action_space.sample() for _ in range(n)]) for _ in range(steps)]
        assert step_both(dummy, grouped, actions) >= n  # every env ended at least one episode
        # per-env calls reach the right env in the right order, across groups
        order = [n - 1, 0, 1]
        assert_same(
            grouped.env_method("state", indices=order), dummy.env_method("state", indices=order), "state"
        )
        assert grouped.get_attr("episode_step", indices=order) == dummy.get_attr(
            "episode_step", indices=order
        )
        grouped.set_attr("frame_every", 3, indices=[n - 1])
        assert grouped.get_attr("frame_every") == [1] * (n - 1) + [3]
    finally:
        dummy.close()
        grouped.close()


def test_each_group_runs_in_its_own_process():
    cfg = compose(["env=cartpole", "n_envs=4", "env.vec_env=subproc", "env.workers=2"])
    vec = make_vec_env(cfg, need_frames=False)
    try:
        assert vec.get_attr("rank") == [0, 1, 2, 3]
        worker_pids = [p.pid for p in vec.processes]
        assert len(set(worker_pids)) == 2 and os.getpid() not in worker_pids
        assert all(p.is_alive() for p in vec.processes)
    finally:
        vec.close()
    assert not any(p.is_alive() for p in vec.processes)


def test_a_failing_worker_call_raises_with_its_traceback():
    vec = make_vec_env(
        compose(["env=cartpole", "n_envs=3", "env.vec_env=subproc", "env.workers=2"]), need_frames=False
    )
    try:
        with pytest.raises(RuntimeError, match=r"env worker 1 \(envs 2-2\) failed:(.|\n)*no_such_method"):
            vec.env_method("no_such_method", indices=[2])
        vec.reset()  # the worker survives its error
        assert vec.step(np.zeros(3, dtype=np.int64))[1].shape == (3,)
    finally:
        vec.close()


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["env.workers=2"], "env.workers=2: needs env.vec_env=subproc"),
        (
            ["env.vec_env=subproc", "env.workers=3", "n_envs=2"],
            "env.workers=3: allowed values are 1 to n_envs=2",
        ),
        (["env.vec_env=subproc", "env.workers=0"], "env.workers=0: allowed values are 1 to n_envs=2"),
    ],
)
def test_workers_out_of_range_are_refused_before_anything_is_built(overrides, message):
    from vlmrm_exp.config import validate

    with pytest.raises(ConfigError, match=message):
        validate(compose(["env=cartpole", *overrides]))
