"""Checkpoints and exact resume: one atomic ``checkpoint.zip`` in the run dir.

What a checkpoint holds: the SB3 model (policy, optimisers, step and update counters, and its
collection state: last observations, episode starts, episode-info buffers), the replay buffer
(off-policy), and a ``run_state.Snapshot`` of the rest: VecNormalize, the RNG states, every
sub-env mid-episode (simulator, goal, RNG, wrapper counters), the reward wrapper's and the
reward model's ``state()``, and every callback's ``state()`` (see vlmrm_exp/learn/run_state.py).

When it is written: every ``task.checkpoint.every`` timesteps, at the end of training, on
SIGTERM / SIGUSR1 / submitit's preemption signal (SIGUSR2 unless ``SUBMITIT_PREEMPT_SIGNAL``
says otherwise), and when the reward model becomes unavailable. It describes a point where
the run is consistent: off-policy, between two env steps (every transition counted is in the
buffer); on-policy, a rollout's start: a snapshot taken there is kept in memory and written if
a signal arrives mid-rollout (the cut rollout's steps are not counted, the policy never trained
on them, and the envs go back to where that rollout started).

Resume: running again with the same run dir loads it; ``learn`` continues with the remaining
steps from exactly that point, episodes in flight included, so the resumed run ends bitwise
equal to an uninterrupted one (``torch_threads: 1``). One exception: off-policy, a reward model
lost inside a step leaves the sub-envs one step past the last transition; that checkpoint leaves
them out and they restart at fresh episodes, seeded from the run seed and the step count.
The file is written to a temp file, verified, then ``os.replace``d over the old one, so a crash
mid-write never leaves a broken checkpoint.

A file that cannot be read raises ``CheckpointError``; the exit codes are in vlmrm_exp/errors.py.
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
import os
import pickle
import signal
import threading
import time
import zipfile
from pathlib import Path
from typing import Self

from stable_baselines3.common.callbacks import BaseCallback

from vlmrm_exp.learn import run_state

log = logging.getLogger("vlmrm_exp")

CHECKPOINT_NAME = "checkpoint.zip"
FORMAT_VERSION = 2  # 2: sub-envs, SB3 collection state and callbacks saved mid-episode
# The config keys a checkpoint must agree with to be resumed (anything else may change): the
# run's identity and every key that changes what the reward means, so that one metrics.json
# never mixes two rewards.
COMPATIBILITY_KEYS = (
    "env.id",
    "algo.name",
    "rm.name",
    "camera.name",
    "n_envs",
    "seed",
    "env.normalize_obs",
    "env.success",
    "rm.model",
    "rm.mode",
    "rm.offset",
    "rm.fallback",
    "rm.alpha",
    "rm.goal",
    "rm.baseline",
    "rm.every_k",
    "rm.fill",
    "rm.views",
    "rm.combine",
    "rm.gt_mix",
    "rm.gt_scale",
    "rm.precompute",
    "rm.scale",
)


class CheckpointError(Exception):
    """A checkpoint file that cannot be read (corrupt, or of another format version); the run
    turns it into its exit status (errors.EXIT_CORRUPT_CHECKPOINT)."""


class Preempted(Exception):
    """Raised inside ``learn`` after the checkpoint for a received signal was written."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def preemption_signals() -> list[int]:
    """SIGTERM, SIGUSR1 and submitit's preemption signal (SIGUSR2 by default)."""
    sigs = [signal.SIGTERM, signal.SIGUSR1]
    name = "SIG" + os.environ.get("SUBMITIT_PREEMPT_SIGNAL", "USR2")
    extra = getattr(signal, name, None)
    if extra is not None and extra not in sigs:
        sigs.append(extra)
    return sigs


class SignalCatcher:
    """Turns preemption signals into a flag checked between steps; restores the old handlers on exit.

    The previous handler (submitit's requeue handler, say) is kept so it can be called once the
    checkpoint is on disk: ``forward()``.
    """

    def __init__(self):
        self.received: int | None = None
        self._previous: dict[int, object] = {}

    def __enter__(self) -> Self:
        if threading.current_thread() is not threading.main_thread():
            return self  # only the main thread may set handlers; the run then stops only by being killed
        for sig in preemption_signals():
            self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum, frame) -> None:
        if self.received is None:
            self.received = signum
            log.warning("received %s: checkpointing at the next consistent step", signal.Signals(signum).name)

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def forward(self) -> None:
        """Call the handler that was installed before ours (submitit requeues and exits there)."""
        handler = self._previous.get(self.received)
        if callable(handler):
            handler(self.received, None)


