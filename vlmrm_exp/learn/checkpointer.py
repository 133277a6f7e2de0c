"""The SB3 callback that writes checkpoints (vlmrm_exp/learn/checkpoint.py has the format).

When it writes one: every ``task.checkpoint.every`` timesteps, at the end of training, on a
pre-emption signal (vlmrm_exp/learn/signals.py), and when the reward model becomes unavailable
(``save()`` from outside ``learn``). It describes a point where the run is consistent:
off-policy, between two env steps (every transition counted is in the buffer, or in its
held-back queue under scoring.fill=interpolate: learn/held_back.py); on-policy, a
rollout's start: a snapshot taken there is kept in memory and written if a signal arrives
mid-rollout (the cut rollout's steps are not counted, the policy never trained on them, and the
envs go back to where that rollout started). One exception: off-policy, a reward model lost
inside a step leaves the sub-envs one step past the last transition; that checkpoint leaves
them out and they restart at fresh episodes, seeded from the run seed and the step count.

What goes in is gathered by vlmrm_exp/learn/run_state.py from the objects that hold it, each
through its own ``state()``; this callback only decides when, and never writes into them.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

from stable_baselines3.common.callbacks import BaseCallback

from vlmrm_exp.learn import run_state
from vlmrm_exp.learn.checkpoint import write
from vlmrm_exp.learn.signals import Preempted, SignalCatcher

log = logging.getLogger("vlmrm_exp")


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
