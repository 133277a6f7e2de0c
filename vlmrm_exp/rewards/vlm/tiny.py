"""Tiny RANDOM-WEIGHT vision-language models, built offline in seconds (under 5 MB each).

They exercise every piece of real code a full model does (the family's processor, chat template,
image tokens, batched generation, a vLLM server) and answer nonsense: they exist for tests,
plumbing and speed measurements, never for results. Each model dir says so three times: a
README.md, ``"random_weights": true`` in config.json, and its name (``tiny-random-<family>``).

    from vlmrm_exp.rewards.vlm.tiny import build
    path = build("qwen2_vl", "/tmp/models")     # -> /tmp/models/tiny-random-qwen2_vl (idempotent)

Families: ``qwen2_vl`` (dims a CPU vLLM server accepts: hidden 128, 4 heads of 32, 2 KV heads,
2 layers, vocab 2048, vision width 64), ``qwen25_vl`` (same dims) and ``gemma3``. The image
processors (``processor="small"``, the default) downscale frames so an image costs 16 tokens,
which keeps 16-shot prompts short. ``processor="real"`` builds them with the released family's
processor settings instead (geometry.py: Gemma-3 896 px and 256 tokens an image; Qwen2.5-VL's
3136..12845056-pixel limits, 64 tokens for a 224x224 frame), into ``tiny-random-<family>-real``,
so prompts reach the real token counts; only the tiny vision tower differs (Gemma-3's patches are
56 px there, one per soft token, instead of SigLIP's 14 px pooled 4x4: the same 256 tokens).
"""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

from vlmrm_exp.errors import ConfigError
from vlmrm_exp.rewards.vlm.geometry import tiny_rule

MARKER = "random_weights.json"  # written last: its presence means the build finished
# Raised when what a build writes changes (2: Gemma-3 in the released weight layout): a model dir
# of another format is built again instead of reused.
BUILD_FORMAT = 2
VOCAB_SIZE = 2048
TEXT = {
    "hidden_size": 128,
    "intermediate_size": 256,
    "num_hidden_layers": 2,
    "num_attention_heads": 4,
    "num_key_value_heads": 2,
    "max_position_embeddings": 8192,
    "vocab_size": VOCAB_SIZE,
}

README = """# {name}: RANDOM WEIGHTS

A tiny {family} model with random weights, built offline by `vlmrm_exp.rewards.vlm.tiny`.
It answers nonsense. It exists for tests, plumbing and speed measurements only; never report
results obtained with it.
"""

QWEN_SPECIALS = [
    "<|endoftext|>",
    "<|im_start|>",
    "<|im_end|>",
    "<|vision_start|>",
    "<|vision_end|>",
    "<|image_pad|>",
    "<|video_pad|>",
]
# Accepts both image part spellings ("image" as transformers writes it, "image_url" as vLLM may).
QWEN_TEMPLATE = (
    "{% for message in messages %}<|im_start|>{{ message['role'] }}\n"
    "{% if message['content'] is string %}{{ message['content'] }}{% else %}"
    "{% for part in message['content'] %}"
    "{% if part['type'] in ['image', 'image_url'] %}<|vision_start|><|image_pad|><|vision_end|>"
    "{% elif part['type'] == 'text' %}{{ part['text'] }}{% endif %}{% endfor %}{% endif %}<|im_end|>\n"
    "{% endfor %}{% if add_generation_prompt %}<|im_start|>assistant\n{% endif %}"
)

GEMMA_SPECIALS = [
    "<pad>",
    "<eos>",
    "<bos>",
    "<unk>",
    "<start_of_turn>",
    "<end_of_turn>",
    "<start_of_image>",
    "<end_of_image>",
    "<image_soft_token>",
]
GEMMA_TEMPLATE = (
    "{{ bos_token }}{% for message in messages %}"
    "<start_of_turn>{{ 'model' if message['role'] == 'assistant' else 'user' }}\n"
    "{% if message['content'] is string %}{{ message['content'] }}{% else %}"
    "{% for part in message['content'] %}"
    "{% if part['type'] in ['image', 'image_url'] %}<start_of_image>"
    "{% elif part['type'] == 'text' %}{{ part['text'] }}{% endif %}{% endfor %}{% endif %}<end_of_turn>\n"
    "{% endfor %}{% if add_generation_prompt %}<start_of_turn>model\n{% endif %}"
)


