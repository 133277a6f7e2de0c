"""A SLURM job whose reward model was lost mid-run requeues itself.

The run has just saved its checkpoint; ``scontrol requeue`` puts the job back in the queue, and
the requeued job (submitit's, or a plain ``sbatch`` one) finds the checkpoint in its run dir and
resumes. The count is bounded by ``task.checkpoint.requeues`` over the job's whole life:
SLURM_RESTART_COUNT counts every requeue, pre-emptions and time limits included, so a reward
model that never comes back cannot keep a job cycling through the queue.
"""

from __future__ import annotations

import logging
import os
import subprocess
from collections.abc import Mapping

log = logging.getLogger("vlmrm_exp")


def requeue_after_loss(cfg) -> str:
    """``requeue_slurm_job`` with the run's ``task.checkpoint.requeues`` (0 where the task has none)."""
    from omegaconf import OmegaConf

    return requeue_slurm_job(int(OmegaConf.select(cfg, "task.checkpoint.requeues", default=0)))


def requeue_slurm_job(limit: int, environ: Mapping[str, str] = os.environ) -> str:
    """Requeue this SLURM job if ``limit`` allows; what happened, as the end of the run's last
    line ("" outside SLURM)."""
    job = environ.get("SLURM_JOB_ID")
    if not job:
        return ""
    done = int(environ.get("SLURM_RESTART_COUNT") or 0)
    if done >= limit:
        return f"; SLURM job {job} not requeued: requeued {done} times already (task.checkpoint.requeues={limit})"
    try:
        subprocess.run(["scontrol", "requeue", job], check=True, timeout=60, capture_output=True, text=True)
    except (OSError, subprocess.SubprocessError) as e:
        detail = getattr(e, "stderr", None) or e
        return f"; requeueing SLURM job {job} failed ({str(detail).strip()})"
    log.warning("SLURM job %s requeued (%d of task.checkpoint.requeues=%d)", job, done + 1, limit)
    return f"; SLURM job {job} requeued ({done + 1} of task.checkpoint.requeues={limit}): it resumes from the checkpoint"