def _select(cfg, key: str):
    """The key's value as plain data (lists and dicts too, as meta.json stores them)."""
    from omegaconf import OmegaConf

    value = OmegaConf.select(cfg, key)
    return OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value


class Checkpoint:
    """A verified checkpoint file read into memory (meta) and opened for the rest."""

    def __init__(self, path: Path):
        self.path = path
        try:
            with zipfile.ZipFile(path) as zf:
                bad = zf.testzip()
                if bad is not None:
                    raise zipfile.BadZipFile(f"bad CRC in {bad}")
                self.meta = json.loads(zf.read("meta.json"))
                self.members = set(zf.namelist())
        except (zipfile.BadZipFile, KeyError, ValueError, OSError, EOFError) as e:
            raise CheckpointError(
                f"checkpoint {path} is corrupt ({type(e).__name__}: {e}); move it away to "
                "start this run dir over, or use another hydra.run.dir"
            ) from None
        if self.meta.get("version") != FORMAT_VERSION:
            raise CheckpointError(
                f"checkpoint {path} has format version {self.meta.get('version')}, "
                f"this code reads version {FORMAT_VERSION}"
            )

    @property
    def num_timesteps(self) -> int:
        return int(self.meta["num_timesteps"])

    def complete(self, total_timesteps: int) -> bool:
        """Written after training reached ``total_timesteps``: nothing is left to train."""
        return bool(self.meta["final"]) and self.num_timesteps >= total_timesteps

    def check_compatible(self, cfg) -> None:
        from vlmrm_exp.errors import ConfigError

        for key in COMPATIBILITY_KEYS:
            saved, now = self.meta["config"].get(key), _select(cfg, key)
            if saved != now:
                raise ConfigError(
                    f"{key}={now}: the run dir's checkpoint ({self.path}) was trained with "
                    f"{key}={saved}; resume with the same value or use another hydra.run.dir"
                )

    def read(self, name: str) -> bytes:
        try:
            with zipfile.ZipFile(self.path) as zf:
                return zf.read(name)
        except (zipfile.BadZipFile, KeyError, OSError) as e:
            raise CheckpointError(f"checkpoint {self.path}: cannot read {name} ({e})") from None

    def load_vecnormalize(self, venv):
        """The saved VecNormalize (statistics) wrapped around ``venv``."""
        norm = pickle.loads(self.read("vecnormalize.pkl"))
        norm.set_venv(venv)
        return norm

    def load_model(self, algo_cls, env, device: str):
        """The SB3 model with its collection state (force_reset=False: the envs are not reset, their
        episodes go on) and its replay buffer, the unfinished episodes' transitions included."""
        model = algo_cls.load(io.BytesIO(self.read("model.zip")), env=env, device=device, force_reset=False)
        if "replay_buffer.pkl" in self.members:
            model.load_replay_buffer(io.BytesIO(self.read("replay_buffer.pkl")), truncate_last_traj=False)
        return model

    def restore(self, model, reward_env, callbacks: dict) -> None:
        """Restore what SB3's own files do not hold. Call after ``load_model`` (its setup reseeds)."""
        run_state.restore(model, reward_env, callbacks, pickle.loads(self.read("state.pkl")))


def find(run_dir: Path) -> Checkpoint | None:
    """The run dir's checkpoint, verified; None when there is none. Corrupt -> CheckpointError."""
    path = Path(run_dir) / CHECKPOINT_NAME
    return Checkpoint(path) if path.exists() else None


def write(
    path: Path,
    model,
    snapshot: run_state.Snapshot,
    cfg,
    final: bool = False,
    train_time_s: float = 0.0,
) -> None:
    """Write ``snapshot`` and the model (networks now, collection state the snapshot's) atomically:
    temp file, verify, fsync, ``os.replace``."""
    meta = {
        "version": FORMAT_VERSION,
        "num_timesteps": snapshot.num_timesteps,
        "final": final,
        "target_timesteps": int(cfg.total_timesteps),
        "n_updates": int(getattr(model, "_n_updates", 0)),
        "envs_saved": snapshot.envs_saved,
        "written": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "train_time_s": float(train_time_s),
        "config": {k: _select(cfg, k) for k in COMPATIBILITY_KEYS},
        "replay_buffer_transitions": None,
    }
    model_bytes = io.BytesIO()
    with run_state.model_at(model, snapshot):
        model.save(model_bytes)
    tmp = path.with_name(path.name + ".tmp")
    try:
        _write_zip(tmp, model_bytes.getvalue(), model, snapshot, meta)
        Checkpoint(tmp)  # verify before it may replace a good one
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, path)
    with contextlib.suppress(OSError):  # make the rename itself durable
        dir_fd = os.open(path.parent, os.O_RDONLY)
        os.fsync(dir_fd)
        os.close(dir_fd)