def _corpus() -> list[str]:
    """A few hundred sentences in the prompts' vocabulary, with numbers (deterministic)."""
    words = [
        "the",
        "pole",
        "cart",
        "robot",
        "arm",
        "gripper",
        "red",
        "target",
        "sphere",
        "pendulum",
        "taxi",
        "passenger",
        "grid",
        "agent",
        "goal",
        "reward",
        "image",
        "frame",
        "progress",
        "regression",
        "change",
        "distance",
        "pixels",
        "balanced",
        "upright",
        "left",
        "right",
        "up",
        "down",
        "centre",
        "screen",
        "example",
        "answer",
        "number",
        "between",
        "and",
        "of",
        "to",
        "is",
        "a",
        "in",
        "with",
        "on",
    ]
    out = []
    for i in range(400):
        w = [words[(i * k + k * k) % len(words)] for k in range(1, 9)]
        out.append(f"{' '.join(w)} {i % 100} {-(i % 57)} {i / 37:.2f} {(i * 7) % 11}.")
    return out


def _tokenizer(specials: list[str], named: dict[str, str], template: str, newlines: bool = False):
    """A byte-level BPE trained here, digits split one per token like the real families.
    ``newlines``: runs of 1-4 newlines are tokens of their own, as in Gemma's vocabulary (vLLM's
    Gemma-3 processor looks them up by their text)."""
    from tokenizers import AddedToken, Tokenizer, decoders, models, pre_tokenizers, trainers
    from transformers import PreTrainedTokenizerFast

    tok = Tokenizer(models.BPE())
    tok.pre_tokenizer = pre_tokenizers.Sequence(
        [pre_tokenizers.Digits(individual_digits=True), pre_tokenizers.ByteLevel(add_prefix_space=False)]
    )
    tok.decoder = decoders.ByteLevel()
    trainer = trainers.BpeTrainer(
        vocab_size=VOCAB_SIZE,
        special_tokens=specials,
        initial_alphabet=pre_tokenizers.ByteLevel.alphabet(),
        show_progress=False,
    )
    tok.train_from_iterator(_corpus(), trainer)
    if newlines:
        tok.add_tokens([AddedToken("\n" * k, normalized=False, special=False) for k in (4, 3, 2, 1)])
    return PreTrainedTokenizerFast(tokenizer_object=tok, chat_template=template, **named)


def _save(
    name: str, family: str, out: Path, model, processor, eos_id: int, pad_id: int, started: float
) -> None:
    import torch
    from transformers import GenerationConfig

    model.config.random_weights = True
    model.generation_config = GenerationConfig(eos_token_id=eos_id, pad_token_id=pad_id, do_sample=False)
    model.to(torch.float32).save_pretrained(out)
    processor.save_pretrained(out)
    (out / "README.md").write_text(README.format(name=name, family=family))
    size = sum(f.stat().st_size for f in out.rglob("*") if f.is_file())
    (out / MARKER).write_text(
        json.dumps(
            {
                "random_weights": True,
                "format": BUILD_FORMAT,
                "family": family,
                "bytes": size,
                "build_s": round(time.time() - started, 2),
            }
        )
    )


def _build_qwen(out: Path, family: str, images, real: bool) -> None:
    del real  # the processor alone differs: the vision tower takes any number of patches
    import torch
    from transformers import AutoModelForImageTextToText, Qwen2VLImageProcessor

    started = time.time()
    torch.manual_seed(0)
    named = {
        "eos_token": "<|im_end|>",
        "pad_token": "<|endoftext|>",
        "image_token": "<|image_pad|>",
        "video_token": "<|video_pad|>",
        "vision_start_token": "<|vision_start|>",
        "vision_end_token": "<|vision_end|>",
    }
    tokenizer = _tokenizer(QWEN_SPECIALS, named, QWEN_TEMPLATE)
    ids = {t: tokenizer.convert_tokens_to_ids(t) for t in QWEN_SPECIALS}
    # head_dim 32: the multimodal rope sections must sum to head_dim / 2
    text = dict(
        TEXT,
        rope_parameters={"rope_type": "default", "rope_theta": 10000.0, "mrope_section": [4, 6, 6]},
        bos_token_id=None,
        eos_token_id=ids["<|im_end|>"],
        pad_token_id=ids["<|endoftext|>"],
    )
    common = {
        "image_token_id": ids["<|image_pad|>"],
        "video_token_id": ids["<|video_pad|>"],
        "vision_start_token_id": ids["<|vision_start|>"],
        "vision_end_token_id": ids["<|vision_end|>"],
        "tie_word_embeddings": True,
    }
    # small: 112x112 pixels at most, 8x8 patches of 14, merged 2x2 -> 16 image tokens
    image_processor = Qwen2VLImageProcessor(
        min_pixels=images.min_pixels,
        max_pixels=images.max_pixels,
        patch_size=images.patch,
        merge_size=images.merge,
    )
    config, processor_cls, video_cls = _qwen_config(family, text, common)
    processor = processor_cls(
        image_processor=image_processor,
        tokenizer=tokenizer,
        video_processor=video_cls(),
        chat_template=QWEN_TEMPLATE,
    )
    model = AutoModelForImageTextToText.from_config(config)
    _save(
        f"tiny-random-{family}",
        family,
        out,
        model,
        processor,
        ids["<|im_end|>"],
        ids["<|endoftext|>"],
        started,
    )


