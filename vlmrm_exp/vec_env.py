"""Vectorized envs: in this process, or in W worker processes that each step a group of envs.

SB3's ``SubprocVecEnv`` starts one process per env, each with its own MuJoCo model and
renderer; at the study's 128 envs that is 128 processes on a node with 16 cores.
``GroupedSubprocVecEnv`` starts W processes instead, each running a ``DummyVecEnv`` over a
contiguous slice of the envs, so env ``i`` is the same env with the same seed as in a
``DummyVecEnv`` of all n, steps in the same order within its group, and auto-resets the same
way (SB3's DummyVecEnv does it, inside the worker). With W = n it is SubprocVecEnv's layout.
"""

from __future__ import annotations

import multiprocessing as mp
import traceback
from collections.abc import Callable, Sequence

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv
from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper, VecEnvObs
from stable_baselines3.common.vec_env.util import dict_to_obs, obs_space_info

from vlmrm_exp import compat


class FreshInfos(list):
    """DummyVecEnv's info list. SB3 deep-copies it every step; our sub-envs return new info
    dicts each step, so a shallow copy is as safe and skips copying every frame and context, a
    large share of a step's cost for cheap envs."""

    def __deepcopy__(self, memo):
        return list(self)


def dummy_vec_env(env_fns: list[Callable]) -> DummyVecEnv:
    vec = DummyVecEnv(env_fns)
    vec.buf_infos = FreshInfos(vec.buf_infos)
    return vec


def _worker(remote, parent_remote, env_fns: CloudpickleWrapper) -> None:
    """One worker: a DummyVecEnv over its group, answering ``(method, args, kwargs)`` calls."""
    parent_remote.close()
    vec = None
    while True:
        try:
            method, args, kwargs = remote.recv()
        except (EOFError, KeyboardInterrupt):
            break
        try:
            if vec is None:  # the first message builds the group, so build errors travel back too
                vec = dummy_vec_env(env_fns.var)
            if method == "reset":
                compat.set_reset_seeds(vec, *args)  # the parent holds the seeds, as VecEnv.seed sets them
                result = (vec.reset(), vec.reset_infos)
            elif method == "step":
                vec.step_async(*args)
                result = (*vec.step_wait(), vec.reset_infos)
            elif method == "spaces":
                result = (vec.observation_space, vec.action_space)
            else:
                result = getattr(vec, method)(*args, **kwargs)
            remote.send(("ok", result))
        except Exception:  # noqa: BLE001 - the parent raises it, with the worker's traceback
            remote.send(("error", traceback.format_exc()))
        if method == "close":
            remote.close()
            break


