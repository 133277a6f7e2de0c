"""10. How cost grows with the number of envs, toward the study's 128, and the memory it takes.

Each point runs in a fresh process (so its memory is its own): the run's pipeline, built as
training builds it (vectorized env -> reward model -> RewardModelVecEnv), stepped with random
actions. Reported per point: env steps/s, reward-model frames/s, cost per env step, and its
shares: rendering (timed in the sub-envs; in worker processes with subproc, so not separable
there), the reward model's ``score`` and the rest (physics, contexts, wrapper, SB3). Peak memory
is the whole process tree's, sampled every 0.1 s: RSS summed over the processes (counts shared
libraries once per process) and PSS (shared pages split between the processes that map them:
what the tree really takes).

Cases: (a) FetchReach + clip_tiny; (b) CartPole + vlm_tiny through the real CPU vLLM server
(one server for all points, outside the tree; skipped without .venv-vllm). Each with
``env.vec_env=dummy`` and ``subproc`` (one process per env, and ``env.workers`` = this machine's
cores), n_envs = 4, 16, 64, 128. Last, 128 FetchReach envs train SAC for 2,000 steps with the
grouping option. The plot is ``benchmarks/results/scaling.png``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

from benchmarks.common import REPO_ROOT, RESULTS_DIR, Row, Size

TITLE = "Scaling to 128 envs: cost per env step and memory"
N_ENVS = {"smoke": (4,), "quick": (4, 16, 64, 128), "full": (4, 16, 64, 128)}
CASES = {
    "fetch_reach+clip_tiny": ["env=fetch_reach", "rm=clip_tiny"],
    "cartpole+vlm_tiny(vLLM)": [
        "env=cartpole",
        "rm=vlm_tiny",
        "rm.backend=vllm",
        "rm.tiny=qwen2_vl",
        "few_shot=none",
        "rm.vllm.server.autostart=false",
    ],
}
VLLM = REPO_ROOT / ".venv-vllm" / "bin" / "vllm"
# One process per env is started only up to here: each worker imports torch (through SB3), gymnasium
# and MuJoCo, about 0.4 GiB of PSS, so 64 of them would not fit 24 GiB; env.workers covers the rest.
MAX_PROCESSES = 16


# ---- memory of a process tree ---------------------------------------------------------------------------


def _children(pid: int) -> list[int]:
    try:
        tasks = Path(f"/proc/{pid}/task").iterdir()
        kids = []
        for task in tasks:
            kids += [int(p) for p in (task / "children").read_text().split()]
        return kids
    except OSError:
        return []


def _tree(pid: int) -> list[int]:
    pids, todo = [], [pid]
    while todo:
        p = todo.pop()
        pids.append(p)
        todo += _children(p)
    return pids


def _kib(path: str, field: str) -> int:
    try:
        for line in Path(path).read_text().splitlines():
            if line.startswith(field):
                return int(line.split()[1])
    except OSError:
        pass  # the process ended between listing and reading
    return 0


def tree_memory_mib(pid: int) -> tuple[float, float]:
    """(RSS summed, PSS summed) over ``pid`` and all its descendants, in MiB."""
    pids = _tree(pid)
    rss = sum(_kib(f"/proc/{p}/status", "VmRSS:") for p in pids)
    pss = sum(_kib(f"/proc/{p}/smaps_rollup", "Pss:") for p in pids)
    return rss / 1024, pss / 1024


class PeakMemory:
    """The peak of ``tree_memory_mib(pid)``, sampled by a thread while the block runs."""

    def __init__(self, pid: int | None = None, every_s: float = 0.1):
        self.pid, self.every_s = pid or os.getpid(), every_s
        self.rss = self.pss = 0.0
        self.processes = 0
        self._stop = threading.Event()

    def sample(self) -> None:
        rss, pss = tree_memory_mib(self.pid)
        self.rss, self.pss = max(self.rss, rss), max(self.pss, pss)
        self.processes = max(self.processes, len(_tree(self.pid)))

    def _loop(self) -> None:
        while not self._stop.wait(self.every_s):
            self.sample()

    def __enter__(self):
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        self.sample()


# ---- one point, in its own process ----------------------------------------------------------------------


def run_point(
    case: str,
    vec_env: str,
    n: int,
    workers: int | None,
    steps: int,
    url: str | None,
    work_dir: str,
    extra: list[str] = (),
) -> dict:
    from benchmarks.common import build_rm, compose, random_actions, time_method, time_rendering
    from vlmrm_exp.render import make_vec_env
    from vlmrm_exp.wrappers import RewardModelVecEnv

    overrides = CASES[case] + [f"n_envs={n}", f"env.vec_env={vec_env}"]
    overrides += ([f"env.workers={workers}"] if workers else []) + list(extra)
    overrides += (
        [f"rm.vllm.endpoints=[{url}]", f"rm.vllm.concurrency={n}", f"rm.tiny_dir={work_dir}"] if url else []
    )
    cfg = compose(overrides)
    with PeakMemory() as memory:
        start = time.perf_counter()
        model, renderer = build_rm(cfg, Path(work_dir))
        vec = make_vec_env(cfg, need_frames=True)
        env = RewardModelVecEnv(vec, model)
        build_s = time.perf_counter() - start
        render = time_rendering(vec) if vec_env == "dummy" else None
        score = time_method(model, "score")
        env.reset()
        actions = random_actions(vec, steps + 1)
        env.step(actions[0])  # warm-up: first frames, first model call
        for watch in (render, score):
            if watch is not None:
                watch.reset()
        calls = env.calls
        start = time.perf_counter()
        for a in actions[1:]:
            env.step(a)
        seconds = time.perf_counter() - start
        frames = env.calls - calls
        env.close()
        renderer.close()
    env_steps = steps * n
    render_s = render.seconds if render else None
    return {
        "env_steps_per_s": env_steps / seconds,
        "rm_frames_per_s": frames / seconds,
        "us_per_env_step": seconds / env_steps * 1e6,
        "render_share": render_s / seconds if render_s is not None else None,
        "model_share": score.seconds / seconds,
        "rest_share": (seconds - score.seconds - (render_s or 0.0)) / seconds,
        "peak_rss_mib": memory.rss,
        "peak_pss_mib": memory.pss,
        "processes": memory.processes,
        "build_s": build_s,
        "steps": steps,
    }


def point_in_child(work_dir: Path, **point) -> dict:
    """``run_point`` in a fresh process: its memory is the point's own."""
    out = subprocess.run(
        [sys.executable, "-m", "benchmarks.scaling", json.dumps(dict(point, work_dir=str(work_dir)))],
        capture_output=True,
        text=True,
        cwd=REPO_ROOT,
        timeout=1800,
        env=dict(os.environ, PYTHONPATH=str(REPO_ROOT)),
    )
    if out.returncode != 0:
        raise RuntimeError(f"scaling point {point} failed: {out.stderr.strip().splitlines()[-1:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


# ---- 128 envs training --------------------------------------------------------------------------------


def train_128(work_dir: Path, n: int, steps: int, workers: int) -> dict:
    cmd = [
        sys.executable,
        "-m",
        "vlmrm_exp",
        "env=fetch_reach",
        "rm=clip_tiny",
        f"n_envs={n}",
        f"total_timesteps={steps}",
        "env.vec_env=subproc",
        f"env.workers={workers}",
        "eval.n_episodes=2",
        "eval.n_envs=2",
        "task.progress_bar=false",
        "verbose=false",
        "task.video.n_episodes=0",
        "task.callbacks.hack_monitor=null",
        f"hydra.run.dir={work_dir / 'train128'}",
    ]
    start = time.perf_counter()
    child = subprocess.Popen(cmd, cwd=REPO_ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    with PeakMemory(child.pid) as memory:
        _, err = child.communicate(timeout=1800)
    if child.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({child.returncode}): {err.strip().splitlines()[-1:]}")
    metrics = json.loads((work_dir / "train128" / "metrics.json").read_text())
    return {
        "wall_s": time.perf_counter() - start,
        "peak_rss_mib": memory.rss,
        "peak_pss_mib": memory.pss,
        "processes": memory.processes,
        "total_timesteps": metrics["total_timesteps"],
        "rm_calls": metrics["rm_calls"],
    }


# ---- the suite's entry ----------------------------------------------------------------------------------


def _variants(n: int, per_env: bool) -> list[tuple[str, int | None]]:
    """dummy; one process per env (where rendering is the cost: FetchReach, up to MAX_PROCESSES);
    one worker per core."""
    cores = os.cpu_count() or 1
    variants = [("dummy", None)]
    if per_env and n <= MAX_PROCESSES:
        variants.append(("subproc", None))  # one process per env
    if cores < n:
        variants.append(("subproc", cores))
    return variants


def _server(work_dir: Path, max_n: int):
    from vlmrm_exp.rewards.vlm import tiny
    from vlmrm_exp.rewards.vlm.server import VLLMServer

    model_dir = tiny.build("qwen2_vl", work_dir)
    return VLLMServer(
        model_dir,
        images_per_prompt=1,
        log_dir=work_dir,
        port=None,
        dtype="float32",
        max_model_len=4096,
        max_num_seqs=max_n,
        env={"VLLM_CPU_KVCACHE_SPACE": 2, "VLLM_CPU_OMP_THREADS_BIND": "auto", "HF_HUB_OFFLINE": 1},
        extra_flags=["--enforce-eager"],
        executable=str(VLLM),
        startup_timeout_s=300,
    ).start()


def measure(size: Size, work_dir: Path) -> list[Row]:
    sizes = N_ENVS[size.name]
    points: list[dict] = []
    for case in CASES:
        server = None
        if "vLLM" in case:
            if not VLLM.is_file():
                continue  # reported as a row below
            server = _server(work_dir, max(sizes))
        try:
            for n in sizes:
                steps = (
                    max(2, size.pipeline_steps * 16 // n)
                    if server is None
                    else max(2, size.pipeline_steps // 4)
                )
                steps = 2 if size.name == "smoke" else steps
                for vec_env, workers in _variants(n, per_env=server is None):
                    r = point_in_child(
                        work_dir,
                        case=case,
                        vec_env=vec_env,
                        n=n,
                        workers=workers,
                        steps=steps,
                        url=server.url if server else None,
                    )
                    points.append(
                        dict(
                            r,
                            case=case,
                            vec_env=vec_env,
                            workers=workers or n if vec_env == "subproc" else None,
                            n_envs=n,
                        )
                    )
                    if size.name != "smoke":  # after every point: a cut run keeps what it measured
                        (RESULTS_DIR / "scaling_points.json").write_text(json.dumps(points, indent=1) + "\n")
        finally:
            if server is not None:
                server.close()
    rows = [_row(p) for p in points] + _projections(points, max(sizes))
    train_n = 128 if size.name != "smoke" else 4
    t = train_128(work_dir, train_n, 2000 if size.name != "smoke" else 200, workers=os.cpu_count() or 1)
    if not VLLM.is_file():
        t["vllm_case"] = f"skipped: {VLLM.relative_to(REPO_ROOT)} is absent (make vllm-cpu)"
    rows.append(
        Row(
            f"FetchReach SAC clip_tiny, {train_n} envs, {t['total_timesteps']} steps, subproc "
            f"workers={os.cpu_count()}",
            "peak PSS of the tree (MiB)",
            t["peak_pss_mib"],
            details=t,
        )
    )
    if size.name != "smoke":
        (RESULTS_DIR / "scaling_points.json").write_text(json.dumps(points, indent=1) + "\n")
        plot(points, RESULTS_DIR / "scaling.png")
    return rows


def _projections(points: list[dict], n: int) -> list[Row]:
    """One process per env at ``n`` envs, where it was not started: the memory the per-env slope
    between the two largest measured sizes predicts."""
    rows = []
    for case in dict.fromkeys(p["case"] for p in points):
        line = sorted(
            (
                p
                for p in points
                if p["case"] == case and p["vec_env"] == "subproc" and p["workers"] == p["n_envs"]
            ),
            key=lambda p: p["n_envs"],
        )
        if len(line) < 2 or line[-1]["n_envs"] >= n:
            continue
        a, b = line[-2], line[-1]
        slope = (b["peak_pss_mib"] - a["peak_pss_mib"]) / (b["n_envs"] - a["n_envs"])
        rows.append(
            Row(
                f"{case}, {n} envs, subproc one process per env (not started: projected)",
                "peak PSS (MiB), projected",
                b["peak_pss_mib"] + slope * (n - b["n_envs"]),
                details={"pss_mib_per_extra_process": slope, "from_n_envs": f"{a['n_envs']},{b['n_envs']}"},
            )
        )
    return rows


def _row(p: dict) -> Row:
    layout = "dummy" if p["vec_env"] == "dummy" else f"subproc workers={p['workers']}"
    details = {
        k: p[k]
        for k in (
            "env_steps_per_s",
            "rm_frames_per_s",
            "render_share",
            "model_share",
            "rest_share",
            "peak_rss_mib",
            "peak_pss_mib",
            "processes",
            "build_s",
            "steps",
        )
    }
    return Row(
        f"{p['case']}, {p['n_envs']} envs, {layout}", "µs per env step", p["us_per_env_step"], details=details
    )


def plot(points: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for case in dict.fromkeys(p["case"] for p in points):
        for layout in dict.fromkeys(
            (p["vec_env"], p["workers"] == p["n_envs"]) for p in points if p["case"] == case
        ):
            line = [
                p
                for p in points
                if p["case"] == case and (p["vec_env"], p["workers"] == p["n_envs"]) == layout
            ]
            if not line:
                continue
            label = f"{case}, " + (
                "dummy"
                if layout[0] == "dummy"
                else "subproc, 1 per env"
                if layout[1]
                else "subproc, workers=cores"
            )
            xs = [p["n_envs"] for p in line]
            axes[0].plot(xs, [p["us_per_env_step"] for p in line], "o-", label=label)
            axes[2].plot(xs, [p["peak_pss_mib"] / 1024 for p in line], "o-", label=label)
        dummy = [p for p in points if p["case"] == case and p["vec_env"] == "dummy"]
        xs = [str(p["n_envs"]) for p in dummy]
        bottom = [0.0] * len(dummy)
        for share, hatch in (("render_share", ""), ("model_share", "//"), ("rest_share", "..")):
            values = [p[share] * p["us_per_env_step"] for p in dummy]
            axes[1].bar(
                [f"{case[:5]} {x}" for x in xs],
                values,
                bottom=bottom,
                hatch=hatch,
                label=f"{case[:5]}: {share.split('_')[0]}",
            )
            bottom = [b + v for b, v in zip(bottom, values)]
    axes[0].set(
        xscale="log", yscale="log", xlabel="n_envs", ylabel="µs per env step", title="cost per env step"
    )
    axes[1].set(ylabel="µs per env step (dummy)", title="where it goes: render / model / rest")
    axes[1].tick_params(axis="x", rotation=60)
    axes[2].set(xscale="log", xlabel="n_envs", ylabel="GiB (PSS of the process tree)", title="peak memory")
    for ax in axes:
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    print(json.dumps(run_point(**json.loads(sys.argv[1]))))
