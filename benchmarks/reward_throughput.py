"""1. Reward throughput inside the pipeline vs the same model's raw forward pass, same batch size.

Inside the pipeline counts what the reward wrapper adds around the model for one vectorized
step: gathering the sub-envs' frames and contexts, the model's own preprocessing (uint8 ->
normalised tensor), the forward pass, the reward formula and the bookkeeping; that is, the
wrapper's ``step_wait`` minus the inner env's ``step_wait`` (env stepping and rendering, which
item 3 measures). The raw side is ``encode_image`` on a pre-made normalised tensor of the same
batch size and precision, back to back (its weights stay in the CPU's caches, which the
pipeline's rendering between steps evicts: the pipeline side carries that cost too). Ratio = raw seconds / pipeline seconds (= pipeline throughput / raw).
``raw_over_hot_score`` separates the two: the same ``score`` on one step's frames back to back.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from benchmarks.common import (
    Row,
    Size,
    build_rm,
    compose,
    median,
    random_actions,
    time_method,
    vitb32_overrides,
)

TITLE = "Reward throughput in the pipeline vs raw forward"
N_ENVS = 8


def pipeline_ratio(
    overrides: list[str], size: Size, work_dir: Path, device: str = "cpu", n_envs: int = N_ENVS
) -> dict:
    """Median raw/pipeline time ratio and the throughputs behind it, CartPole with ``n_envs`` envs."""
    import time

    import numpy as np
    import torch

    from vlmrm_exp.render import make_vec_env
    from vlmrm_exp.rewards.base import RewardBatch
    from vlmrm_exp.wrappers import RewardModelVecEnv

    cfg = compose(["env=cartpole", f"n_envs={n_envs}", f"device={device}", *overrides])
    model, renderer = build_rm(cfg, work_dir)
    vec = make_vec_env(cfg, need_frames=True)
    inner = time_method(vec, "step_wait")
    reward_env = RewardModelVecEnv(vec, model)
    outer = time_method(reward_env, "step_wait")
    score = time_method(model, "score")
    reward_env.reset()
    actions = random_actions(reward_env, size.pipeline_steps)
    x = torch.randn(n_envs, 3, *cfg.env.render_size, device=device)
    autocast = torch.autocast(
        torch.device(device).type, dtype=torch.bfloat16, enabled=cfg.rm.precision == "bf16"
    )

    def raw() -> float:
        start = time.perf_counter()
        with torch.inference_mode(), autocast:
            for _ in range(size.pipeline_steps):
                model.model.encode_image(x)
        if x.is_cuda:
            torch.cuda.synchronize()
        return time.perf_counter() - start

    def pipeline() -> tuple[float, float]:
        for w in (inner, outer, score):
            w.reset()
        for a in actions:
            reward_env.step(a)
        return outer.seconds - inner.seconds, score.seconds

    # The model's own work without the env steps between its calls: one step's real frames scored
    # back to back, in caches as warm as the raw side's. raw / hot is what preprocessing and the
    # reward formula cost; hot / pipeline is refilling the caches the env step evicted.
    _, _, _, infos = vec.step(actions[0])
    step_batch = RewardBatch(
        np.stack([i["frame"] for i in infos]), [i["rm_context"] for i in infos], np.zeros(n_envs, np.float32)
    )

    def hot() -> float:
        start = time.perf_counter()
        for _ in range(size.pipeline_steps):
            model.score(step_batch)
        return time.perf_counter() - start

    raw(), pipeline(), hot()  # warm-up
    ratios, pipe_s, raw_s, score_s, hot_s = [], [], [], [], []
    for _ in range(size.repeats):
        p, s = pipeline()
        r = raw()
        ratios.append(r / p)
        pipe_s.append(p), raw_s.append(r), score_s.append(s), hot_s.append(hot())
    reward_env.close()
    renderer.close()
    frames = size.pipeline_steps * n_envs
    return {
        "ratio": median(ratios),
        "pipeline_img_s": frames / median(pipe_s),
        "raw_img_s": frames / median(raw_s),
        "score_share_of_pipeline": median(score_s) / median(pipe_s),
        "raw_over_hot_score": median(raw_s) / median(hot_s),
    }


def measure(size: Size, work_dir: Path) -> list[Row]:
    # (overrides, step multiplier): clip_tiny's step costs milliseconds, so it takes 10x the steps
    # of ViT-B-32's for a stable median
    cases = {"clip_tiny fp32": (["rm=clip_tiny"], 10)}
    if size.big_models:
        cases["ViT-B-32 fp32"] = (vitb32_overrides(), 1)
        cases["ViT-B-32 bf16"] = ([*vitb32_overrides(), "rm.precision=bf16"], 1)
    rows = []
    for name, (overrides, more) in cases.items():
        r = pipeline_ratio(overrides, replace(size, pipeline_steps=size.pipeline_steps * more), work_dir)
        ratio, hot = r.pop("ratio"), r["raw_over_hot_score"]
        if ratio < 0.9 and hot >= ratio:
            r["why"] = (
                f"score on one step's frames back to back reaches {hot:.2f} of raw (its preprocessing "
                f"and reward formula); {hot:.2f} -> {ratio:.2f} is score running slower in the pipeline, "
                f"where it is {r['score_share_of_pipeline']:.0%} of the time: the env step between its "
                "calls evicts the caches the raw side keeps warm"
            )
        rows.append(
            Row(f"{name}, batch {N_ENVS} (CartPole)", "pipeline / raw throughput", ratio, ">= 0.9", details=r)
        )
    return rows
