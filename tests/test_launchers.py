"""Launchers with real submitit and real subprocesses: a 2-job local multirun with one GPU each,
the sbatch flags rendered from a site config (a stand-in sbatch records the script: the flags
themselves are what is checked), the site check, an unwritable output dir, and a preempted job
that submitit requeues and that resumes. On a real SLURM cluster: tests/test_slurm.py."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from vlmrm_exp.launchers import gpus_for_job

REPO = Path(__file__).resolve().parents[1]
TINY = [
    "total_timesteps=40",
    "n_envs=2",
    "eval.n_episodes=2",
    "task.progress_bar=false",
    "task.video.n_episodes=0",
    "verbose=false",
]


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "vlmrm_exp", *args]


def _job_dirs(sweep: Path) -> list[Path]:
    return sorted(p for p in sweep.iterdir() if p.is_dir() and not p.name.startswith("."))


def test_gpus_for_job_round_robin():
    pool = ["0", "1", "2", "3"]
    assert [gpus_for_job(n, pool, 1) for n in range(5)] == [["0"], ["1"], ["2"], ["3"], ["0"]]
    assert [gpus_for_job(n, pool, 2) for n in range(3)] == [["0", "1"], ["2", "3"], ["0", "1"]]
    assert gpus_for_job(7, ["5"], 1) == ["5"] and gpus_for_job(0, [], 1) == []


@pytest.mark.slow  # subprocess, multirun or long: the slow tier (make test-slow)
def test_local_multirun_runs_each_job_on_its_own_gpu(tmp_path):
    sweep = tmp_path / "sweep"
    env = dict(os.environ, CUDA_VISIBLE_DEVICES="0,1")  # no GPU here: only the assignment is checked
    out = subprocess.run(
        _cli(
            "-m",
            "hydra/launcher=local",
            "hydra.launcher.gpus_per_node=2",
            "seed=0,1",
            *TINY,
            f"hydra.sweep.dir={sweep}",
        ),
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        check=False,
        timeout=240,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    jobs = _job_dirs(sweep)
    assert [j.name.split("_")[0] for j in jobs] == ["0", "1"]
    seen = []
    for job in jobs:
        assert json.loads((job / "metrics.json").read_text())["total_timesteps"] == 40
        start = json.loads((job / "manifest.json").read_text())["starts"][0]
        assert start["env"]["SUBMITIT_EXECUTOR"] == "local"
        seen.append(start["gpu"]["cuda_visible_devices"])
    assert seen == ["0", "1"]

    # One command turns the multirun dir into a table (task=report, vlmrm_exp/analysis/report.py).
    from tests.conftest import compose
    from vlmrm_exp.run import run

    run(compose(["task=report", f"task.multirun_dir={sweep}"], shrink=False), tmp_path / "report")
    assert "| 2 |" in (tmp_path / "report" / "report.md").read_text()  # both seeds in one group


def test_slurm_without_site_fields_submits_nothing(tmp_path):
    sweep = tmp_path / "sweep"
    out = subprocess.run(
        _cli(
            "-m",
            "hydra/launcher=slurm",
            "hydra.launcher.partition=null",
            "seed=0,1",
            f"hydra.sweep.dir={sweep}",
        ),
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "needs partition" in lines[0], out.stderr
    assert not sweep.exists()


FAKE_SBATCH = """#!/bin/sh
cp "$1" "$FAKE_SBATCH_OUT/submitted.sh"
echo "Submitted batch job 4242"
"""


def test_slurm_submits_one_array_task_per_sweep_point_with_site_settings(tmp_path):
    bin_dir, conf_dir, sweep = tmp_path / "bin", tmp_path / "conf", tmp_path / "sweep"
    bin_dir.mkdir()
    (bin_dir / "sbatch").write_text(FAKE_SBATCH)
    (bin_dir / "srun").write_text("#!/bin/sh\nexit 0\n")
    for f in bin_dir.iterdir():
        f.chmod(0o755)
    (conf_dir / "local").mkdir(parents=True)
    (conf_dir / "local" / "default.yaml").write_text((REPO / "conf" / "local_example.yaml").read_text())
    env = dict(os.environ, PATH=f"{bin_dir}:{os.environ['PATH']}", FAKE_SBATCH_OUT=str(tmp_path))
    proc = subprocess.Popen(
        _cli(
            "--config-dir",
            str(conf_dir),
            "-m",
            "hydra/launcher=slurm",
            "seed=0,1,2",
            f"hydra.sweep.dir={sweep}",
        ),
        cwd=REPO,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    submitted = tmp_path / "submitted.sh"
    deadline = time.time() + 60
    while not submitted.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
    proc.kill()  # it would now wait for a cluster that is not there
    proc.wait()
    script = submitted.read_text()
    for line in (
        "--array=0-2",
        "--partition=gpu",
        "--account=my_lab",
        "--signal=USR2@180",
        "--gpus-per-node=1",
    ):
        assert line in script
    assert "source ~/vlmrm_exp/.venv/bin/activate" in script  # the site's setup lines


def test_unwritable_output_dir_is_one_line(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    out = subprocess.run(
        _cli(f"hydra.run.dir={blocker}/run", *TINY),
        cwd=REPO,
        capture_output=True,
        text=True,
        check=False,
        timeout=60,
    )
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "not writable" in lines[0], out.stderr


@pytest.mark.slow
def test_preempted_local_job_is_requeued_and_resumes(tmp_path):
    """SIGUSR2 (what SLURM sends before a time limit, and submitit's local executor too) reaches a
    running job: it checkpoints, submitit requeues it, and the requeued job finishes the same run dir."""
    sweep, steps = tmp_path / "sweep", 3000
    proc = subprocess.Popen(
        _cli(
            "-m",
            "hydra/launcher=local",
            "seed=0",
            f"total_timesteps={steps}",
            "n_envs=2",
            "env.algo_kwargs.sac.learning_starts=2900",
            "env.algo_kwargs.sac.batch_size=32",
            "task.checkpoint.every=200",
            "eval.n_episodes=2",
            "task.progress_bar=false",
            "task.video.n_episodes=0",
            f"hydra.sweep.dir={sweep}",
        ),
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 180
    while time.time() < deadline and proc.poll() is None and not list(sweep.glob("0_*/checkpoint.zip")):
        time.sleep(0.2)
    (job,) = _job_dirs(sweep)
    pid = json.loads((job / "manifest.json").read_text())["starts"][0]["pid"]
    os.kill(pid, signal.SIGUSR2)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err[-3000:]
    assert json.loads((job / "metrics.json").read_text())["total_timesteps"] == steps
    starts = json.loads((job / "manifest.json").read_text())["starts"]
    assert (
        len(starts) == 2
        and starts[0]["resumed_from_step"] is None
        and 0 < starts[1]["resumed_from_step"] < steps
    )
    assert starts[1]["pid"] != pid


def test_site_settings_from_the_command_line_or_the_site_file(tmp_path):
    """slurm.partition=... / slurm.account=... work without conf/local/default.yaml; with one, it
    fills in and the command line still wins."""
    import shutil

    from hydra import compose, initialize_config_dir

    conf = tmp_path / "conf"
    shutil.copytree(REPO / "conf", conf, ignore=shutil.ignore_patterns("local"))
    (conf / "local").mkdir()

    def launcher(*overrides):
        with initialize_config_dir(version_base="1.3", config_dir=str(conf)):
            cfg = compose("config", overrides=["hydra/launcher=slurm", *overrides], return_hydra_config=True)
        return cfg.hydra.launcher

    bare = launcher("slurm.partition=debug", "slurm.account=lab")
    assert (bare.partition, bare.account, bare.qos, bare.setup) == ("debug", "lab", None, None)
    assert launcher().partition is None  # nothing set: the site check refuses it (above)
    (conf / "local" / "default.yaml").write_text((REPO / "conf" / "local_example.yaml").read_text())
    assert (launcher().partition, launcher().account) == ("gpu", "my_lab")
    site = launcher("slurm.partition=debug")
    assert (site.partition, site.account) == ("debug", "my_lab")
    assert list(site.setup) == ["source ~/vlmrm_exp/.venv/bin/activate"]
