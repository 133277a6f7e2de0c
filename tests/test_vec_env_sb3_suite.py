"""GroupedSubprocVecEnv keeps SB3's VecEnv contract (issue 20, item 7).

That contract is stable-baselines3's own ``tests/test_vec_envs.py``, parametrized over its
``VEC_ENV_CLASSES = [DummyVecEnv, SubprocVecEnv]``. We do not copy it into the project: this module
takes it, unmodified, from the sdist of the installed SB3 version on PyPI (``pip download`` once,
cached under ``$VLMRM_CACHE_DIR`` or ``~/.cache/vlmrm_exp``), imports it, and collects each of its
tests that takes the VecEnv class again with our class in SB3's place. SB3's tests as shipped, over
its own classes, run in the slow tier as the oracle: they pass here too, so a failure of ours is
ours and not this environment's. Without cache or network the suite's tests skip with the reason;
``VLMRM_REQUIRE_SB3_SUITE=1`` (for CI) makes that a failure.

Some of SB3's cases never reach our class: ``test_vec_seeding`` builds SubprocVecEnv itself for
every class but DummyVecEnv, ``test_vec_env_is_wrapped`` and ``test_subproc_start_method`` name
SubprocVecEnv, and ``test_render`` needs a display. The tests below the loader check those
contracts for our class in our own words, with indices, spaces and reset details SB3's suite does
not try, against DummyVecEnv as the reference (and SubprocVecEnv beside ours in the slow tier).
"""

from __future__ import annotations

import contextlib
import functools
import importlib
import importlib.util
import multiprocessing as mp
import os
import subprocess
import sys
import tarfile
import tempfile
import types
from pathlib import Path

import numpy as np
import pytest
import stable_baselines3
from gymnasium import spaces
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecFrameStack

from tests.test_vec_env import assert_same
from tests.vec_env_probe import make_probe
from vlmrm_exp.vec_env import GroupedSubprocVecEnv

SB3_VERSION = stable_baselines3.__version__
SUITE_IN_SDIST = "tests/test_vec_envs.py"
SUITE_MODULE = "sb3_test_vec_envs"  # its name here: unique, importable in workers
PIP_DOWNLOAD = "pip download --quiet --retries 2 --no-deps --no-binary :all:"  # the sdist: only it has tests


def _cache_dir() -> Path:
    root = os.environ.get("VLMRM_CACHE_DIR") or Path.home() / ".cache" / "vlmrm_exp"
    return Path(root) / f"stable-baselines3-{SB3_VERSION}"


# Every SubprocVecEnv and worker here starts from the forkserver, and each would import torch
# (through SB3) afresh: seconds apiece on a loaded 2-core machine. Preloaded once, a start takes
# ~0.2 s. pytest imports every test module before it runs any test, so this is set before the
# session's first forkserver starts; it changes only when the imports happen. With a preload list
# the forkserver also takes this process's sys.path (CPython's ForkServer.ensure_running), which
# lets workers import SB3's suite by name, as they must to unpickle its envs.
sys.path.insert(0, str(_cache_dir()))
mp.set_forkserver_preload(
    ["stable_baselines3.common.vec_env", "vlmrm_exp.vec_env", "tests.vec_env_probe", SUITE_MODULE]
)


def grouped(workers: int):
    """Our class as SB3's suite builds its classes, ``cls(env_fns)``, with ``workers`` processes.
    A named function, so the test ids read ``[grouped_2_workers]``."""

    def make(env_fns, **kwargs):
        return GroupedSubprocVecEnv(env_fns, workers=workers, **kwargs)

    make.__name__ = make.__qualname__ = f"grouped_{workers}_worker{'s' * (workers > 1)}"
    return make


# Over SB3's 3 envs. 2 workers: uneven groups (1 + 2), so per-env calls and stacking cross a
# group boundary. Slow tier also: 1 worker, all envs in one process; 3, SubprocVecEnv's layout.
OURS = [
    pytest.param(grouped(2)),
    pytest.param(grouped(1), marks=pytest.mark.slow),
    pytest.param(grouped(3), marks=pytest.mark.slow),
]


# --- SB3's suite ---------------------------------------------------------------------------------