def _write_zip(tmp: Path, model_zip: bytes, model, snapshot: run_state.Snapshot, meta: dict) -> None:
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

    with open(tmp, "wb") as f:
        with zipfile.ZipFile(f, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
            zf.writestr("model.zip", model_zip)
            if isinstance(model, OffPolicyAlgorithm) and model.replay_buffer is not None:
                buf = model.replay_buffer
                meta["replay_buffer_transitions"] = int(buf.size() * buf.n_envs)
                with zf.open("replay_buffer.pkl", "w", force_zip64=True) as member:
                    pickle.dump(buf, member, protocol=pickle.HIGHEST_PROTOCOL)
            if snapshot.vecnormalize is not None:
                zf.writestr("vecnormalize.pkl", snapshot.vecnormalize)
            zf.writestr("state.pkl", pickle.dumps(snapshot.state, protocol=pickle.HIGHEST_PROTOCOL))
            zf.writestr("meta.json", json.dumps(meta, indent=2))
        f.flush()
        os.fsync(f.fileno())


class Checkpointer(BaseCallback):
    """Periodic checkpoints, and the checkpoint-then-stop on a preemption signal.

    Add it last to the callback list, so the others' rollout-start bookkeeping is done before a
    snapshot. ``save()`` may also be called from outside ``learn`` (reward model lost).
    """

    def __init__(
        self,
        path: Path,
        cfg,
        vec_normalize,
        reward_env,
        callbacks: dict,
        every: int,
        signals: SignalCatcher | None = None,
        train_time_before: float = 0.0,
    ):
        super().__init__()
        self.train_time_before, self.started = train_time_before, time.time()
        self.path, self.cfg, self.vec_normalize, self.reward_env = Path(path), cfg, vec_normalize, reward_env
        self.callbacks, self.every, self.signals = callbacks, int(every or 0), signals
        self._next = None
        self._rollout_snapshot: run_state.Snapshot | None = None  # on-policy: this rollout's start
        self.saved_at: int | None = None

    def _on_training_start(self) -> None:
        steps = self.model.num_timesteps
        self._next = (steps // self.every + 1) * self.every if self.every > 0 else None

    @property
    def _off_policy(self) -> bool:
        from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

        return isinstance(self.model, OffPolicyAlgorithm)

    def snapshot(self, envs: bool = True) -> run_state.Snapshot:
        return run_state.take(self.model, self.vec_normalize, self.reward_env, self.callbacks, envs)

    def _consistent_snapshot(self, final: bool, inside_step: bool) -> run_state.Snapshot:
        """The latest consistent point (see the module docstring)."""
        if final:
            return self.snapshot()
        if not self._off_policy:
            return self._rollout_snapshot or self.snapshot()
        # Off-policy, a step cut by an exception: the envs stepped, the model recorded nothing.
        return self.snapshot(envs=not inside_step)

    def save(self, final: bool = False, inside_step: bool = False) -> int:
        """Checkpoint now; ``final`` after ``learn`` returned (everything collected is trained on);
        ``inside_step`` when an exception cut an env step (the reward model lost)."""
        t0 = time.time()
        snapshot = self._consistent_snapshot(final, inside_step)
        write(self.path, self.model, snapshot, self.cfg, final, self.train_time())
        self.saved_at = snapshot.num_timesteps
        log.info("checkpoint at step %d written to %s (%.1f s)", self.saved_at, self.path, time.time() - t0)
        return self.saved_at

    def train_time(self) -> float:
        """Seconds spent training, over every segment of a resumed run."""
        return self.train_time_before + time.time() - self.started

    def _stop_requested(self) -> bool:
        return self.signals is not None and self.signals.received is not None

    def _on_rollout_start(self) -> None:
        if not self._off_policy:  # what a stop inside this rollout will write
            self._rollout_snapshot = self.snapshot()
        if self._stop_requested():
            self.save()
            raise Preempted(self.signals.received)
        if self._next is not None and self.model.num_timesteps >= self._next:
            self.save()
            self._next = (self.model.num_timesteps // self.every + 1) * self.every

    def _on_step(self) -> bool:
        # On-policy rollouts can be long (VLM rewards): stop inside one, back to its start.
        if self._stop_requested() and not self._off_policy:
            self.save()
            raise Preempted(self.signals.received)
        return True


def stop_message(signum: int, steps: int, target: int, run_dir: Path) -> str:
    return (
        f"interrupted by {signal.Signals(signum).name} at step {steps}/{target}: checkpoint saved; "
        f"resume with: python -m vlmrm_exp <same overrides> hydra.run.dir={run_dir}"
    )
