"""Hydra callbacks (``hydra.callbacks`` in conf/hydra/default.yaml) for sweeps on clusters and
multi-GPU machines. Launchers themselves are the submitit plugin's (conf/hydra/launcher/).

- ``OutputDirCheck``: an unwritable ``hydra.run.dir`` / ``hydra.sweep.dir`` is one line and
  exit 2, before Hydra tries to create it and fails with a traceback.
- ``SlurmSiteCheck``: ``hydra/launcher=slurm`` with a site field the cluster needs left unset
  (``slurm.required`` in conf/local/default.yaml, default partition and account) is one line
  and exit 2, before any job is submitted.
- ``GpuSplit``: under the submitit local launcher every job is given the same
  ``hydra.launcher.gpus_per_node`` GPUs; this gives job ``n`` its own ``per_job`` of them,
  round robin, through ``CUDA_VISIBLE_DEVICES`` set in the job's process before anything
  imports torch (a VLM job's vLLM server then runs data parallel over exactly those). On SLURM
  every job is its own allocation and SLURM sets ``CUDA_VISIBLE_DEVICES`` itself.

Requeue: the submitit plugin's ``checkpoint()`` resubmits the same call, so a requeued job
composes the same sweep dir (Hydra copies the resolved ``${now:}`` into every job) and job
subdir, finds the checkpoint there and resumes (vlmrm_exp/learn/checkpoint.py).
"""

from __future__ import annotations

import logging
import os
import sys
from pathlib import Path

from hydra.experimental.callback import Callback

log = logging.getLogger("vlmrm_exp")

SLURM_TARGET_SUFFIX = "SlurmLauncher"
LOCAL_EXECUTOR = "local"  # submitit's SUBMITIT_EXECUTOR in a local job


def check_writable(directory: str) -> str | None:
    """None when ``directory`` can be created and written to, else why not."""
    path = Path(directory)
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".write_test"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        return e.strerror or type(e).__name__
    return None


class OutputDirCheck(Callback):
    def _check(self, directory: str, key: str) -> None:
        problem = check_writable(directory)
        if problem:
            print(
                f"output dir error: {key}={directory} is not writable ({problem}); pass a writable {key}=...",
                file=sys.stderr,
            )
            sys.exit(2)

    def on_run_start(self, config, **kwargs) -> None:
        self._check(str(config.hydra.run.dir), "hydra.run.dir")

    def on_multirun_start(self, config, **kwargs) -> None:
        self._check(str(config.hydra.sweep.dir), "hydra.sweep.dir")


def missing_site_fields(launcher_cfg, required) -> list[str]:
    return [name for name in required if launcher_cfg.get(name) in (None, "", "???")]


class SlurmSiteCheck(Callback):
    """``required``: the fields checked when the site config (``slurm.required``) names none."""

    def __init__(self, required=("partition", "account")):
        self.required = list(required or [])

    def on_multirun_start(self, config, **kwargs) -> None:
        from omegaconf import OmegaConf

        launcher = config.hydra.launcher
        if not str(launcher.get("_target_", "")).endswith(SLURM_TARGET_SUFFIX):
            return
        required = OmegaConf.select(config, "slurm.required", default=self.required)
        missing = missing_site_fields(launcher, list(required or []))
        if missing:
            print(
                f"launcher error: hydra/launcher=slurm needs {', '.join(missing)} on this site; set slurm."
                f"{missing[0]}: ... in conf/local/default.yaml (see conf/local_example.yaml) or pass "
                f"hydra.launcher.{missing[0]}=...; nothing was submitted",
                file=sys.stderr,
            )
            sys.exit(2)


def gpus_for_job(job_num: int, pool: list[str], per_job: int) -> list[str]:
    """Job ``job_num``'s share of ``pool``: ``per_job`` consecutive GPUs, round robin."""
    if not pool or per_job <= 0 or per_job >= len(pool):
        return list(pool)
    slots = len(pool) // per_job
    start = (job_num % slots) * per_job
    return pool[start : start + per_job]


class GpuSplit(Callback):
    def __init__(self, per_job: int | None = 1):
        self.per_job = per_job

    def on_job_start(self, config, **kwargs) -> None:
        visible = os.environ.get("CUDA_VISIBLE_DEVICES", "")
        pool = [g for g in visible.split(",") if g.strip()]
        if (
            not self.per_job
            or os.environ.get("SUBMITIT_EXECUTOR") != LOCAL_EXECUTOR
            or len(pool) <= self.per_job
        ):
            return
        if "torch" in sys.modules and sys.modules["torch"].cuda.is_initialized():
            log.warning("GpuSplit: CUDA is already initialised; CUDA_VISIBLE_DEVICES left at %s", visible)
            return
        mine = gpus_for_job(int(config.hydra.job.num), pool, self.per_job)
        os.environ["CUDA_VISIBLE_DEVICES"] = ",".join(mine)
        log.info("job %s uses GPU(s) %s of %s", config.hydra.job.num, ",".join(mine), visible)