def sb3_suite_path() -> Path:
    """SB3's test file for the installed version: from the cache, else from its sdist on PyPI."""
    path = _cache_dir() / f"{SUITE_MODULE}.py"
    if path.exists():
        return path
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run(
            [sys.executable, "-m", *PIP_DOWNLOAD.split(), f"stable-baselines3=={SB3_VERSION}", "--dest", tmp],
            check=True,
            capture_output=True,
            text=True,
            timeout=300,
        )
        (sdist,) = Path(tmp).glob("stable_baselines3-*.tar.gz")
        with tarfile.open(sdist) as tar:
            text = tar.extractfile(f"{sdist.name.removesuffix('.tar.gz')}/{SUITE_IN_SDIST}").read()
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(f".{os.getpid()}.part")
    partial.write_bytes(text)
    partial.replace(path)  # atomic: a parallel run never reads half a file
    return path


def for_ours(test):
    """A copy of SB3's ``test`` whose ``vec_env_class`` runs over OURS instead of SB3's classes,
    with every other parameter as SB3 gives it (a parametrize list is fixed when its decorator
    runs, so the copy gets new marks rather than SB3's list a new entry)."""
    copy = types.FunctionType(test.__code__, test.__globals__, test.__name__, test.__defaults__)
    copy.pytestmark = []
    for mark in test.pytestmark:
        names = [n.strip() for n in mark.args[0].split(",")] if mark.name == "parametrize" else []
        if "vec_env_class" in names:
            at, rows = names.index("vec_env_class"), list(mark.args[1])
            rows = [row if len(names) > 1 else (row,) for row in rows]
            first = rows[0][at]  # SB3's rows for one of its classes, that class swapped for each of ours
            rows = [
                pytest.param(*row[:at], ours.values[0], *row[at + 1 :], marks=ours.marks)
                for ours in OURS
                for row in rows
                if row[at] is first
            ]
            mark = pytest.mark.parametrize(mark.args[0], rows).mark
        copy.pytestmark.append(mark)
    return copy


def _takes_vec_env_class(test) -> bool:
    marks = getattr(test, "pytestmark", [])
    return any(m.name == "parametrize" and "vec_env_class" in m.args[0].split(",") for m in marks)


def _skipped(why: str):
    def test():
        pytest.skip(why)

    return test


# SB3 cases that cannot apply to our class as written; the tests of ours further down cover them.
NOT_FOR_OURS = {
    "test_vec_seeding": "for any class but DummyVecEnv it builds SubprocVecEnv itself, once per start "
    "method, so it never reaches ours; test_seeding_under_every_start_method checks ours",
}
if not os.environ.get("DISPLAY") or importlib.util.find_spec("cv2") is None:
    NOT_FOR_OURS["test_render"] = (
        "needs an X server and OpenCV (cv2.imshow of an rgb_array env in human mode); "
        "test_render_rgb_array_tiles_like_dummy and test_render_human_renders_every_env check ours"
    )


def _collect_sb3_suite() -> None:
    try:
        sb3_suite_path()
    except (OSError, subprocess.SubprocessError, ValueError, KeyError) as e:
        pip_said = (getattr(e, "stderr", None) or "").strip().splitlines()[-1:]  # pip's last word
        message = (
            f"SB3's VecEnv suite is not cached in {_cache_dir()} and pip could not fetch the "
            f"stable-baselines3=={SB3_VERSION} sdist: {pip_said[0] if pip_said else e}"
        )

        def test_sb3_vec_env_suite_available():
            if os.environ.get("VLMRM_REQUIRE_SB3_SUITE"):
                pytest.fail(message)
            pytest.skip(message)

        globals()[test_sb3_vec_env_suite_available.__name__] = test_sb3_vec_env_suite_available
        return
    pytest.register_assert_rewrite(SUITE_MODULE)  # SB3's asserts fail with their values shown
    suite = importlib.import_module(SUITE_MODULE)
    tests = {name: test for name, test in vars(suite).items() if name.startswith("test_") and callable(test)}
    ours = [name for name, test in tests.items() if _takes_vec_env_class(test)]
    assert ours, f"{suite.__file__}: no test takes vec_env_class any more; SB3 changed its suite"
    # pytest collects the test functions it finds in this module's namespace, imported ones too.
    for name in ours:  # fast tier: every case that takes the VecEnv class, for our class
        globals()[name] = _skipped(NOT_FOR_OURS[name]) if name in NOT_FOR_OURS else for_ours(tests[name])
    for name, test in tests.items():  # slow tier: SB3's suite as shipped, the oracle
        globals()[f"test_sb3_own_{name.removeprefix('test_')}"] = pytest.mark.slow(test)


_collect_sb3_suite()


# --- Our own tests of the cases SB3's suite does not reach ---------------------------------------