class GroupedSubprocVecEnv(VecEnv):
    """``n`` envs in ``workers`` processes; see the module docstring."""

    def __init__(self, env_fns: list[Callable], workers: int, start_method: str | None = None):
        n = len(env_fns)
        if not 1 <= workers <= n:
            raise ValueError(f"workers={workers}: must be between 1 and the number of envs, {n}")
        # Contiguous groups whose sizes differ by at most one: env i lives in one worker for good.
        self.bounds = [round(w * n / workers) for w in range(workers + 1)]
        start_method = start_method or (
            "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
        )
        ctx = mp.get_context(start_method)
        self.remotes, self.processes = [], []
        for w in range(workers):
            remote, work_remote = ctx.Pipe()
            fns = CloudpickleWrapper(env_fns[self.bounds[w] : self.bounds[w + 1]])
            process = ctx.Process(target=_worker, args=(work_remote, remote, fns), daemon=True)
            process.start()
            work_remote.close()
            self.remotes.append(remote)
            self.processes.append(process)
        self.closed = False
        observation_space, action_space = self._call_all("spaces")[0]
        super().__init__(n, observation_space, action_space)
        # SB3's keys of the space's parts: a Dict's keys, a Tuple's positions, or None for one array.
        self._obs_keys = obs_space_info(observation_space)[0]

    @property
    def workers(self) -> int:
        return len(self.remotes)

    def _send(self, worker: int, method: str, *args, **kwargs) -> None:
        self.remotes[worker].send((method, args, kwargs))

    def _receive(self, worker: int):
        status, result = self.remotes[worker].recv()
        if status == "error":
            raise RuntimeError(
                f"env worker {worker} (envs {self.bounds[worker]}-{self.bounds[worker + 1] - 1}) "
                f"failed:\n{result}"
            )
        return result

    def _call_all(self, method: str, per_worker_args: Sequence[tuple] | None = None) -> list:
        for w in range(self.workers):
            self._send(w, method, *(per_worker_args[w] if per_worker_args else ()))
        return [self._receive(w) for w in range(self.workers)]

    def _slices(self, values: Sequence) -> list:
        return [values[a:b] for a, b in zip(self.bounds[:-1], self.bounds[1:])]

    def _concat_obs(self, parts: list) -> VecEnvObs:
        """The workers' observations as one batch, shaped as SB3's DummyVecEnv shapes it."""
        stacked = {k: np.concatenate([p if k is None else p[k] for p in parts]) for k in self._obs_keys}
        return dict_to_obs(self.observation_space, stacked)

    def reset(self):
        results = self._call_all("reset", list(zip(self._slices(self._seeds), self._slices(self._options))))
        self.reset_infos = [info for _, infos in results for info in infos]
        self._reset_seeds()
        self._reset_options()
        return self._concat_obs([obs for obs, _ in results])

    def step_async(self, actions: np.ndarray) -> None:
        for w, part in enumerate(self._slices(actions)):
            self._send(w, "step", part)

    def step_wait(self):
        results = [self._receive(w) for w in range(self.workers)]
        self.reset_infos = [info for *_, infos in results for info in infos]
        return (
            self._concat_obs([r[0] for r in results]),
            np.concatenate([r[1] for r in results]),
            np.concatenate([r[2] for r in results]),
            [info for r in results for info in r[3]],
        )

    def _by_worker(self, indices) -> dict[int, list[tuple[int, int]]]:
        """Each worker's share of ``indices``: (position in ``indices``, index within its group)."""
        plan: dict[int, list[tuple[int, int]]] = {}
        for position, i in enumerate(self._get_indices(indices)):
            i = range(self.num_envs)[i]  # negative indices count from the end, as on SB3's lists
            w = int(np.searchsorted(self.bounds, i, side="right")) - 1
            plan.setdefault(w, []).append((position, i - self.bounds[w]))
        return plan

    def _per_env(self, method: str, indices, *args, **kwargs) -> list:
        """One answer per index, in the order of ``indices``; every worker asked at once."""
        plan = self._by_worker(indices)
        for w, share in plan.items():
            self._send(w, method, *args, indices=[local for _, local in share], **kwargs)
        answers = [None] * sum(len(share) for share in plan.values())
        for w, share in plan.items():
            for (position, _), answer in zip(share, self._receive(w)):
                answers[position] = answer
        return answers

    def get_attr(self, attr_name: str, indices=None) -> list:
        return self._per_env("get_attr", indices, attr_name)

    def set_attr(self, attr_name: str, value, indices=None) -> None:
        plan = self._by_worker(indices)
        for w, share in plan.items():
            self._send(w, "set_attr", attr_name, value, indices=[local for _, local in share])
        for w in plan:
            self._receive(w)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        return self._per_env("env_method", indices, method_name, *method_args, **method_kwargs)

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return self._per_env("env_is_wrapped", indices, wrapper_class)

    def has_attr(self, attr_name: str) -> bool:
        return all(self._call_all("has_attr", [(attr_name,)] * self.workers))

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [image for images in self._call_all("get_images") for image in images]

    def close(self) -> None:
        if self.closed:
            return
        for w in range(self.workers):
            try:
                self._send(w, "close")
                self._receive(w)
            except (BrokenPipeError, EOFError, RuntimeError):
                pass  # a worker that already died has nothing left to close
        for process in self.processes:
            process.join(timeout=30)
        self.closed = True
