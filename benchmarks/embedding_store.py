"""11. The 12-job prompt search (``experiment=prompt_search task=landscape env=cartpole``: 4 goals x 3
baselines, 41 frames each) with the frame-embedding store off, cold (an empty store: the first
job encodes the frames, the other 11 read them) and warm (the cold sweep's store: no job encodes
a frame), side by side in one process. ViT-B-32 with random weights, fp32 on the CPU.

The jobs run as Hydra's basic launcher runs a multirun: one after another in one process, each
through ``vlmrm_exp.run.run`` (build the model, render the states, score, plot). The encoder
time is the seconds inside the image and text encoders (``CLIPReward._encode_images`` and
``embed_texts``); the wall time is the whole sweep, model builds, rendering and plots included.
With a store the model is built only for an embedding the store lacks, so the warm sweep builds
none. Image forwards and model builds are the jobs' own counters (landscape.json).
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

from benchmarks.common import Row, Size, Stopwatch, compose, median

TITLE = "Embedding store: a prompt search encodes each frame once"
VITB32 = ["rm=clip_vitb32", "rm.pretrained=null", "rm.random_weights=true", "rm.precision=fp32"]
JOB = ["experiment=prompt_search", "task=landscape", "env=cartpole", "device=cpu"]
# experiment=prompt_search's sweeper params: search.goal range(0,4) x search.baseline range(0,3)
GRID = [(goal, baseline) for goal in range(4) for baseline in range(3)]


def _sweep(jobs: list[tuple[int, int]], overrides: list[str], run_dir: Path, store: Path | None) -> dict:
    """Wall seconds and summed counters of one sweep (a job per (goal, baseline) index)."""
    from vlmrm_exp.run import run

    start, counts = time.perf_counter(), {"image_forwards": 0, "model_builds": 0}
    for n, (goal, baseline) in enumerate(jobs):
        job = [*JOB, *overrides, f"search.goal={goal}", f"search.baseline={baseline}"]
        if store is not None:
            job.append(f"rm.embedding_store={store}")
        result = run(compose(job, quiet=["verbose=false"]), run_dir / str(n))
        for key in counts:
            counts[key] += result["rm_stats"][key]
    return {"wall_s": time.perf_counter() - start, **counts}


def _timed(names: tuple[str, ...]) -> tuple[Stopwatch, dict]:
    """One stopwatch around these CLIPReward methods (every instance); the originals, to undo it."""
    from vlmrm_exp.rewards.clip import CLIPReward

    watch, saved = Stopwatch(), {n: getattr(CLIPReward, n) for n in names}
    for name, method in saved.items():
        setattr(CLIPReward, name, watch.wrap(method))
    return watch, saved


def measure(size: Size, work_dir: Path) -> list[Row]:
    if size.big_models:
        overrides, jobs, label = VITB32, GRID, "ViT-B-32 random fp32"
    else:  # numbers meaningless: the schema only
        overrides, jobs, label = ["rm=clip_tiny", "task.points=5"], GRID[:3], "clip_tiny (smoke size)"
    encoders, saved = _timed(("_encode_images", "embed_texts"))
    builds, saved_build = _timed(("_build_model",))  # the weights (random here: drawn from the seed)
    runs = {"off": [], "cold": [], "warm": []}
    try:
        _sweep(jobs[:1], overrides, work_dir / "warmup", None)  # imports, first calls
        for rep in range(size.train_repeats):
            store = work_dir / f"store{rep}"
            for case in runs:  # off, then cold (empty store), then warm (the cold sweep's store)
                encoders.reset(), builds.reset()
                result = _sweep(jobs, overrides, work_dir / f"{case}{rep}", None if case == "off" else store)
                # with a store the model is built inside the first encoder call that misses
                encoder_s = encoders.seconds - (builds.seconds if case != "off" else 0.0)
                runs[case].append({**result, "encoder_s": encoder_s, "build_s": builds.seconds})
                shutil.rmtree(work_dir / f"{case}{rep}", ignore_errors=True)
    finally:
        from vlmrm_exp.rewards.clip import CLIPReward

        for name, method in {**saved, **saved_build}.items():
            setattr(CLIPReward, name, method)

    def med(case: str, key: str) -> float:
        return median([r[key] for r in runs[case]])

    def ratio(key: str, num: str, den: str) -> float:
        return median([a[key] / b[key] for a, b in zip(runs[num], runs[den])])

    counts = {f"{k}_{c}": runs[c][0][k] for k in ("image_forwards", "model_builds") for c in runs}
    case = f"{len(jobs)}-job prompt search, {label}, CartPole"
    return [
        Row(
            case,
            "encoder time, store off / warm",
            ratio("encoder_s", "off", "warm"),
            ">= 5",
            details={
                **{f"encoder_s_{c}": med(c, "encoder_s") for c in runs},
                "off_over_cold": ratio("encoder_s", "off", "cold"),
                **counts,
                "repeats": size.train_repeats,
            },
        ),
        Row(
            case,
            "sweep wall time, store off / warm",
            ratio("wall_s", "off", "warm"),
            ">= 5",
            details={
                **{f"wall_s_{c}": med(c, "wall_s") for c in runs},
                "off_over_cold": ratio("wall_s", "off", "cold"),
                "model_build_s_warm": med("warm", "build_s"),
                "encoder_s_warm": med("warm", "encoder_s"),
                "why": "what the store cannot remove stays per job: composing the config, rendering "
                "the frames (their bytes are the store's keys), the plot; a warm job builds no model",
            },
        ),
    ]
