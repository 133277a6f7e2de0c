"""12. A soak: CartPole trained on the tiny random Qwen2-VL served by the CPU vLLM server, 64 envs,
for ``size.soak_s`` seconds (20 minutes at full size), as a user runs it (``python -m vlmrm_exp``
with ``rm.vllm.server.autostart=true``, in a process of its own, stopped by SIGTERM at the end).

Every ``INTERVAL_S`` the resident memory (VmRSS) and open file descriptors of the run's process
and of the server's whole process group (API server and engine) are read from /proc. After a
warm-up (the first quarter: the server's start, the first rollouts, allocator pools filling),
growth = the mean of the last tenth of the samples over the mean of the first tenth after the
warm-up, minus 1 [<= 0.05 each]: a leak of requests, connections, images or answers would grow
with the steps. The run's log and the server's log stay in the work dir, which is removed.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from benchmarks.common import REPO_ROOT, Row, Size, Skip

TITLE = "Soak: 64 envs on the CPU vLLM server, memory and file descriptors flat"
VLLM = REPO_ROOT / ".venv-vllm" / "bin" / "vllm"
INTERVAL_S = 10.0  # at most: at least 20 samples in a short soak
N_ENVS = 64
GOAL = "<= 0.05"


def _group(pids: list[int]) -> list[int]:
    """Every live process in the process groups of ``pids``."""
    groups, found = {os.getpgid(p) for p in pids if _alive(p)}, []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            try:
                if os.getpgid(int(proc.name)) in groups:
                    found.append(int(proc.name))
            except ProcessLookupError:
                pass
    return found


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
        return True
    except ProcessLookupError:
        return False


def _usage(pids: list[int]) -> tuple[float, int]:
    """(resident MiB, open file descriptors) summed over ``pids``."""
    rss_kib, fds = 0, 0
    for pid in pids:
        try:
            status = Path(f"/proc/{pid}/status").read_text()
            rss_kib += int(re.search(r"^VmRSS:\s+(\d+) kB", status, re.M).group(1))
            fds += len(os.listdir(f"/proc/{pid}/fd"))
        except (OSError, AttributeError):
            pass  # gone meanwhile, or a kernel thread without VmRSS
    return rss_kib / 1024, fds


def _server_pid(run_dir: Path) -> int | None:
    log = run_dir / "vllm_server.log"
    port = re.search(r"'port': (\d+)", log.read_text(errors="replace")) if log.is_file() else None
    if port is None:
        return None
    from vlmrm_exp.rewards.vlm.server import serving_process_group

    return serving_process_group(int(port.group(1)))


def growth(samples: list[float], warmup: float = 0.25, tail: float = 0.1) -> float:
    """Mean of the last ``tail`` of the samples after the first ``warmup`` of them, over the mean
    of the first ``tail`` after it, minus 1."""
    kept = samples[int(len(samples) * warmup) :]
    n = max(1, int(len(kept) * tail))
    first, last = float(np.mean(kept[:n])), float(np.mean(kept[-n:]))
    return last / first - 1 if first else 0.0


def measure(size: Size, work_dir: Path) -> list[Row]:
    if not VLLM.is_file():
        raise Skip(f"{VLLM.relative_to(REPO_ROOT)} is absent: run scripts/setup_vllm_cpu.sh (make vllm-cpu)")
    run_dir = work_dir / "run"
    cmd = [
        sys.executable,
        "-m",
        "vlmrm_exp",
        "env=cartpole",
        "few_shot=cartpole",
        "rm=vlm_tiny",
        "rm.backend=vllm",
        "rm.tiny=qwen2_vl",
        f"rm.tiny_dir={work_dir / 'models'}",
        "rm.vllm.server.autostart=true",
        "rm.vllm.server.port=null",
        f"rm.vllm.server.executable={VLLM}",
        f"rm.vllm.server.max_num_seqs={N_ENVS}",
        f"n_envs={N_ENVS}",
        "total_timesteps=100000000",
        "task.checkpoint.every=0",
        "task.progress_bar=false",
        "verbose=false",
        f"hydra.run.dir={run_dir}",
    ]
    with open(work_dir / "run.log", "w") as out:
        proc = subprocess.Popen(
            cmd, cwd=REPO_ROOT, stdout=out, stderr=subprocess.STDOUT, start_new_session=True
        )
    samples = {"run_rss": [], "run_fds": [], "server_rss": [], "server_fds": []}
    server, started = None, None
    try:
        deadline = time.monotonic() + size.soak_s + 600  # the server's start-up is not soak time
        while time.monotonic() < deadline:
            if proc.poll() is not None:
                raise RuntimeError(
                    f"the run exited with {proc.returncode}: {(work_dir / 'run.log').read_text()[-500:]}"
                )
            server = server or _server_pid(run_dir)
            if (
                server
                and started is None
                and (run_dir / "vllm_server.log").read_text().count("Application startup complete")
            ):
                started = time.monotonic()
            if started is not None:
                if time.monotonic() - started > size.soak_s:
                    break
                rss, fds = _usage([proc.pid])
                server_rss, server_fds = _usage(_group([server]))
                for key, value in zip(samples, (rss, fds, server_rss, server_fds)):
                    samples[key].append(value)
            time.sleep(min(INTERVAL_S, size.soak_s / 20) if started is not None else 1.0)
        if started is None:
            raise RuntimeError("the run's vLLM server never started")
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)  # the run checkpoints and stops its server
            try:
                proc.wait(timeout=120)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
    stopped = re.search(r"interrupted by SIGTERM at step (\d+)/", (work_dir / "run.log").read_text())
    details = {"soak_s": size.soak_s, "samples": len(samples["run_rss"]), "n_envs": N_ENVS}
    details["timesteps"] = int(stopped.group(1)) if stopped else None
    rows = []
    for key, label in (
        ("run_rss", "run process, resident MiB"),
        ("run_fds", "run process, open fds"),
        ("server_rss", "vLLM server group, resident MiB"),
        ("server_fds", "vLLM server group, open fds"),
    ):
        values = samples[key]
        first, last = values[int(len(values) * 0.25)], values[-1]
        rows.append(
            Row(
                label,
                "growth after warm-up",
                growth(values),
                goal=GOAL,
                details={
                    **details,
                    "after_warmup": float(first),
                    "end": float(last),
                    "max": float(max(values)),
                },
            )
        )
    return rows
