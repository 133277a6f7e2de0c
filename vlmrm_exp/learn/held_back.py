"""``scoring.fill=interpolate`` for off-policy learners: each vector step's transitions wait
``every_k - 1`` steps before they enter the replay buffer. A held step's next score comes at
most that many steps later (every env is scored on every k-th step of its episode and on its
last), so by the time a transition is stored its reward is the line between the two scores
around it, not the held one, and nothing has sampled it before. The queue is part of the
buffer, so a checkpoint (which pickles the buffer) keeps it and a resume continues exactly.
The last ``every_k - 1`` steps of a run are never stored.
"""

from __future__ import annotations

import copy
from collections import deque

import numpy as np
from stable_baselines3.common.buffers import DictReplayBuffer, ReplayBuffer


class HeldBack:
    """A replay buffer's ``add`` behind a queue of ``hold`` vector steps, whose rewards
    ``correct`` changes until they leave it."""

    def __init__(self, *args, hold: int = 1, **kwargs):
        super().__init__(*args, **kwargs)
        if hold < 1:
            raise ValueError(f"hold={hold}: the vector steps a transition waits, >= 1")
        self.hold = hold
        self.queue: deque[list] = deque()  # [vector step, obs, next_obs, action, reward, done, infos]
        self.added = 0  # vector steps given to add: the index of the next (the reward wrapper's too)
        self.corrected = 0  # (step, env) rewards changed by correct

    def correct(self, corrections: list[tuple[int, int, float]]) -> None:
        """Add each (vector step, env, delta) to that queued transition's reward."""
        if not corrections:
            return
        first = self.added - len(self.queue)
        for step, env, delta in corrections:
            if not first <= step < self.added:
                raise RuntimeError(
                    f"interpolation: a correction to vector step {step}, but steps {first}..{self.added - 1} "
                    f"are queued (hold={self.hold})"
                )
            self.queue[step - first][4][env] += delta
            self.corrected += 1

    def add(self, obs, next_obs, action, reward, done, infos) -> None:
        # copies: SB3 may reuse its arrays for the next step while these wait
        entry = [copy.deepcopy(x) for x in (obs, next_obs, action)]
        self.queue.append(
            [self.added, *entry, np.array(reward, dtype=np.float32), np.array(done), list(infos)]
        )
        self.added += 1
        while len(self.queue) > self.hold:
            super().add(*self.queue.popleft()[1:])


class HeldBackReplayBuffer(HeldBack, ReplayBuffer):
    pass


class HeldBackDictReplayBuffer(HeldBack, DictReplayBuffer):
    pass
