"""6. The vLLM client (``VLLMBackend``) against the CPU vLLM server with the tiny random Qwen2-VL.

Throughput, like for like, at concurrency 32 and 128 (one row each): requests/s of our client
(the pipeline's way: one ``generate`` call per vectorized step of 32 or 128 envs, each with its
own rendered 224x224 CartPole frame; JPEG encoding is inside the timing, as in training) vs the
server's capacity as vLLM's own benchmark tool measures it (``vllm bench serve``, chat endpoint,
random multimodal dataset, one 224x224 image, the same text length, ``--max-concurrency`` 32 or
128), on the same server (started with ``--max-num-seqs 128``, so that all 128 run at once).

Both sides generate the same tokens: every request asks for ``OUTPUT_TOKENS`` and ignores EOS
(the bench's ``--ignore-eos``; our client sends vLLM's ``ignore_eos: true`` through
``VLLMBackend(extra_body=...)``, which only this benchmark sets; no regex on either side), and
the row shows the mean tokens each side got back (``usage.completion_tokens``; the bench's
total_output_tokens / completed). The tiny random model, greedy, happens to answer four newlines
without it too (finish_reason "length", 0 characters once stripped, so its answers look empty);
``ignore_eos`` on both sides makes equal lengths a guarantee, not a property of random weights.
Each side warms up first (ours: one step of other frames; the bench: its first prompt,
``concurrency`` times), and each measurement has prompts of its own (other frames, another bench
seed), so the server's prefix cache holds none of ours and only the bench's first.
``size.repeats`` pairs, interleaved (who goes first alternates); ratio = the median of
ours / vLLM's [>= 0.9].

What still differs (checked once by hand on 2 shared cores): the prompts are equally long (116
prompt tokens a request on both sides); the bench streams its answers; its images are random
noise, which the server takes longer over than CartPole frames (our client sending such images
instead: ~25 vs ~32 requests/s, bench ~23); it encodes them before its timing starts, ours inside
it (~3 ms a request, before a step's first request goes out); ours waits for a step's last
answer before the next step starts, as the pipeline does, while the bench keeps every slot busy.

Prefix cache: time per request with 8 few-shot images (the CartPole examples, rendered by the
run's renderer) in front of the query, servers started with prefix caching on vs off.
Skips with the reason when .venv-vllm (scripts/setup_vllm_cpu.sh) is absent.
"""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import numpy as np

from benchmarks.common import REPO_ROOT, Row, Size, Skip, compose, median

TITLE = "vLLM client vs vLLM's own benchmark; few-shot prefix cache"
VLLM = REPO_ROOT / ".venv-vllm" / "bin" / "vllm"
CONCURRENCY = 32  # the few-shot latency's batch
THROUGHPUT_CONCURRENCY = (32, 128)
OUTPUT_TOKENS = 4
FEW_SHOT = 8
SERVER_ENV = {"VLLM_CPU_KVCACHE_SPACE": 2, "VLLM_CPU_OMP_THREADS_BIND": "auto", "HF_HUB_OFFLINE": 1}
# ~60 tokens of text with the image: a short prompt, as the tiny model's vocabulary spells it
QUERY = (
    "You are a reward model for reinforcement learning. Keep the pole balanced upright and the cart "
    "centered. Answer with the reward only: a number from 0 to 1. Reward for this frame:"
)


def _server(model_dir: str, prefix_caching: bool, work_dir: Path):
    from vlmrm_exp.rewards.vlm.server import VLLMServer

    return VLLMServer(
        model_dir,
        images_per_prompt=FEW_SHOT + 1,
        log_dir=work_dir,
        port=None,
        dtype="float32",
        max_model_len=4096,
        max_num_seqs=max(THROUGHPUT_CONCURRENCY),
        prefix_caching=prefix_caching,
        env=SERVER_ENV,
        extra_flags=["--enforce-eager"],
        startup_timeout_s=300,
    ).start()


def _client(model_dir: str, url: str, concurrency: int = CONCURRENCY, extra_body: dict | None = None):
    from vlmrm_exp.rewards.vlm.vllm_backend import VLLMBackend

    return VLLMBackend(
        model_dir,
        max_images=FEW_SHOT + 1,
        endpoints=[url],
        concurrency=concurrency,
        extra_body=extra_body,
    )


