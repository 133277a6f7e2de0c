"""What a run's reward means: the one definition that resume and reward tables use.

A reward is fixed by the reward model's config (its constructor arguments, the prompt texts it
interpolates, mode, fallback, log-probabilities, weights, precision), the scoring node (every_k,
fill and the composers' keys), the few-shot examples it is shown, the prompt files, the env (its id, render
size, views and success rule) and the camera it is seen from. All of that is taken as it was
composed, so a new key counts without anyone listing it here, and ``auto`` settings that change
the numbers count as what they resolve to on this machine (``resolved_auto``). Only
``RUNTIME_ONLY`` is left out: keys that change where or how robustly a model runs, or how long
the run is, never what the model answers. The rule errs on the side of refusing: a key a model
does not read (another model's prompt, the other backend's settings) still counts. The members of
rm=ensemble (``rm.members``, composed in by validate()) count as lone runs of them would: their
``auto`` settings resolved, their ``RUNTIME_ONLY`` keys left out.
"""

from __future__ import annotations

from omegaconf import DictConfig, OmegaConf

from vlmrm_exp.device import auto_precision, resolve_device

# The config nodes a reward is made of (a missing optional one, e.g. few_shot of an env without
# examples, counts as null).
REWARD_NODES = ("rm", "scoring", "few_shot", "prompt", "env", "camera")

# Dotted keys that never change a reward: where a calibration was read from (its numbers count),
# devices (what an `auto` precision resolves to on them counts, see resolved_auto), batch sizes,
# caches of downloads and of frame embeddings and where logs, tables and tiny models are written;
# the model card's facts (rm.card, which size the GPU plan); the vLLM client's transport and the
# server's process settings (its dtype, quantization, extra flags and environment may change the
# numbers: they count); the env's run length and how its sub-envs are spread over processes.
RUNTIME_ONLY = (
    "rm.calibration",  # the surrogate's calibration file: the numbers it holds count, resolved into rm
    "rm.device",
    "rm.batch_size",
    "rm.cache_dir",
    "rm.embedding_store",
    "rm.log_answers",
    "scoring.table_dir",
    "rm.tiny_dir",
    "rm.card",
    "rm.transformers.device",
    "rm.transformers.batch_size",
    "rm.vllm.endpoints",
    "rm.vllm.concurrency",
    "rm.vllm.timeout_s",
    "rm.vllm.retries",
    "rm.vllm.backoff_s",
    "rm.vllm.connect_timeout_s",
    "rm.vllm.health_interval_s",
    "rm.vllm.dead_after_s",
    "rm.vllm.wait_s",
    "rm.vllm.api_key",
    "rm.vllm.server.autostart",
    "rm.vllm.server.restarts",
    "rm.vllm.server.executable",
    "rm.vllm.server.host",
    "rm.vllm.server.port",
    "rm.vllm.server.max_model_len",
    "rm.vllm.server.max_num_seqs",
    "rm.vllm.server.gpu_memory_utilization",
    "rm.vllm.server.parallel",
    "rm.vllm.server.prefix_caching",
    "rm.vllm.server.startup_timeout_s",
    "env.total_timesteps",
    "env.n_envs",
    "env.vec_env",
    "env.workers",
)


def reward_identity(cfg: DictConfig) -> dict:
    """Plain, resolved data of every key that changes the run's reward (``REWARD_NODES`` minus
    ``RUNTIME_ONLY``); two configs with equal identities give the same rewards."""
    identity = {}
    for node in REWARD_NODES:
        value = cfg.get(node)
        identity[node] = OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value
    identity["resolved"] = resolved_auto(cfg)
    # rm=ensemble: each member's runtime-only keys go as a lone run's do
    members = [{"rm": m} for m in (identity["rm"] or {}).get("members") or [] if isinstance(m, dict)]
    for key in RUNTIME_ONLY:
        for tree in (identity, *members) if key.startswith("rm.") else (identity,):
            _drop(tree, key)
    return identity


def _drop(tree: dict, key: str) -> None:
    *parents, leaf = key.split(".")
    node = tree
    for part in parents:
        node = node.get(part) if isinstance(node, dict) else None
    if isinstance(node, dict):
        node.pop(leaf, None)