N = 4
# Over 4 envs, 3 workers make groups [0], [1, 2], [3]: a group of two between groups of one.
CLASSES = [grouped(3), pytest.param(SubprocVecEnv, marks=pytest.mark.slow)]
CLASS_IDS = ["grouped_3_workers", "SubprocVecEnv"]


def probes(monitor_odd: bool = False, **kwargs) -> list:
    """Env fns of N probes; with ``monitor_odd``, the odd ranks in a Monitor."""
    return [functools.partial(make_probe, rank, monitor_odd and rank % 2 == 1, **kwargs) for rank in range(N)]


@contextlib.contextmanager
def against_dummy(cls, **kwargs):
    """``cls`` and a DummyVecEnv, the reference, over the same probe envs."""
    got, want = cls(probes(**kwargs)), DummyVecEnv(probes(**kwargs))
    try:
        yield got, want
    finally:
        got.close()
        want.close()


def kind(obs) -> type:
    return dict if isinstance(obs, dict) else tuple if isinstance(obs, tuple) else np.ndarray


# None, one index, negative ones, unsorted ones out of group order, repeats, empty, range, array
INDICES = [None, 0, -1, [3, 0], [1, 3, 2], [-1, -4, 2], [1, 1], [], range(1, 3), np.array([2, 1])]