def _frames(renderer, n: int, seed: int = 0) -> np.ndarray:
    """Distinct rendered CartPole frames, as training sends them (the client caches image encodings
    by content, and JPEG encoding of rendered scenes costs what it costs in training, not noise's)."""
    rng = np.random.default_rng(seed)
    return renderer(
        [
            {"cart_position": float(x), "pole_angle": float(a)}
            for x, a in zip(rng.uniform(-2, 2, n), rng.uniform(-0.2, 0.2, n))
        ]
    )


def client_throughput(backend, renderer, n: int, concurrency: int, seed: int) -> dict:
    """Requests/s of ``n`` requests, ``concurrency`` per ``generate`` call, after a warm-up call on
    other frames (no timed prompt is in the image cache or the server's prefix cache). No regex:
    the bench's requests have none either."""
    from vlmrm_exp.rewards.vlm.backend import VLMRequest

    frames = _frames(renderer, n + concurrency, seed=seed)
    requests = [
        VLMRequest(
            [{"role": "user", "content": [{"type": "image", "image": f}, {"type": "text", "text": QUERY}]}],
            max_tokens=OUTPUT_TOKENS,
        )
        for f in frames
    ]
    backend.generate(requests[n:])  # warm-up
    start = time.perf_counter()
    answers = []
    for i in range(0, n, concurrency):  # one generate per vectorized step, as the pipeline calls it
        answers += backend.generate(requests[i : min(i + concurrency, n)])
    seconds = time.perf_counter() - start
    tokens = [a.output_tokens for a in answers if a.error is None]
    return {
        "req_s": n / seconds,
        "errors": sum(a.error is not None for a in answers),
        "output_tokens_mean": float(np.mean(tokens)) if tokens and None not in tokens else None,
    }


def vllm_bench(
    model_dir: str, url: str, n: int, input_tokens: int, concurrency: int, seed: int, work_dir: Path
) -> dict:
    base = url[: -len("/v1")]
    cmd = [
        str(VLLM),
        "bench",
        "serve",
        "--backend",
        "openai-chat",
        "--base-url",
        base,
        "--endpoint",
        "/v1/chat/completions",
        "--model",
        model_dir,
        "--tokenizer",
        model_dir,
        "--dataset-name",
        "random-mm",
        "--random-input-len",
        str(input_tokens),
        "--random-output-len",
        str(OUTPUT_TOKENS),
        "--random-mm-base-items-per-request",
        "1",
        "--random-mm-limit-mm-per-prompt",
        '{"image": 1, "video": 0}',
        "--random-mm-bucket-config",
        "{(224, 224, 1): 1.0}",
        "--num-prompts",
        str(n),
        "--max-concurrency",
        str(concurrency),
        "--ignore-eos",
        "--num-warmups",
        str(concurrency),
        "--save-result",
        "--result-dir",
        str(work_dir),
        "--result-filename",
        "vllm_bench.json",
        "--disable-tqdm",
        "--seed",
        str(seed),
    ]
    path = work_dir / "vllm_bench.json"
    path.unlink(missing_ok=True)  # a previous measurement's result is not this one's
    out = subprocess.run(
        cmd,
        check=False,
        capture_output=True,
        text=True,
        env={"HF_HUB_OFFLINE": "1", "PATH": "/usr/bin:/bin"},
        timeout=600,
    )
    if out.returncode != 0 or not path.is_file():
        tail = (out.stderr or out.stdout).strip().splitlines()[-3:]
        raise RuntimeError(f"vllm bench serve failed ({out.returncode}): {' | '.join(tail)}")
    result = json.loads(path.read_text())
    completed = result.get("completed") or 0
    return {
        "req_s": float(result["request_throughput"]),
        "completed": completed,
        "failed": result.get("failed"),
        "output_tokens_mean": result.get("total_output_tokens", 0) / completed if completed else None,
    }