def resolved_auto(cfg: DictConfig) -> dict:
    """What the reward model's ``auto`` numeric settings resolve to here: CLIP's
    ``rm.precision=auto`` (bf16 on CUDA and on CPUs with bf16 units) and the transformers
    backend's ``dtype=auto`` (bf16 on CUDA), and an autostarted vLLM server's tensor-parallel
    size (``parallel=auto`` plans it for the visible GPUs). A resume on another kind of machine is
    refused where they would differ. Declared random weights add the seed they are drawn from, so a
    reward table of one seed's random CLIP is not reused by another seed. rm=ensemble's members
    count each as its own (``rm.members.<i>.precision``)."""
    out = _resolved(cfg.rm, "rm", cfg.seed)
    for i, member in enumerate(cfg.rm.get("members") or []):  # rm=ensemble: each member's own
        if isinstance(member, DictConfig):
            out.update(_resolved(member, f"rm.members.{i}", cfg.seed))
    return out


def _resolved(rm: DictConfig, key: str, seed) -> dict:
    out = {}
    if rm.get("precision") == "auto":
        out[f"{key}.precision"] = auto_precision(
            resolve_device(rm.get("device", "auto")).split(":")[0], quiet=True
        )
    if rm.get("backend") == "transformers" and OmegaConf.select(rm, "transformers.dtype") == "auto":
        device = resolve_device(OmegaConf.select(rm, "transformers.device") or "auto")
        out[f"{key}.transformers.dtype"] = "bfloat16" if device.startswith("cuda") else "float32"
    if rm.get("random_weights"):  # CLIP draws declared random weights from the run's seed
        out["seed"] = seed
    server = OmegaConf.select(rm, "vllm.server")
    if rm.get("backend") == "vllm" and server is not None and server.get("autostart"):
        # Tensor parallelism splits the matmuls, so its size can change a greedy answer; data
        # parallel replicas compute alike. parallel=auto resolves on this machine's GPUs.
        from vlmrm_exp.rewards.vlm.plan import server_layout

        container = OmegaConf.to_container(server, resolve=True)
        card = OmegaConf.to_container(rm.card, resolve=True) if rm.get("card") is not None else None
        out[f"{key}.vllm.server.tensor_parallel"] = server_layout(container, card).tensor
    return out


# The rm keys a frame's image embedding does not depend on: CLIP's text side and the reward
# formula, both applied after the frame is embedded. A prompt or alpha search changes only these,
# so its jobs share one embedding store (rewards/embedding_store.py).
TEXT_SIDE = ("rm.goal", "rm.baseline", "rm.alpha")


def image_identity(identity: dict) -> dict:
    """The part of a reward identity a frame's image embedding depends on: the rm node less
    ``TEXT_SIDE`` (model, weights, precision and every other key, as the identity holds them),
    what its ``auto`` settings resolved to, and the render size. Like the identity it errs on the
    side of counting a key: a key too many costs a recomputation, a key too few a stale embedding."""
    rm = {k: v for k, v in (identity.get("rm") or {}).items() if f"rm.{k}" not in TEXT_SIDE}
    resolved = {k: v for k, v in identity.get("resolved", {}).items() if k.startswith("rm.")}
    return {"rm": rm, "resolved": resolved, "render_size": (identity.get("env") or {}).get("render_size")}


def table_identity(identity: dict) -> dict:
    """The part of a reward identity a reward table depends on: all but the scoring node (how the
    table's rewards become training rewards happens outside it)."""
    return {k: v for k, v in identity.items() if k != "scoring"}


def flatten(data, prefix: str = "") -> dict:
    """``{"rm": {"mode": "absolute"}}`` -> ``{"rm.mode": "absolute"}`` (lists stay values)."""
    if not isinstance(data, dict) or (prefix and not data):
        return {prefix: data}
    out = {}
    for key, value in data.items():
        out.update(flatten(value, f"{prefix}.{key}" if prefix else str(key)))
    return out


def first_difference(saved: dict, now: dict) -> str | None:
    """The first dotted key (in sorted order) whose value differs between two identities."""
    saved, now = flatten(saved), flatten(now)
    for key in sorted(set(saved) | set(now)):
        if saved.get(key, "<absent>") != now.get(key, "<absent>"):
            return key
    return None