def _qwen_config(family: str, text: dict, common: dict):
    """(config, processor class, video processor class) of a tiny qwen2_vl or qwen2_5_vl: the two
    families name their vision tower's sizes differently."""
    if family == "qwen2_vl":
        from transformers import Qwen2VLConfig, Qwen2VLProcessor, Qwen2VLVideoProcessor

        config = Qwen2VLConfig(
            text_config=text,
            vision_config={
                "depth": 2,
                "embed_dim": 64,
                "hidden_size": TEXT["hidden_size"],
                "mlp_ratio": 2,
                "num_heads": 2,
            },
            **common,
        )
        return config, Qwen2VLProcessor, Qwen2VLVideoProcessor
    from transformers import Qwen2_5_VLConfig, Qwen2_5_VLProcessor, Qwen2VLVideoProcessor

    config = Qwen2_5_VLConfig(
        text_config=text,
        vision_config={
            "depth": 2,
            "hidden_size": 64,
            "intermediate_size": 128,
            "num_heads": 2,
            "out_hidden_size": TEXT["hidden_size"],
            "fullatt_block_indexes": [1],
            "window_size": 112,
        },
        **common,
    )
    return config, Qwen2_5_VLProcessor, Qwen2VLVideoProcessor


def _gemma3_parts(images, real: bool, text: dict | None = None, vision: dict | None = None):
    """(config, processor, token ids) of a Gemma-3 with the tiny tokenizer; ``text``/``vision``
    replace the tiny dims (a released model's, for a config-only dir)."""
    from transformers import Gemma3Config, Gemma3ImageProcessor, Gemma3Processor

    named = {
        "bos_token": "<bos>",
        "eos_token": "<eos>",
        "pad_token": "<pad>",
        "unk_token": "<unk>",
        "boi_token": "<start_of_image>",
        "eoi_token": "<end_of_image>",
        "image_token": "<image_soft_token>",
    }
    tokenizer = _tokenizer(GEMMA_SPECIALS, named, GEMMA_TEMPLATE, newlines=True)
    ids = {t: tokenizer.convert_tokens_to_ids(t) for t in GEMMA_SPECIALS}
    tokens_per_image = images.tokens_per_image
    # small: 224 px in 16x16 patches of 14 px pooled 4x4 -> 16 tokens; real: 896 px in 16x16 patches
    # of 56 px, one a token (the processor, and so the prompt, is the released model's either way)
    patch = images.size // int(round(tokens_per_image**0.5)) if real else images.patch
    special = {
        "pad_token_id": ids["<pad>"],
        "eos_token_id": [ids["<eos>"], ids["<end_of_turn>"]],
        "bos_token_id": ids["<bos>"],
    }
    tiny_text = dict(
        TEXT,
        head_dim=32,
        query_pre_attn_scalar=32,
        sliding_window=512,
        layer_types=["sliding_attention", "full_attention"],
    )
    tiny_vision = {
        "hidden_size": 64,
        "intermediate_size": 128,
        "num_hidden_layers": 2,
        "num_attention_heads": 2,
        "image_size": images.size,
        "patch_size": patch,
        "vision_use_head": False,  # the released config's: Gemma-3 pools SigLIP's patches itself
    }
    config = Gemma3Config(
        text_config={**(text or tiny_text), **special},
        vision_config={"model_type": "siglip_vision_model", **(vision or tiny_vision)},
        mm_tokens_per_image=tokens_per_image,
        boi_token_index=ids["<start_of_image>"],
        eoi_token_index=ids["<end_of_image>"],
        image_token_index=ids["<image_soft_token>"],
    )
    processor = Gemma3Processor(
        image_processor=Gemma3ImageProcessor(size={"height": images.size, "width": images.size}),
        tokenizer=tokenizer,
        chat_template=GEMMA_TEMPLATE,
        image_seq_length=tokens_per_image,
    )
    return config, processor, ids