def few_shot_latency(backend, renderer, n: int) -> dict:
    """Seconds per request, one at a time and 32 at once, with the 8-example prefix."""
    from omegaconf import OmegaConf

    from vlmrm_exp.rewards.vlm.backend import VLMRequest
    from vlmrm_exp.rewards.vlm.prompting import Conversation

    cfg = renderer.cfg
    few_shot = OmegaConf.to_container(cfg.few_shot, resolve=True)
    few_shot["examples"] = few_shot["examples"][:FEW_SHOT]
    conv = Conversation(
        OmegaConf.to_container(cfg.prompt.vlm, resolve=True), "absolute", few_shot, "cartpole"
    )
    conv.render_examples(renderer)
    frames = _frames(renderer, n, seed=1)
    requests = [VLMRequest(conv.request([f]), regex=conv.regex, max_tokens=8) for f in frames]
    backend.generate(requests[:2])  # warm-up (and, with caching on, the prefix enters the cache)
    start = time.perf_counter()
    for r in requests[: max(4, n // 8)]:
        backend.generate([r])
    single = (time.perf_counter() - start) / max(4, n // 8)
    start = time.perf_counter()
    for i in range(0, n, CONCURRENCY):
        backend.generate(requests[i : i + CONCURRENCY])
    batched = (time.perf_counter() - start) / n
    return {"single_s": single, "batched_s": batched}


def throughput_row(
    model_dir: str, url: str, renderer, size: Size, concurrency: int, input_tokens: int, work_dir: Path
) -> Row:
    """Our client and ``vllm bench serve`` at ``concurrency``, both ignoring EOS (the same tokens each),
    ``size.repeats`` times interleaved (who goes first alternates); the median ratio."""
    n = max(size.vllm_prompts, 2 * concurrency)  # at least two timed steps besides the warm-up
    backend = _client(model_dir, url, concurrency, extra_body={"ignore_eos": True})
    ours, theirs = [], []
    try:
        for rep in range(size.repeats):
            seed = 1000 * concurrency + rep  # prompts of this measurement's own (the few-shot rows: seed 1)
            for side in ("client", "bench") if rep % 2 == 0 else ("bench", "client"):
                if side == "client":
                    ours.append(client_throughput(backend, renderer, n, concurrency, seed))
                else:
                    theirs.append(vllm_bench(model_dir, url, n, input_tokens, concurrency, seed, work_dir))
    finally:
        backend.close()
    ratios = [o["req_s"] / t["req_s"] for o, t in zip(ours, theirs)]

    def tokens(side: list[dict]) -> float | None:
        means = [m["output_tokens_mean"] for m in side]
        return None if None in means else float(np.mean(means))

    return Row(
        f"tiny Qwen2-VL, 1 image 224x224, concurrency {concurrency}, "
        f"both ignore EOS, {OUTPUT_TOKENS} tokens each",
        "client / vllm bench serve req/s (like for like)",
        median(ratios),
        ">= 0.9",
        details={
            "client_req_s": median(o["req_s"] for o in ours),
            "vllm_bench_req_s": median(t["req_s"] for t in theirs),
            "ratios": [round(r, 3) for r in ratios],
            "prompts": n,
            "client_errors": sum(o["errors"] for o in ours),
            "bench_failed": sum(t["failed"] or 0 for t in theirs),
            "text_tokens": input_tokens,
            "max_tokens": OUTPUT_TOKENS,
            "client_output_tokens_mean": tokens(ours),
            "bench_output_tokens_mean": tokens(theirs),
        },
    )


def measure(size: Size, work_dir: Path) -> list[Row]:
    if not VLLM.is_file():
        raise Skip(f"{VLLM.relative_to(REPO_ROOT)} is absent: run scripts/setup_vllm_cpu.sh (make vllm-cpu)")
    from transformers import AutoTokenizer

    from vlmrm_exp.render import StateRenderer
    from vlmrm_exp.rewards.vlm import tiny

    model_dir = tiny.build("qwen2_vl", work_dir / "models")
    input_tokens = len(AutoTokenizer.from_pretrained(model_dir)(QUERY)["input_ids"])
    renderer = StateRenderer(compose(["env=cartpole", "rm=vlm_tiny", "few_shot=cartpole"]))
    latency, rows = {}, []
    for caching in (True, False):
        server = _server(model_dir, caching, work_dir)
        backend = None
        try:
            if caching:
                for concurrency in THROUGHPUT_CONCURRENCY:
                    rows.append(
                        throughput_row(
                            model_dir, server.url, renderer, size, concurrency, input_tokens, work_dir
                        )
                    )
            backend = _client(model_dir, server.url)
            latency[caching] = few_shot_latency(backend, renderer, size.vllm_prompts)
        finally:
            if backend is not None:
                backend.close()
            server.close()
    renderer.close()
    for mode in ("single", "batched"):
        on, off = latency[True][f"{mode}_s"], latency[False][f"{mode}_s"]
        rows.append(
            Row(
                f"{FEW_SHOT} few-shot images + query, {'1 at a time' if mode == 'single' else '32 at once'}",
                "time per request, cache off / on",
                off / on,
                None,
                details={"cache_on_ms": on * 1000, "cache_off_ms": off * 1000},
            )
        )
    return rows
