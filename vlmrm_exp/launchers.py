"""Hydra submitit launchers with the two things a sweep on a cluster needs beyond the plugin's:

- ``SlurmLauncher`` refuses to submit (one line, exit 2) when a site field the cluster needs
  (``required_site_fields``, default partition and account) is unset, before any job is queued.
- ``LocalLauncher`` spreads the jobs of a multirun over the machine's GPUs: job ``n`` gets
  ``gpus_per_job`` GPUs of the pool, round robin, through ``CUDA_VISIBLE_DEVICES`` set in the
  job's own process before anything imports torch (a VLM job's vLLM server then runs data
  parallel over exactly those). The pool is the submitting shell's ``CUDA_VISIBLE_DEVICES``,
  else every GPU ``nvidia-smi`` lists. On SLURM every job is its own allocation and SLURM
  sets ``CUDA_VISIBLE_DEVICES`` itself.

Requeue: the plugin's ``checkpoint()`` resubmits the same call, so a requeued job composes the
same sweep dir (Hydra copies the resolved ``${now:}`` into every job) and job subdir, finds
the checkpoint there and resumes (vlmrm_exp/learn/checkpoint.py).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from typing import Any

from hydra.experimental.callback import Callback
from hydra_plugins.hydra_submitit_launcher import submitit_launcher as plugin

DEFAULT_REQUIRED = ("partition", "account")


def missing_site_fields(params: dict, required) -> list[str]:
    return [name for name in required if params.get(name) in (None, "", "???")]


def gpu_pool() -> list[str]:
    """The GPUs jobs may share: CUDA_VISIBLE_DEVICES when set, else nvidia-smi's list, else none."""
    visible = os.environ.get("CUDA_VISIBLE_DEVICES")
    if visible is not None:
        return [g for g in visible.split(",") if g.strip()]
    if shutil.which("nvidia-smi"):
        try:
            out = subprocess.run(["nvidia-smi", "--query-gpu=index", "--format=csv,noheader"],
                                 capture_output=True, text=True, timeout=20, check=False)
            if out.returncode == 0:
                return [line.strip() for line in out.stdout.splitlines() if line.strip()]
        except (OSError, subprocess.TimeoutExpired):
            pass
    return []


def gpus_for_job(job_num: int, pool: list[str], per_job: int) -> list[str]:
    """Job ``job_num``'s share of ``pool``: ``per_job`` consecutive GPUs, round robin."""
    if not pool or per_job <= 0:
        return []
    if per_job >= len(pool):
        return list(pool)
    slots = len(pool) // per_job
    start = (job_num % slots) * per_job
    return pool[start:start + per_job]


class SlurmLauncher(plugin.SlurmLauncher):
    def __init__(self, required_site_fields=DEFAULT_REQUIRED, **params: Any) -> None:
        super().__init__(**params)
        self.required_site_fields = tuple(required_site_fields or ())

    def launch(self, job_overrides, initial_job_idx):
        missing = missing_site_fields(self.params, self.required_site_fields)
        if missing:
            print(f"launcher error: hydra/launcher=slurm needs {', '.join(missing)} for this site; set "
                  f"slurm.{missing[0]}=... in conf/local/default.yaml (see conf/local_example.yaml) or on "
                  f"the command line (hydra.launcher.{missing[0]}=...); nothing was submitted", file=sys.stderr)
            sys.exit(2)
        return super().launch(job_overrides, initial_job_idx)


class LocalLauncher(plugin.LocalLauncher):
    def __init__(self, gpus_per_job: int | None = None, **params: Any) -> None:
        super().__init__(**params)
        self.gpus_per_job = gpus_per_job
        self.pool: list[str] = []

    def launch(self, job_overrides, initial_job_idx):
        # Read on the submitting side: submitit overwrites CUDA_VISIBLE_DEVICES in each job.
        self.pool = gpu_pool() if self.gpus_per_job else []
        return super().launch(job_overrides, initial_job_idx)

    def __call__(self, sweep_overrides, job_dir_key, job_num, job_id, singleton_state):
        if self.gpus_per_job:
            os.environ["CUDA_VISIBLE_DEVICES"] = ",".join(gpus_for_job(job_num, self.pool, self.gpus_per_job))
        return super().__call__(sweep_overrides, job_dir_key, job_num, job_id, singleton_state)


def check_writable(directory: str) -> str | None:
    """None when ``directory`` can be created and written to, else why not."""
    from pathlib import Path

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
    """Hydra callback: an output dir that cannot be written is one line and exit 2, before Hydra
    (or a launcher) tries to create it and fails with a traceback."""

    def _check(self, directory: str, key: str) -> None:
        problem = check_writable(directory)
        if problem:
            print(f"output dir error: {key}={directory} is not writable ({problem}); pass a writable "
                  f"{key}=...", file=sys.stderr)
            sys.exit(2)

    def on_run_start(self, config, **kwargs) -> None:
        self._check(str(config.hydra.run.dir), "hydra.run.dir")

    def on_multirun_start(self, config, **kwargs) -> None:
        self._check(str(config.hydra.sweep.dir), "hydra.sweep.dir")