@pytest.mark.parametrize("cls", CLASSES, ids=CLASS_IDS)
def test_per_env_calls_take_every_sb3_index(cls):
    with against_dummy(cls, monitor_odd=True) as (got, want):
        monitored = [False, True] * (N // 2)
        assert got.env_is_wrapped(Monitor) == want.env_is_wrapped(Monitor) == monitored
        assert VecFrameStack(got, 2).env_is_wrapped(Monitor) == monitored  # through a VecEnvWrapper
        for k, indices in enumerate(INDICES):
            where = f"indices={indices!r}"
            assert got.get_attr("rank", indices) == want.get_attr("rank", indices), where
            assert got.env_method("whoami", k, indices=indices, scale=3) == want.env_method(
                "whoami", k, indices=indices, scale=3
            ), where
            assert got.env_is_wrapped(Monitor, indices) == want.env_is_wrapped(Monitor, indices), where
            for vec in (got, want):
                vec.set_attr("t", k, indices)
            assert got.get_attr("t") == want.get_attr("t"), where
        for bad in (N, -N - 1, [0, N]):  # out of range: IndexError, as from DummyVecEnv's list
            for call in (
                lambda vec, bad=bad: vec.get_attr("rank", bad),
                lambda vec, bad=bad: vec.set_attr("t", 0, bad),
                lambda vec, bad=bad: vec.env_method("whoami", 0, indices=bad),
                lambda vec, bad=bad: vec.env_is_wrapped(Monitor, bad),
            ):
                for vec in (want, got):
                    with pytest.raises(IndexError):
                        call(vec)
        assert got.get_attr("rank") == list(range(N))  # nothing half-done by the refused calls


# Every observation space SB3's VecEnvs batch: each Box dtype and rank, Discrete with a start,
# multi-dimensional MultiDiscrete and MultiBinary, and (unnested) Dict and Tuple of all of them.
LEAVES = {
    "box_float32": spaces.Box(-1.0, 1.0, (3,), np.float32),
    "box_float64_2d": spaces.Box(-1.0, 1.0, (2, 2), np.float64),
    "box_int64": spaces.Box(-5, 5, (4,), np.int64),
    "box_uint8_image": spaces.Box(0, 255, (8, 6, 3), np.uint8),
    "box_bool": spaces.Box(0, 1, (2,), np.bool_),
    "discrete_start": spaces.Discrete(5, start=-2),
    "multidiscrete_2d": spaces.MultiDiscrete([[2, 3], [4, 5]]),
    "multibinary_2d": spaces.MultiBinary([2, 3]),
}
SPACES = {**LEAVES, "dict": spaces.Dict(LEAVES), "tuple": spaces.Tuple(tuple(LEAVES.values()))}


@pytest.mark.parametrize("space", SPACES)
@pytest.mark.parametrize("cls", CLASSES, ids=CLASS_IDS)
def test_every_space_batches_like_dummy(cls, space):
    """Observations, terminal observations in infos, rewards, dones and reset infos, bit for bit,
    over 7 steps in which every env ends an episode (after 2 to 5 steps) and starts the next."""
    with against_dummy(cls, space=SPACES[space]) as (got, want):
        assert got.observation_space == want.observation_space
        for vec in (got, want):
            vec.seed(11)
        got_obs, want_obs = got.reset(), want.reset()
        assert kind(got_obs) is kind(want_obs)
        assert_same(got_obs, want_obs, "reset obs")
        assert_same(got.reset_infos, want.reset_infos, "reset infos")
        ended = set()
        for t in range(7):
            actions = np.array([t % 2, 1, 0, 1])
            got_step, want_step = got.step(actions), want.step(actions)
            assert kind(got_step[0]) is kind(want_step[0])
            for name, g, w in zip(("obs", "rewards", "dones", "infos"), got_step, want_step):
                if name == "rewards" and cls is SubprocVecEnv:
                    g = g.astype(w.dtype)  # SB3's two differ: SubprocVecEnv's rewards are float64
                assert_same(g, w, f"step {t} {name}")
            assert_same(got.reset_infos, want.reset_infos, f"step {t} reset infos")
            ended |= {i for i, info in enumerate(want_step[3]) if "terminal_observation" in info}
        assert ended == set(range(N))  # the test saw every env's terminal observation


@pytest.mark.parametrize("cls", CLASSES, ids=CLASS_IDS)
def test_reset_seeds_options_and_infos_like_dummy(cls):
    with against_dummy(cls) as (got, want):
        options = [{"k": rank} for rank in range(N)]
        for vec in (got, want):
            vec.seed(5)
            vec.set_options(options)
        assert_same(got.reset(), want.reset(), "seeded reset")
        assert_same(got.reset_infos, want.reset_infos, "seeded reset infos")
        assert got.reset_infos[2] == {"rank": 2, "seed": 7, "options": {"k": 2}}  # env i gets seed + i
        # seeds and options are for one reset: the next has neither, as in DummyVecEnv
        assert_same(got.reset(), want.reset(), "next reset")
        assert_same(got.reset_infos, want.reset_infos, "next reset infos")
        assert got.reset_infos[3] == {"rank": 3, "seed": None, "options": None}  # {} is not passed


START_METHODS = [
    pytest.param(method, marks=[pytest.mark.slow] if method == "spawn" else [])  # spawn: torch per worker
    for method in ("forkserver", "fork", "spawn")
    if method in mp.get_all_start_methods()
]


@pytest.mark.parametrize("start_method", START_METHODS)
def test_seeding_under_every_start_method(start_method):
    """SB3's test_vec_seeding for our class: seeded, every env starts as in DummyVecEnv and a
    reseed repeats it; unseeded, every env differs from the others, under each start method."""
    with against_dummy(functools.partial(GroupedSubprocVecEnv, workers=3, start_method=start_method)) as (
        got,
        want,
    ):
        for vec in (got, want):
            vec.seed(3)
        first = got.reset()
        assert_same(first, want.reset(), "seeded reset")
        actions = np.ones(N, dtype=np.int64)
        assert_same(got.step(actions), want.step(actions), "step after seeded reset")
        got.seed(3)
        assert_same(got.reset(), first, "reseeded reset")
        got.seed()  # no seed: a random one per call, seed + i for env i
        obs = got.reset()
        _, rewards, _, _ = got.step(actions)
        assert len({o.tobytes() for o in obs}) == N and len(set(rewards.tolist())) == N


def test_unknown_start_method_is_refused_like_subproc():
    for cls in (SubprocVecEnv, functools.partial(GroupedSubprocVecEnv, workers=2)):
        with pytest.raises(ValueError, match="cannot find context for 'illegal_method'"):
            cls(probes(), start_method="illegal_method")


@pytest.mark.parametrize("cls", CLASSES, ids=CLASS_IDS)
def test_render_rgb_array_tiles_like_dummy(cls):
    with against_dummy(cls) as (got, want):
        for vec in (got, want):
            vec.reset()
        assert got.render_mode == want.render_mode == "rgb_array"
        assert_same(got.get_images(), want.get_images(), "images")
        for mode in (None, "rgb_array"):
            assert_same(got.render(mode), want.render(mode), f"render({mode})")
        with pytest.warns(UserWarning):
            assert got.render("something_else") is None


@pytest.mark.parametrize("cls", CLASSES, ids=CLASS_IDS)
def test_render_human_renders_every_env(cls):
    with against_dummy(cls, render_mode="human") as (got, want):
        for vec in (got, want):
            vec.reset()
            assert vec.render() is None
        assert got.get_attr("renders") == want.get_attr("renders") == [1] * N
        with pytest.warns(UserWarning):
            assert got.render("rgb_array") is None
