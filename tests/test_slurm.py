"""hydra/launcher=slurm on a real SLURM cluster: the one-node cluster of scripts/slurm_local.sh
(`make test-slurm` starts it, runs these, stops it). Nothing is faked: sbatch, slurmctld's
time-limit signal, `scontrol requeue`, `scancel`, submitit's requeue, and the resumed jobs.

Each interrupted run is compared with an uninterrupted run of the same config: the same total
steps, the same policy tensors (torch.equal), metrics.json bar its wall times, training curve,
hack-monitor checks and checkpoint meta.

Two things the tests do to SLURM that a user would not: they move a running job's end closer
(`scontrol update EndTime=`, its time limit to the second), so the time-limit signal comes when
the run is known to be training, and they shorten the two-minute hold SLURM puts on every requeued job (`StartTime=now+3`).
slurmctld checks time limits on its own 30-second clock, so the first part of an interrupted run
is paced (tests/paced_reward.py) until its signal has been handled.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tempfile
import time
from datetime import datetime
from pathlib import Path

import pytest

from tests.test_checkpoint import MONITOR, _assert_same, _meta, _outcome

pytestmark = pytest.mark.slurm

REPO = Path(__file__).resolve().parents[1]
TOTAL, CHECK_EVERY = 1200, 100
# A2C on CartPole, 2 envs (a 10-step rollout), the ground truth: seconds of training.
PACE = Path(tempfile.gettempdir()) / f"vlmrm-slurm-pace-{os.getpid()}"
LOST = Path(tempfile.gettempdir()) / f"vlmrm-slurm-lost-{os.getpid()}"
RUN = [
    "rm._target_=tests.paced_reward.PacedGroundTruth",  # paced only while PACE exists
    f"+rm.pace_file={PACE}",
    f"+rm.lost_file={LOST}",  # lost once when LOST appears
    "+rm.step_s=0.1",
    "env=cartpole",
    "n_envs=2",
    f"total_timesteps={TOTAL}",
    "eval.n_episodes=4",
    "task.video.n_episodes=0",
    "task.progress_bar=false",
    "verbose=false",
    f"task.checkpoint.every={CHECK_EVERY}",
    "task.curve_every=100",
    *MONITOR,
]
# The site settings on the command line: no conf/local/default.yaml needed.
SITE = ["slurm.partition=debug", "slurm.account=vlmrm_test"]
LAUNCHER = [
    "hydra/launcher=slurm",
    "hydra.launcher.gpus_per_node=0",
    "hydra.launcher.cpus_per_task=1",
    "hydra.launcher.mem_gb=1",
    "hydra.sweep.subdir=job${hydra.job.num}",
]
SIGNAL_DELAY_S = 30


def _slurm(*args: str, check: bool = True) -> str:
    out = subprocess.run(list(args), capture_output=True, text=True, timeout=60, check=False)
    if check and out.returncode != 0:
        raise AssertionError(f"{' '.join(args)} failed: {out.stderr.strip()}")
    return out.stdout


def _job(job_id: str) -> dict:
    """``scontrol show job``'s fields (one line per job with -o)."""
    line = _slurm("scontrol", "show", "job", "-o", job_id).strip().splitlines()[0]
    return dict(f.split("=", 1) for f in line.split() if "=" in f)


def _all_job_ids() -> list[str]:
    """Every job the controller knows, finished ones included (MinJobAge=600 in our cluster)."""
    out = _slurm("scontrol", "show", "job", "-o", check=False)
    return sorted(re.findall(r"^JobId=(\S+)", out, re.M))


@pytest.fixture(scope="module")
def cluster():
    try:
        states = _slurm("sinfo", "--noheader", "--format=%T").split()
    except (OSError, AssertionError, subprocess.SubprocessError) as e:
        states, why = [], str(e)
    else:
        why = f"sinfo shows {states or 'no node'}"
    if not any(s in ("idle", "mixed", "allocated") for s in states):
        message = f"no SLURM cluster ({why}); start one with scripts/slurm_local.sh start"
        if os.environ.get("VLMRM_REQUIRE_SLURM"):
            pytest.fail(message)
        pytest.skip(message)


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "vlmrm_exp", *args]


