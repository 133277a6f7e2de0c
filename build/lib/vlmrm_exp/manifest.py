"""The run manifest (``manifest.json`` in the run dir): what produced this run, so a number in a
table can be traced to a commit, package versions, a config, a host and a GPU.

A resumed run keeps the first manifest and appends one entry to ``starts`` per (re)start
(host, GPU, time, step it resumed from): a SLURM requeue may land on another node.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import socket
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

MANIFEST_NAME = "manifest.json"
PACKAGES = (
    "vlmrm_exp",
    "torch",
    "numpy",
    "stable-baselines3",
    "gymnasium",
    "gymnasium-robotics",
    "mujoco",
    "hydra-core",
    "omegaconf",
    "open_clip_torch",
    "transformers",
    "aiohttp",
    "vllm",
    "wandb",
    "submitit",
    "hydra-submitit-launcher",
    "imageio",
    "imageio-ffmpeg",
)
ENV_VARS = (
    "CUDA_VISIBLE_DEVICES",
    "SLURM_JOB_ID",
    "SLURM_ARRAY_JOB_ID",
    "SLURM_ARRAY_TASK_ID",
    "SLURM_RESTART_COUNT",
    "SLURM_JOB_PARTITION",
    "SUBMITIT_EXECUTOR",
    "MUJOCO_GL",
)
REPO_DIR = Path(__file__).resolve().parents[1]


def _git(*args: str) -> str | None:
    try:
        out = subprocess.run(
            ["git", "-C", str(REPO_DIR), *args], capture_output=True, text=True, timeout=10, check=False
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def git_info() -> dict:
    sha = _git("rev-parse", "HEAD")
    if sha is None:
        return {"sha": None, "dirty": None}
    status = _git("status", "--porcelain", "--untracked-files=no")
    return {"sha": sha, "dirty": bool(status), "branch": _git("rev-parse", "--abbrev-ref", "HEAD")}


def package_versions(names=PACKAGES) -> dict:
    versions = {}
    for name in names:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def gpu_info() -> dict:
    """GPUs torch sees (only if torch is already imported: the manifest never initialises CUDA
    itself) and, when present, ``nvidia-smi``'s list."""
    info: dict = {"cuda_visible_devices": os.environ.get("CUDA_VISIBLE_DEVICES")}
    torch = sys.modules.get("torch")
    if torch is not None:
        available = torch.cuda.is_available()
        info["torch_cuda"] = torch.version.cuda
        info["devices"] = (
            [torch.cuda.get_device_name(i) for i in range(torch.cuda.device_count())] if available else []
        )
    if shutil.which("nvidia-smi"):
        try:
            out = subprocess.run(
                ["nvidia-smi", "--query-gpu=name,memory.total,driver_version", "--format=csv,noheader"],
                capture_output=True,
                text=True,
                timeout=20,
                check=False,
            )
            info["nvidia_smi"] = out.stdout.strip().splitlines() if out.returncode == 0 else None
        except (OSError, subprocess.TimeoutExpired):
            info["nvidia_smi"] = None
    return info


def _start_entry(resumed_from: int | None) -> dict:
    return {
        "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "host": socket.gethostname(),
        "pid": os.getpid(),
        "resumed_from_step": resumed_from,
        "argv": sys.argv,
        "gpu": gpu_info(),
        "env": {k: os.environ[k] for k in ENV_VARS if k in os.environ},
    }


def write_manifest(run_dir: str | Path, config_path: str | Path, resumed_from: int | None = None) -> dict:
    """Write (or extend, on resume) ``<run_dir>/manifest.json`` and return it."""
    path = Path(run_dir) / MANIFEST_NAME
    if path.exists():
        manifest = json.loads(path.read_text())
    else:
        manifest = {
            "git": git_info(),
            "packages": package_versions(),
            "python": sys.version.split()[0],
            "platform": platform.platform(),
            "config": str(Path(config_path).resolve()),
            "hydra_dir": str((Path(run_dir) / ".hydra").resolve()),
            "starts": [],
        }
    manifest["starts"].append(_start_entry(resumed_from))
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(manifest, indent=2))
    os.replace(tmp, path)
    return manifest
