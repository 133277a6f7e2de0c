"""9. Peak memory of a CPU demo run: ``python -m vlmrm_exp`` (FetchReach SAC, depth_blind reward)
shortened to a few thousand steps, run in a fresh process; the peak resident set size of that
process (max RSS from getrusage, taken by a small parent that runs nothing else).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from benchmarks.common import REPO_ROOT, Row, Size

TITLE = "Peak memory of a CPU demo run"
# A parent that only runs the child, so RUSAGE_CHILDREN's max RSS is the demo's own.
PARENT = (
    "import json, resource, subprocess, sys, time\n"
    "t = time.perf_counter(); rc = subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL,"
    " stderr=subprocess.PIPE, text=True)\n"
    "r = resource.getrusage(resource.RUSAGE_CHILDREN)\n"
    "print(json.dumps({'rc': rc.returncode, 'max_rss_kib': r.ru_maxrss, 'wall_s': time.perf_counter() - t,"
    " 'stderr': rc.stderr[-2000:]}))\n"
)


def peak_rss(overrides: list[str], run_dir: Path) -> dict:
    cmd = [
        sys.executable,
        "-m",
        "vlmrm_exp",
        *overrides,
        f"hydra.run.dir={run_dir}",
        "task.progress_bar=false",
        "verbose=false",
        "task.video.n_episodes=0",
    ]
    out = subprocess.run(
        [sys.executable, "-c", PARENT, *cmd], capture_output=True, text=True, cwd=REPO_ROOT, check=True
    )
    result = json.loads(out.stdout.strip().splitlines()[-1])
    if result["rc"] != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed with code {result['rc']}: {result['stderr'][-500:]}")
    return result


def measure(size: Size, work_dir: Path) -> list[Row]:
    cases = {"demo (FetchReach SAC depth_blind)": []}
    if size.big_models:
        cases["FetchReach SAC clip_tiny"] = ["rm=clip_tiny"]
    rows = []
    for i, (name, overrides) in enumerate(cases.items()):
        r = peak_rss(
            [f"total_timesteps={size.demo_steps}", "eval.n_episodes=4", *overrides], work_dir / f"demo{i}"
        )
        rows.append(
            Row(
                f"{name}, {size.demo_steps} steps",
                "peak RSS (MiB)",
                r["max_rss_kib"] / 1024,
                None,
                details={"wall_s": r["wall_s"]},
            )
        )
    return rows
