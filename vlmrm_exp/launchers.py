"""Hydra callbacks (``hydra.callbacks`` in conf/hydra/default.yaml) for sweeps on clusters and
multi-GPU machines. Launchers themselves are the submitit plugin's (conf/hydra/launcher/).

- ``OutputDirCheck``: an unwritable ``hydra.run.dir`` / ``hydra.sweep.dir`` is one line and
  exit 2, before Hydra tries to create it and fails with a traceback.
- ``SlurmSiteCheck``: ``hydra/launcher=slurm`` with a site field the cluster needs left unset
  (``slurm.required``, default partition and account; ``slurm.partition=...`` on the command
  line or in conf/local/default.yaml) is one line and exit 2, before any job is submitted.
- ``SlurmJobStates``: job states from ``squeue`` where the cluster keeps no accounting. submitit
  reads them from ``sacct`` only; without accounting every poll warns, and a job that ends
  without a result (``scancel``, a node failure) stays "UNKNOWN", so the sweep waits forever.
- ``GpuSplit``: under the submitit local launcher every job is given the same
  ``hydra.launcher.gpus_per_node`` GPUs; this gives job ``n`` its own ``per_job`` of them,
  round robin, through ``CUDA_VISIBLE_DEVICES`` set in the job's process before anything
  imports torch (a VLM job's vLLM server then runs data parallel over exactly those). On SLURM
  every job is its own allocation and SLURM sets ``CUDA_VISIBLE_DEVICES`` itself.

- ``SubmititLogOnce``: in a submitit job, submitit's logger writes through its own handlers and
  also propagates to the root handler Hydra installs: every line of it twice in the job's log.

Requeue: the submitit plugin's ``checkpoint()`` resubmits the same call, so a requeued job
composes the same sweep dir (Hydra copies the resolved ``${now:}`` into every job) and job
subdir, finds the checkpoint there and resumes (vlmrm_exp/learn/checkpoint.py).
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import time
from pathlib import Path

from hydra.experimental.callback import Callback

from vlmrm_exp import compat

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
            choice = OmegaConf.select(config, "hydra.runtime.choices", default={}).get(
                "hydra/launcher", "slurm"
            )
            if choice == "slurm":  # ours reads the slurm: site block
                how = (
                    f"pass slurm.{missing[0]}=... (or set it in conf/local/default.yaml, see "
                    "conf/local_example.yaml)"
                )
            else:  # the plugin's own config (submitit_slurm) takes its settings directly
                how = f"pass hydra.launcher.{missing[0]}=..."
            print(
                f"launcher error: hydra/launcher={choice} needs {', '.join(missing)} on this site; {how}; "
                "nothing was submitted",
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


# States in which a job may still write its result: submitit's own list plus the requeue,
# suspend and staging states squeue reports.
UNFINISHED_STATES = frozenset(
    "READY PENDING RUNNING UNKNOWN REQUEUED COMPLETING PREEMPTED REQUEUE_HOLD REQUEUE_FED RESIZING "
    "SUSPENDED CONFIGURING STOPPED SIGNALING STAGE_OUT RESV_DEL_HOLD".split()
)
PURGED = "PURGED"  # no longer known to the controller (finished more than MinJobAge ago)


def squeue_states(job_ids: list[str], registered: set[str]) -> str:
    """``sacct --parsable2``-style text (JobID|State|NodeList) for ``job_ids`` from squeue; a
    registered job squeue no longer knows is reported as PURGED."""
    out = subprocess.run(
        ["squeue", "--noheader", "--states=all", "--format=%i|%T|%N", "--jobs=" + ",".join(job_ids)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    if out.returncode != 0 and "Invalid job id" not in out.stderr:
        raise subprocess.CalledProcessError(out.returncode, out.args, out.stdout, out.stderr)
    lines = [line for line in out.stdout.splitlines() if line.strip()]
    known = {line.split("|", 1)[0].split("_", 1)[0] for line in lines}
    lines += [f"{j}|{PURGED}|" for j in sorted(registered) if j.split("_", 1)[0] not in known]
    return "\n".join(["JobID|State|NodeList", *lines])


def queue_watcher_class():
    from submitit.core import logger as submitit_logger
    from submitit.slurm.slurm import SlurmInfoWatcher

    class QueueWatcher(SlurmInfoWatcher):
        """sacct while the cluster answers it; squeue once sacct says there is no accounting."""

        no_accounting = False

        def is_done(self, job_id: str, mode: str = "standard") -> bool:
            return self.get_state(job_id, mode=mode).split()[0].upper() not in UNFINISHED_STATES

        def update(self) -> None:
            command = self._make_command()
            if command is None:
                return
            self._num_calls += 1
            ids = [command[i + 1] for i, arg in enumerate(command[:-1]) if arg == "-j"]
            text = None
            if not self.no_accounting:
                out = subprocess.run(command, capture_output=True, text=True, check=False)
                if out.returncode == 0:
                    text = out.stdout
                elif "accounting storage is disabled" in out.stderr.lower():
                    QueueWatcher.no_accounting = True
                    log.info(
                        "SLURM keeps no job accounting (sacct: %s): job states come from squeue",
                        out.stderr.strip().splitlines()[0],
                    )
            if text is None:
                try:
                    text = squeue_states(ids, {j for j in self._registered - self._finished})
                except (subprocess.SubprocessError, OSError) as e:
                    submitit_logger.get_logger().warning("job states unavailable (%s); retrying", e)
            if text is not None:
                self._info_dict.update(self.read_info(text))
            self._last_status_check = time.time()
            for job_id in self._registered - self._finished:
                if self.is_done(job_id, mode="cache"):
                    self._finished.add(job_id)

    return QueueWatcher


class SlurmJobStates(Callback):
    """Installs ``QueueWatcher`` as submitit's SLURM job watcher in the process that submits."""

    def on_multirun_start(self, config, **kwargs) -> None:
        if not str(config.hydra.launcher.get("_target_", "")).endswith(SLURM_TARGET_SUFFIX):
            return
        from submitit.slurm.slurm import SlurmJob

        watcher = SlurmJob.watcher
        if type(watcher).__name__ != "QueueWatcher":
            SlurmJob.watcher = queue_watcher_class()(delay_s=compat.submitit_watcher_delay(watcher))


class SubmititLogOnce(Callback):
    def on_job_start(self, config, **kwargs) -> None:
        if os.environ.get("SUBMITIT_EXECUTOR"):
            logging.getLogger("submitit").propagate = False  # its own handlers already print it