def _build_gemma3(out: Path, family: str, images, real: bool) -> None:
    import torch
    from transformers import AutoModelForImageTextToText

    started = time.time()
    torch.manual_seed(0)
    config, processor, ids = _gemma3_parts(images, real)
    model = AutoModelForImageTextToText.from_config(config)
    # Gemma3's _init_weights zeroes the projection, which would make a random model ignore images.
    with torch.no_grad():
        proj = model.model.multi_modal_projector.mm_input_projection_weight
        proj.normal_(0.0, 0.02)
    _save(f"tiny-random-{family}", family, out, model, processor, ids["<end_of_turn>"], ids["<pad>"], started)
    _released_layout(out / "model.safetensors")


def _released_layout(path: Path) -> None:
    """Rename the weights to the released Gemma-3 checkpoints' layout. transformers 5 saves SigLIP
    without their ``vision_tower.vision_model.`` level; vLLM's loader knows only the released names
    (found serving the tiny model on the CPU vLLM server), transformers reads both."""
    from safetensors.torch import load_file, save_file

    weights = load_file(path)
    prefix, released = "vision_tower.", "vision_tower.vision_model."
    renamed = {
        (released + k[len(prefix) :] if k.startswith(prefix) and not k.startswith(released) else k): v
        for k, v in weights.items()
    }
    save_file(renamed, path, metadata={"format": "pt"})


def write_sized_gemma3(out: str | Path, text: dict | None = None, vision: dict | None = None) -> str:
    """A Gemma-3 model dir WITHOUT weights: config.json at the given dims (a released model's, from
    its card; None: the tiny model's), the real processor (896 px, 256 tokens an image) and the tiny
    tokenizer. For ``vllm serve --load-format dummy``, which gives it random weights: throughput at
    the real size with nothing downloaded. Each write replaces the last."""
    from transformers import GenerationConfig

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    config, processor, ids = _gemma3_parts(tiny_rule("gemma3", real=True), True, text, vision)
    config.random_weights = True
    # what from_pretrained-saved dirs carry and vLLM picks its model class by (without it: text-only)
    config.architectures = ["Gemma3ForConditionalGeneration"]
    config.dtype = "bfloat16"  # the released checkpoint's
    config.save_pretrained(out)
    GenerationConfig(
        eos_token_id=ids["<end_of_turn>"], pad_token_id=ids["<pad>"], do_sample=False
    ).save_pretrained(out)
    processor.save_pretrained(out)
    (out / "README.md").write_text(README.format(name=out.name, family="gemma3 (config only: no weights)"))
    return str(out)


BUILDERS = {"qwen2_vl": _build_qwen, "qwen25_vl": _build_qwen, "gemma3": _build_gemma3}


def is_built(path: str | Path) -> bool:
    """A finished build of this code's format."""
    marker = Path(path) / MARKER
    try:
        return json.loads(marker.read_text()).get("format") == BUILD_FORMAT
    except (OSError, ValueError):
        return False


PROCESSOR_KINDS = ("small", "real")


def build(family: str, root: str | Path, processor: str = "small") -> str:
    """Build the tiny random ``family`` model under ``root`` (once; later calls return the path),
    with the ``small`` image processor or the family's ``real`` one."""
    if family not in BUILDERS:
        raise ValueError(f"tiny model family {family!r}: allowed: {', '.join(BUILDERS)}")
    if processor not in PROCESSOR_KINDS:
        raise ConfigError(f"rm.tiny_processor={processor!r}: allowed values are {', '.join(PROCESSOR_KINDS)}")
    out = Path(root) / (f"tiny-random-{family}" + ("-real" if processor == "real" else ""))
    if not is_built(out):
        # Built aside and renamed into place: concurrent builders (a multirun's jobs, parallel
        # test workers) never read a half-written model; the first rename wins.
        tmp = Path(root) / f".{out.name}.{os.getpid()}.tmp"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        real = processor == "real"
        BUILDERS[family](tmp, family, tiny_rule(family, real), real)
        try:
            if out.exists() and not is_built(out):
                shutil.rmtree(out)  # a half-written model of an older, non-atomic build
            tmp.rename(out)
        except OSError:
            if not is_built(out):
                raise
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return str(out)


if __name__ == "__main__":  # python -m vlmrm_exp.rewards.vlm.tiny ROOT [family ...]
    import sys

    for fam in sys.argv[2:] or list(BUILDERS):
        print(build(fam, sys.argv[1]))
