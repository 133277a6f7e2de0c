"""How a reward model will be laid out over the GPUs, and what it will cost, without starting it.

Inputs: the model's facts (``rm.card``: parameters, dtype, layers, KV heads, head size, sliding
window, the image processor; from the model cards, see conf/rm/*.yaml), the GPUs (how many, how
much memory), ``gpu_memory_utilization`` and the request's token count (rewards/vlm/geometry.py).

The layout (``choose_layout``): the smallest tensor-parallel group whose share of the weights,
plus a fixed reserve, fits in the usable memory of a card with room left for the KV cache of one
``max_model_len`` sequence (what ``vllm serve`` itself requires to start), then one data-parallel
replica per group. ``rm.vllm.server.parallel=auto`` applies it when the server starts
(server.py); ``task=plan`` prints it with the cost (analysis/plan.py). A model that fits no
layout is refused in one line that names the quantisation that would fit.

The throughput estimate is a roofline, with its assumptions in ``ASSUMPTIONS`` and printed with it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from vlmrm_exp.errors import ConfigError
from vlmrm_exp.rewards.vlm.geometry import PromptGeometry

GIB = 2**30
DTYPE_BYTES = {"float32": 4, "bfloat16": 2, "float16": 2}
# vLLM --quantization methods the plan can size: bytes a parameter of the language model's linear
# layers (embeddings and the vision tower stay in the checkpoint's dtype). fp8 and bitsandbytes
# quantise the checkpoint's own weights as they load; awq and gptq need a quantised checkpoint.
QUANTIZED_BYTES = {"fp8": 1.0, "bitsandbytes": 0.5, "awq": 0.5, "gptq": 0.5}
IN_FLIGHT = ("fp8", "bitsandbytes")
VLLM_UTILIZATION = 0.9  # vLLM's default gpu_memory_utilization
VLLM_MAX_NUM_SEQS = 256  # vLLM's default max_num_seqs (requests in flight a replica)
# A card's memory beside weights and KV cache: activations of vLLM's profiling pass, CUDA graphs, NCCL.
RESERVE_GIB = 2.0

ASSUMPTIONS = (
    f"a card keeps {RESERVE_GIB:.0f} GiB beside weights and KV cache (activations, CUDA graphs); "
    "prefill and image encoding run at compute_efficiency of the cards' peak bf16 FLOP/s "
    "(2 FLOPs a parameter a token, plus attention over the context); decoding reads the weights and "
    "each request's KV cache once a token at bandwidth_efficiency of peak memory bandwidth; prefill and "
    "decode do not overlap, tensor-parallel communication is free; every answer takes the full "
    "rm.max_tokens; prefix cache on: the few-shot prefix is computed once and only the query is "
    "prefilled (for Gemma-3 in relative mode a bound: vLLM 0.32 reused 59% of that prefix on the CPU "
    "server, tests/test_vllm_integration.py); off: every request prefills and encodes its whole prompt; text tokens are estimated "
    "(geometry.py); JPEG, HTTP and the env's own time are left out"
)
CLIP_ASSUMPTIONS = (
    "the image tower runs at compute_efficiency of one card's peak bf16 FLOP/s (2 FLOPs a parameter "
    "a patch, plus full attention over the patches); preprocessing, the copy to the GPU and the "
    "env's own time are left out; weights stay in the checkpoint's dtype under bf16 autocast"
)


@dataclass(frozen=True)
class GpuSpec:
    """Peak dense bf16 tensor FLOP/s (T) and memory bandwidth (GB/s) of a card, from its datasheet."""

    tflops: float
    bandwidth_gbs: float


# Matched against the device name (longest key first): NVIDIA's datasheets, dense (no sparsity).
GPU_SPECS = {
    "H100 PCIe": GpuSpec(756, 2000),
    "H100": GpuSpec(989, 3350),  # SXM5 (the "H100 80GB HBM3")
    "H200": GpuSpec(989, 4800),
    "A100": GpuSpec(312, 2039),  # 80 GB SXM4
    "A6000": GpuSpec(155, 768),  # RTX A6000 (the study's card, 48 GB)
    "L40S": GpuSpec(362, 864),
    "A10G": GpuSpec(70, 600),
}


def gpu_spec(name: str | None) -> GpuSpec | None:
    """The spec of a device name ("NVIDIA H100 80GB HBM3", "A6000"), or None when unknown."""
    if not name:
        return None
    for key in sorted(GPU_SPECS, key=len, reverse=True):
        if key.lower() in name.lower():
            return GPU_SPECS[key]
    return None


@dataclass(frozen=True)
class Gpus:
    count: int
    memory_gib: float
    name: str | None = None

    def describe(self) -> str:
        return f"{self.count} x {self.memory_gib:.1f} GiB{f' ({self.name})' if self.name else ''}"


@dataclass(frozen=True)
class ModelCard:
    """``rm.card``: the facts of a model the plan needs (see conf/rm/gemma3.yaml for each key)."""

    params_b: float
    dtype: str
    layers: int = 0
    heads: int = 0
    kv_heads: int = 0
    head_dim: int = 0
    sliding_window: int | None = None
    full_attention_every: int = 1
    embedding_params_b: float = 0.0
    vision_params_b: float = 0.0
    vision_layers: int = 0
    vision_width: int = 0
    context: int | None = None
    image: dict = field(default_factory=dict)

    @classmethod
    def of(cls, node: dict | None, rm_name: str = "?") -> ModelCard:
        if not node or node.get("params_b") is None or node.get("dtype") is None:
            raise ConfigError(
                f"rm={rm_name} has no rm.card with params_b and dtype: the plan sizes the model by them "
                "(see conf/rm/gemma3.yaml), or set rm.vllm.server.parallel={tensor: T, data: D}"
            )
        allowed = set(cls.__dataclass_fields__)
        unknown = sorted(set(node) - allowed)
        if unknown:
            raise ConfigError(f"rm.card.{unknown[0]}: no such fact; allowed: {', '.join(sorted(allowed))}")
        if node["dtype"] not in DTYPE_BYTES:
            raise ConfigError(f"rm.card.dtype={node['dtype']!r}: allowed values are {', '.join(DTYPE_BYTES)}")
        return cls(**{k: v for k, v in node.items() if v is not None})

    @property
    def full_layers(self) -> int:
        """Layers that attend to the whole context (the others to ``sliding_window`` tokens)."""
        return self.layers if not self.sliding_window else self.layers // self.full_attention_every

    @property
    def is_language_model(self) -> bool:
        return self.layers > 0


def weight_bytes(card: ModelCard, dtype: str, quantization: str | None) -> float:
    """Bytes of all weights in ``dtype`` (the served dtype), the language model's linear layers
    at ``quantization``'s size when set."""
    base = DTYPE_BYTES[dtype]
    if not quantization:
        return card.params_b * 1e9 * base
    kept = card.embedding_params_b + card.vision_params_b
    return ((card.params_b - kept) * QUANTIZED_BYTES[quantization] + kept * base) * 1e9


