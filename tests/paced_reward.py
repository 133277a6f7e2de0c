"""A test-only reward model: the ground truth, slowed down while a file exists, and lost
(RewardModelUnavailable, as a vLLM server that stays away) once when another file appears.

SLURM delivers time-limit signals on its own 30-second clock, so a job must still be training
when one arrives; the tests pace it with this until the signal has been handled, then delete
the file and the rest of the run goes at full speed. The sleep never touches an RNG or a
reward, so a paced run ends bitwise equal to an unpaced one. ``lost_file``: the step that finds
it deletes it and raises, so the run checkpoints and stops as after a lost server.
"""

from __future__ import annotations

import os
import time

from vlmrm_exp.rewards.base import RewardModelUnavailable
from vlmrm_exp.rewards.ground_truth import GroundTruthReward


class PacedGroundTruth(GroundTruthReward):
    def __init__(
        self, setup=None, name: str = "", pace_file: str = "", step_s: float = 0.05, lost_file: str = ""
    ):
        super().__init__(setup, name)
        self.pace_file, self.step_s, self.lost_file = pace_file, float(step_s), lost_file

    def score(self, batch):
        if self.lost_file and os.path.exists(self.lost_file):
            os.unlink(self.lost_file)
            raise RewardModelUnavailable(f"test: {self.lost_file} appeared, the server is gone")
        if self.pace_file and os.path.exists(self.pace_file):
            time.sleep(self.step_s)
        return super().score(batch)