def _launch(sweep: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        _cli("-m", *LAUNCHER, *SITE, *RUN, *extra, f"hydra.sweep.dir={sweep}"),
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _paced(pace_file: Path) -> list[str]:
    """Slow the job down until the pace file goes; its overrides are in RUN already (every run of
    this module, the straight one too, names the same model and file, so all share one reward
    identity and a checkpoint resumes under each)."""
    pace_file.touch()
    return []


def _wait(what: str, condition, timeout: float, proc: subprocess.Popen | None = None):
    deadline = time.time() + timeout
    while time.time() < deadline:
        value = condition()
        if value:
            return value
        if proc is not None and proc.poll() is not None:
            out, err = proc.communicate()
            raise AssertionError(f"launcher exited ({proc.returncode}) waiting for {what}:\n{err[-3000:]}")
        time.sleep(0.5)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")


def _training(run_dir: Path, proc) -> str:
    """Waits for the job's first periodic checkpoint (it is training); its SLURM job id."""
    _wait("the first checkpoint", lambda: (run_dir / "checkpoint.zip").exists(), 120, proc)
    start = json.loads((run_dir / "manifest.json").read_text())["starts"][0]
    return start["env"]["SLURM_JOB_ID"]


def _release_when_requeued(job_id: str, proc, pace_file: Path | None = None) -> dict:
    """Waits until SLURM holds the requeued job, then lets it start now with a long limit."""
    job = _wait(
        f"job {job_id} requeued",
        lambda: (j := _job(job_id))["JobState"] == "PENDING" and int(j["Restarts"]) >= 1 and j,
        120,
        proc,
    )
    if pace_file is not None:
        pace_file.unlink(missing_ok=True)  # the rest of the run at full speed
    # Not at once: slurmd refuses a job whose new credential is not newer (in whole seconds) than
    # the one the requeue revoked ("Job credential revoked"); that is what SLURM's hold is for.
    _slurm("scontrol", "update", f"JobId={job_id}", "TimeLimit=10", "StartTime=now+3")
    return job


def _log(sweep: Path, job_id: str) -> str:
    """The job's logs, stdout (logging) then stderr (the stop line); every segment appends to them."""
    (folder,) = (sweep / ".submitit").glob(f"{job_id}*")
    return "".join(p.read_text() for p in sorted(folder.glob("*_log.*"), key=lambda p: p.suffix != ".out"))


def _finished(proc, sweep: Path, job_id: str) -> None:
    _, err = proc.communicate(timeout=240)
    assert proc.returncode == 0, err[-3000:] + _log(sweep, job_id)[-3000:]
    assert "Bypassing sacct error" not in err  # job states came from squeue, without a warning per poll


def _starts(run_dir: Path) -> list[dict]:
    return json.loads((run_dir / "manifest.json").read_text())["starts"]


@pytest.fixture(scope="module", autouse=True)
def no_pace_left():
    """No test leaves its job paced for the next (the straight run must go at full speed)."""
    PACE.unlink(missing_ok=True)
    LOST.unlink(missing_ok=True)
    yield
    PACE.unlink(missing_ok=True)
    LOST.unlink(missing_ok=True)


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    """The uninterrupted run, in this process's machine without SLURM (SLURM changes nothing in it)."""
    run_dir = tmp_path_factory.mktemp("straight") / "run"
    done = subprocess.run(
        _cli(*RUN, f"hydra.run.dir={run_dir}"),
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return _outcome(run_dir, "A2C")


def _assert_resumed_exactly(run_dir: Path, straight: dict, stopped_at: int) -> None:
    assert json.loads((run_dir / "metrics.json").read_text())["total_timesteps"] == TOTAL
    starts = _starts(run_dir)
    assert [s["resumed_from_step"] for s in starts] == [None, stopped_at]
    assert starts[1]["env"]["SLURM_RESTART_COUNT"] == "1"
    _assert_same(_outcome(run_dir, "A2C"), straight)


# ---------------------------------------------------------------------------------------------


def test_two_point_multirun_with_site_settings_on_the_command_line(cluster, tmp_path):
    sweep = tmp_path / "sweep"
    proc = subprocess.run(
        _cli(
            "-m",
            *LAUNCHER,
            *SITE,
            "env=cartpole",
            "rm=ground_truth",
            "total_timesteps=200",
            "n_envs=2",
            "eval.n_episodes=2",
            "task.video.n_episodes=0",
            "task.progress_bar=false",
            "seed=1,2",
            f"hydra.sweep.dir={sweep}",
        ),
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    for n in (0, 1):
        metrics = json.loads((sweep / f"job{n}" / "metrics.json").read_text())
        assert metrics["total_timesteps"] == 200
        start = _starts(sweep / f"job{n}")[0]
        assert start["env"]["SUBMITIT_EXECUTOR"] == "slurm" and start["env"]["SLURM_JOB_PARTITION"] == "debug"
        assert _job(start["env"]["SLURM_JOB_ID"])["Account"] == "vlmrm_test"
    assert "Bypassing sacct error" not in proc.stderr + proc.stdout
    assert proc.stdout.count("SLURM keeps no job accounting") == 1  # said once, not per poll


def test_time_limit_signal_checkpoints_requeues_and_resumes_exactly(cluster, tmp_path, straight):
    sweep, pace = tmp_path / "sweep", PACE
    proc = _launch(
        sweep,
        *_paced(pace),
        "hydra.launcher.timeout_min=10",
        f"hydra.launcher.signal_delay_s={SIGNAL_DELAY_S}",
    )
    run_dir = sweep / "job0"
    job_id = _training(run_dir, proc)
    # The job's end moved to 2 s past what slurmctld's signal check looks ahead (signal_delay_s
    # plus its 30 s period): its next checks send the signal, within 30 s.
    _slurm("scontrol", "update", f"JobId={job_id}", f"EndTime=now+{SIGNAL_DELAY_S + 32}")
    end = datetime.fromisoformat(_job(job_id)["EndTime"])
    _release_when_requeued(job_id, proc, pace)
    _finished(proc, sweep, job_id)

    log = _log(sweep, job_id)
    got = re.search(r"^\[([\d\- :,]+)\]\[vlmrm_exp\]\[WARNING\] received SIGUSR2", log, re.M)
    assert got, log[-3000:]
    received = datetime.strptime(got.group(1), "%Y-%m-%d %H:%M:%S,%f")
    # SLURM sends it signal_delay_s before the end, up to its 30 s check period early
    assert SIGNAL_DELAY_S - 1 <= (end - received).total_seconds() <= SIGNAL_DELAY_S + 31, (end, received)
    assert "this job is timed-out" in log and f"Requeued job {job_id}" in log  # submitit's own lines
    stopped = re.search(r"interrupted by SIGUSR2 at step (\d+)/1200: checkpoint saved", log)
    assert stopped, log[-3000:]
    assert CHECK_EVERY <= int(stopped.group(1)) < TOTAL
    _assert_resumed_exactly(run_dir, straight, int(stopped.group(1)))


def test_scontrol_requeue_of_a_running_job_resumes_exactly(cluster, tmp_path, straight):
    sweep, pace = tmp_path / "sweep", PACE
    proc = _launch(sweep, *_paced(pace))
    run_dir = sweep / "job0"
    job_id = _training(run_dir, proc)
    _slurm("scontrol", "requeue", job_id)
    _release_when_requeued(job_id, proc, pace)
    _finished(proc, sweep, job_id)

    log = _log(sweep, job_id)
    stopped = re.search(r"interrupted by SIGTERM at step (\d+)/1200: checkpoint saved", log)
    assert stopped, log[-3000:]
    _assert_resumed_exactly(run_dir, straight, int(stopped.group(1)))


def test_a_lost_reward_model_requeues_its_job_which_resumes_exactly(cluster, tmp_path, straight):
    """The reward model is lost mid-run (its server's restarts spent): the run checkpoints, the job
    requeues itself with `scontrol requeue` (task.checkpoint.requeues) and the requeued job resumes."""
    sweep, pace = tmp_path / "sweep", PACE
    proc = _launch(sweep, *_paced(pace))
    run_dir = sweep / "job0"
    job_id = _training(run_dir, proc)
    LOST.touch()
    _release_when_requeued(job_id, proc, pace)
    _finished(proc, sweep, job_id)

    log = _log(sweep, job_id)
    stopped = re.search(
        r"reward model unavailable \(test: .* appeared, the server is gone\): checkpoint at step (\d+)/1200 "
        rf"saved; .*; SLURM job {job_id} requeued \(1 of task.checkpoint.requeues=3\)",
        log,
    )
    assert stopped and not LOST.exists(), log[-3000:]
    _assert_resumed_exactly(run_dir, straight, int(stopped.group(1)))


def test_cancelled_job_leaves_a_resumable_checkpoint_and_one_clear_line(cluster, tmp_path, straight):
    sweep, pace = tmp_path / "sweep", PACE
    proc = _launch(sweep, *_paced(pace))
    run_dir = sweep / "job0"
    job_id = _training(run_dir, proc)
    _slurm("scancel", job_id)
    # The sweep ends (it would wait forever if job states came from sacct alone: no accounting here)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode != 0 and "state: CANCELLED" in err, err[-3000:]
    assert _job(job_id)["JobState"] == "CANCELLED"

    lines = [line for line in _log(sweep, job_id).splitlines() if "interrupted by" in line]
    assert len(lines) == 1, lines
    stopped = re.fullmatch(
        r"interrupted by SIGTERM at step (\d+)/1200: checkpoint saved; resume with: "
        r"python -m vlmrm_exp <same overrides> hydra.run.dir=(\S+)",
        lines[0],
    )
    assert stopped and Path(stopped.group(2)) == run_dir, lines[0]
    step = int(stopped.group(1))
    assert _meta(run_dir)["num_timesteps"] == step and not _meta(run_dir)["final"]
    assert not (run_dir / "metrics.json").exists()

    # What the line says, done by hand: the same overrides (the pace file gone: full speed), that run dir.
    pace.unlink(missing_ok=True)
    done = subprocess.run(
        _cli(*RUN, f"hydra.run.dir={run_dir}"),
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert [s["resumed_from_step"] for s in _starts(run_dir)] == [None, step]
    _assert_same(_outcome(run_dir, "A2C"), straight)


def test_missing_site_field_queues_nothing(cluster, tmp_path):
    before = _all_job_ids()
    out = subprocess.run(
        _cli(
            "-m",
            *LAUNCHER,
            "slurm.partition=null",
            "slurm.account=vlmrm_test",
            *RUN,
            "seed=0,1",
            f"hydra.sweep.dir={tmp_path / 's'}",
        ),
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert lines == [
        "launcher error: hydra/launcher=slurm needs partition on this site; pass slurm.partition=... "
        "(or set it in conf/local/default.yaml, see conf/local_example.yaml); nothing was submitted"
    ], out.stderr
    assert _all_job_ids() == before and not (tmp_path / "s").exists()


def test_the_plugins_own_launcher_names_keep_working(cluster, tmp_path):
    """hydra/launcher=submitit_slurm / submitit_local: the plugin's configs, its own keys."""
    tiny = [
        "env=cartpole",
        "total_timesteps=100",
        "n_envs=2",
        "eval.n_episodes=1",
        "task.video.n_episodes=0",
        "task.progress_bar=false",
        "verbose=false",
        "hydra.sweep.subdir=job${hydra.job.num}",
    ]
    plugin_slurm = [
        "hydra/launcher=submitit_slurm",
        "hydra.launcher.gpus_per_node=0",
        "hydra.launcher.cpus_per_task=1",
        "hydra.launcher.mem_gb=1",
        "hydra.launcher.account=vlmrm_test",
    ]
    refused = subprocess.run(
        _cli("-m", *plugin_slurm, *tiny, f"hydra.sweep.dir={tmp_path / 'none'}"),
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert refused.returncode == 2 and refused.stderr.strip().splitlines() == [
        "launcher error: hydra/launcher=submitit_slurm needs partition on this site; pass "
        "hydra.launcher.partition=...; nothing was submitted"
    ], refused.stderr
    for name, launcher in (
        ("slurm", [*plugin_slurm, "hydra.launcher.partition=debug"]),
        ("local", ["hydra/launcher=submitit_local"]),
    ):
        sweep = tmp_path / name
        done = subprocess.run(
            _cli("-m", *launcher, *tiny, f"hydra.sweep.dir={sweep}"),
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=300,
            check=False,
        )
        assert done.returncode == 0, done.stderr[-3000:]
        assert json.loads((sweep / "job0" / "metrics.json").read_text())["total_timesteps"] == 100
        assert _starts(sweep / "job0")[0]["env"]["SUBMITIT_EXECUTOR"] == name