def kv_bytes(card: ModelCard, dtype: str, tokens: int, tensor: int = 1) -> float:
    """KV cache of one sequence of ``tokens`` over a replica of ``tensor`` cards (KV heads are split
    over the cards, or repeated where the cards outnumber them; sliding layers keep the window)."""
    per_layer_token = 2 * max(card.kv_heads, tensor) * card.head_dim * DTYPE_BYTES[dtype]
    sliding = card.layers - card.full_layers
    window = min(tokens, card.sliding_window or tokens)
    return per_layer_token * (card.full_layers * tokens + sliding * window)


@dataclass(frozen=True)
class Layout:
    tensor: int
    data: int
    weights_gib: float = 0.0  # a card's share (0: not planned, set by hand)
    usable_gib: float = 0.0  # a card's memory at gpu_memory_utilization
    kv_gib: float = 0.0  # a card's KV cache budget

    @property
    def flags(self) -> list[str]:
        """The ``vllm serve`` flags of this layout (none for 1 x 1)."""
        out = []
        if self.tensor > 1:
            out += ["--tensor-parallel-size", str(self.tensor)]
        if self.data > 1:
            out += ["--data-parallel-size", str(self.data)]
        return out

    def describe(self) -> str:
        return f"tensor {self.tensor} x data {self.data}"


def sized_layout(card, gpus, tensor, dtype, quantization, utilization) -> Layout:
    """``tensor`` x (the rest) on ``gpus``, with a card's weights, usable memory and KV budget."""
    usable = gpus.memory_gib * utilization
    weights = weight_bytes(card, dtype, quantization) / GIB / tensor
    return Layout(tensor, max(1, gpus.count // tensor), weights, usable, usable - weights - RESERVE_GIB)


def _fit(card, gpus, dtype, quantization, utilization, max_model_len) -> tuple[Layout | None, str]:
    """The smallest tensor-parallel group that fits, and why the next smaller one did not."""
    why = ""
    sizes = [
        t for t in range(1, gpus.count + 1) if gpus.count % t == 0 and (not card.heads or card.heads % t == 0)
    ]
    for tensor in sizes:
        layout = sized_layout(card, gpus, tensor, dtype, quantization, utilization)
        need = kv_bytes(card, dtype, max_model_len, tensor) / GIB / tensor if card.is_language_model else 0.0
        if layout.kv_gib >= need:
            return layout, why
        why = (
            f"tensor {tensor}: {layout.weights_gib:.1f} GiB of weights + {RESERVE_GIB:.0f} GiB reserve + "
            f"{need:.1f} GiB for one {max_model_len}-token sequence > {layout.usable_gib:.1f} GiB usable a card"
        )
    return None, why


def choose_layout(
    card: ModelCard,
    gpus: Gpus,
    *,
    dtype: str | None = None,
    quantization: str | None = None,
    utilization: float | None = None,
    max_model_len: int | None = None,
) -> Layout:
    """Tensor x data parallel for ``card`` on ``gpus``; ConfigError (one line) when nothing fits,
    naming the quantisation that would."""
    dtype = dtype or card.dtype
    utilization = float(utilization or VLLM_UTILIZATION)
    max_model_len = int(max_model_len or card.context or 0)
    if quantization and quantization not in QUANTIZED_BYTES:
        raise ConfigError(
            f"rm.vllm.server.quantization={quantization}: the plan sizes {', '.join(QUANTIZED_BYTES)}; "
            "for another method set rm.vllm.server.parallel={tensor: T, data: D}"
        )
    layout, why = _fit(card, gpus, dtype, quantization, utilization, max_model_len)
    if layout is not None:
        return layout
    weights = weight_bytes(card, dtype, quantization) / GIB
    what = f"{card.params_b:g} B params in {dtype}{f' ({quantization})' if quantization else ''}"
    head = (
        f"{what} = {weights:.1f} GiB of weights fit on no layout of {gpus.describe()} GPUs at "
        f"gpu_memory_utilization {utilization:.2f} ({why})"
    )
    for option in [q for q in IN_FLIGHT + ("awq",) if q != quantization]:
        if QUANTIZED_BYTES[option] >= QUANTIZED_BYTES.get(quantization or "", 9):
            continue  # no smaller than what was refused
        fit, _ = _fit(card, gpus, dtype, option, utilization, max_model_len)
        if fit is not None:
            note = "" if option in IN_FLIGHT else " with an AWQ checkpoint as rm.model"
            raise ConfigError(
                f"{head}; rm.vllm.server.quantization={option}{note} would fit: {fit.describe()}, "
                f"{fit.weights_gib:.1f} GiB of weights a card"
            )
    raise ConfigError(f"{head}; not even 4-bit weights fit: more GPUs or larger ones are needed")


@dataclass(frozen=True)
class Efficiency:
    compute: float = 0.4
    bandwidth: float = 0.7


def prefill_flops(card: ModelCard, new_tokens: int, start: int) -> float:
    """FLOPs of ``new_tokens`` tokens after ``start`` tokens already in the cache."""
    linear = 2 * (card.params_b - card.vision_params_b - card.embedding_params_b) * 1e9 * new_tokens
    mean_context = start + new_tokens / 2
    attended = card.full_layers * mean_context + (card.layers - card.full_layers) * min(
        mean_context, card.sliding_window or mean_context
    )
    return linear + 4 * card.heads * card.head_dim * new_tokens * attended


def vision_flops(card: ModelCard, patches: int) -> float:
    """FLOPs of one image through the vision tower (its linear layers and full attention)."""
    return 2 * card.vision_params_b * 1e9 * patches + 4 * card.vision_layers * card.vision_width * patches**2


@dataclass(frozen=True)
class Estimate:
    frames_s: float
    step_s: float
    prefill_s: float
    vision_s: float
    decode_s: float
    in_flight: int  # requests a replica holds at once (KV cache, max_num_seqs)
    waves: int  # rounds a replica needs for its share of a step's requests

    def as_dict(self) -> dict:
        return {k: round(v, 4) if isinstance(v, float) else v for k, v in self.__dict__.items()}


def in_flight(
    card, layout, dtype, geometry: PromptGeometry, prefix_cache: bool, max_num_seqs: int | None
) -> int:
    """Requests a replica's KV cache holds at once (at most max_num_seqs)."""
    budget = layout.kv_gib * layout.tensor * GIB
    if prefix_cache:  # the prefix once, then each request's query and answer
        budget -= kv_bytes(card, dtype, geometry.prefix_tokens, layout.tensor)
        own = kv_bytes(card, dtype, geometry.query_tokens + geometry.output_tokens, layout.tensor)
    else:
        own = kv_bytes(card, dtype, geometry.prompt_tokens + geometry.output_tokens, layout.tensor)
    return max(0, min(int(budget // own), int(max_num_seqs or VLLM_MAX_NUM_SEQS)))


def estimate(
    card: ModelCard,
    layout: Layout,
    spec: GpuSpec,
    geometry: PromptGeometry,
    requests: int,
    *,
    prefix_cache: bool,
    dtype: str | None = None,
    quantization: str | None = None,
    max_num_seqs: int | None = None,
    efficiency: Efficiency | None = None,
) -> Estimate:
    """Frames/s of a VLM served in ``layout`` when each step sends ``requests`` (one per env)."""
    dtype, efficiency = dtype or card.dtype, efficiency or Efficiency()
    per_replica = math.ceil(requests / layout.data)
    compute = layout.tensor * spec.tflops * 1e12 * efficiency.compute
    bandwidth = layout.tensor * spec.bandwidth_gbs * 1e9 * efficiency.bandwidth
    new, start, images = (
        (geometry.query_tokens, geometry.prefix_tokens, geometry.query_images)
        if prefix_cache
        else (geometry.prompt_tokens, 0, geometry.images)
    )
    prefill = per_replica * prefill_flops(card, new, start) / compute
    vision = per_replica * images * vision_flops(card, geometry.patches_per_image) / compute
    held = in_flight(card, layout, dtype, geometry, prefix_cache, max_num_seqs)
    if held == 0:
        raise ConfigError(
            f"one request of ~{geometry.prompt_tokens} tokens does not fit the KV cache of "
            f"{layout.kv_gib * layout.tensor:.1f} GiB a replica"
        )
    waves = math.ceil(per_replica / held)
    batch = min(per_replica, held)
    step_bytes = layout.weights_gib * layout.tensor * GIB + batch * kv_bytes(
        card, dtype, geometry.prompt_tokens, layout.tensor
    )
    decode = waves * geometry.output_tokens * step_bytes / bandwidth
    step = prefill + vision + decode
    return Estimate(requests / step, step, prefill, vision, decode, held, waves)


def clip_images_s(
    card: ModelCard, spec: GpuSpec, patches: int, efficiency: Efficiency | None = None
) -> float:
    """Images/s of a CLIP image tower on one card (compute-bound)."""
    return spec.tflops * 1e12 * (efficiency or Efficiency()).compute / vision_flops(card, patches)


# ---- from the run's config ----------------------------------------------------------------


def served_dtype(server_dtype: str | None, card: ModelCard) -> str:
    """What ``vllm serve --dtype`` serves: auto = the checkpoint's (float32 ones in bfloat16, as vLLM does)."""
    if server_dtype and server_dtype != "auto":
        if server_dtype not in DTYPE_BYTES:
            raise ConfigError(
                f"rm.vllm.server.dtype={server_dtype!r}: allowed: auto, {', '.join(DTYPE_BYTES)}"
            )
        return server_dtype
    return "bfloat16" if card.dtype == "float32" else card.dtype


def explicit_layout(parallel) -> Layout | None:
    """``rm.vllm.server.parallel`` set by hand (``{tensor: T, data: D}``) as a Layout; None for auto."""
    if parallel == "auto":
        return None
    if isinstance(parallel, dict) and set(parallel) <= {"tensor", "data"}:
        sizes = {k: parallel.get(k, 1) for k in ("tensor", "data")}
        if all(isinstance(v, int) and not isinstance(v, bool) and v >= 1 for v in sizes.values()):
            return Layout(sizes["tensor"], sizes["data"])
    raise ConfigError(
        f"rm.vllm.server.parallel={parallel!r}: allowed: auto, or {{tensor: T, data: D}} with integers >= 1"
    )


def server_layout(server: dict, card: dict | None, gpus: Gpus | None = None, rm_name: str = "?") -> Layout:
    """The layout ``vllm serve`` starts with: ``rm.vllm.server.parallel`` as set, or (auto) the plan
    for ``card`` on ``gpus`` (None: the visible ones). Without GPUs: 1 x 1; without a card: one
    replica per GPU (tensor 1), as before the plan existed."""
    from vlmrm_exp.device import gpu_inventory

    layout = explicit_layout(server.get("parallel", "auto"))
    if gpus is None:
        count, memory, name = gpu_inventory()
        if layout is not None or not count:
            return layout or Layout(1, 1)
        if not card or memory is None:  # nothing to size by: the old rule
            return Layout(1, count)
        gpus = Gpus(count, memory, name)
    model = ModelCard.of(card, rm_name)
    dtype = served_dtype(server.get("dtype"), model)
    quantization = server.get("quantization")
    utilization = float(server.get("gpu_memory_utilization") or VLLM_UTILIZATION)
    if layout is not None:  # by hand: its memory, as planned, unchecked (vllm serve says if it fails)
        if quantization and quantization not in QUANTIZED_BYTES:
            return layout  # a method the plan cannot size passes through
        sized = sized_layout(model, gpus, layout.tensor, dtype, quantization, utilization)
        return Layout(layout.tensor, layout.data, sized.weights_gib, sized.usable_gib, sized.kv_gib)
    return choose_layout(
        model,
        gpus,
        dtype=dtype,
        quantization=quantization,
        utilization=utilization,
        max_model_len=server.get("max_model_len"),
    )


def image_rule_of(rm: dict):
    """The image rule of the rm's processor: the tiny model's (rm.tiny, rm.tiny_processor) or
    the card's (rm.card.image); None when neither says."""
    from vlmrm_exp.rewards.vlm.geometry import image_rule, tiny_rule

    if rm.get("tiny"):
        return tiny_rule(rm["tiny"], rm.get("tiny_processor", "small") == "real")
    image = (rm.get("card") or {}).get("image")
    return image_rule(image) if image else None


def request_geometry(rm: dict, few_shot: dict | None, env: dict) -> PromptGeometry | None:
    """One request's geometry for the resolved ``rm``, ``few_shot`` and ``env`` nodes of a VLM
    run (None when its image processor is unknown)."""
    from vlmrm_exp.rewards.vlm.geometry import conversation_geometry
    from vlmrm_exp.rewards.vlm.modes import Absolute
    from vlmrm_exp.rewards.vlm.prompting import Conversation

    rule = image_rule_of(rm)
    if rule is None:
        return None
    conversation = Conversation(
        rm.get("prompt") or {}, rm.get("mode", Absolute.name), few_shot or {}, env["name"]
    )
    answer = conversation.max_tokens or rm.get("max_tokens", 8)  # prompt.style=verbatim's own limit
    return conversation_geometry(conversation, rule, tuple(env["render_size"]), answer)


def prompt_limit(rm: dict) -> tuple[int | None, str]:
    """(the longest sequence the model will take, the key that sets it): the autostarted vLLM
    server's max_model_len (null: the card's context), else the model's context."""
    server = (rm.get("vllm") or {}).get("server") or {}
    if rm.get("backend") == "vllm" and server.get("autostart") and server.get("max_model_len"):
        return int(server["max_model_len"]), "rm.vllm.server.max_model_len"
    context = (rm.get("card") or {}).get("context")
    return (int(context), "rm.card.context") if context else (None, "")


def check_prompt_fits(rm: dict, few_shot: dict | None, env: dict) -> PromptGeometry | None:
    """ConfigError with the numbers when a request (prompt + answer) is longer than the model
    will take: found at validation, not as a failed request in every step of a run."""
    geometry = request_geometry(rm, few_shot, env)
    limit, key = prompt_limit(rm)
    if geometry is None or limit is None:
        return geometry
    need = geometry.prompt_tokens + geometry.output_tokens
    if need > limit:
        shots = geometry.prefix_images // max(1, geometry.query_images)
        raise ConfigError(
            f"{key}={limit}: a request of rm={rm.get('name')} on env={env['name']} with {shots} few-shot "
            f"examples needs ~{need} tokens ({geometry.describe()}); raise {key} or use fewer examples"
        )
    return geometry
