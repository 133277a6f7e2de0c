"""CLIP reward through open_clip (Rocamonde et al. 2024; the study's Section 3.1.1).

With normalised embeddings of the goal prompt g, the baseline prompt b and the frame s, and P
the projection onto the direction b -> g:

    R(s) = 1 - 1/2 * ||(alpha * P + (1 - alpha) * I)(s - g)||^2

alpha = 0 is exactly the cosine similarity s.g; alpha = 1 keeps only the component of s - g
along b -> g ("goal-baseline regularisation": what goal and baseline share is projected away).

Weights load through open_clip: a pretrained tag found in the Hugging Face hub cache (or
downloaded when the machine has network), or a local file given as ``pretrained``. Missing
weights stop the run at start-up with one ConfigError line; random weights only when the
config declares ``random_weights: true`` (rm=clip_tiny, for plumbing and tests).

``rm.embedding_store=<dir>`` keeps each frame's image embedding, and each prompt's text
embedding, on disk (rewards/embedding_store.py), so the jobs of a prompt or alpha search encode
each frame once and the later jobs only their new prompts. With a store the model is built on the
first embedding it lacks: a job that finds everything stored reads no weights.
"""

from __future__ import annotations

import logging
import os
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from vlmrm_exp import compat
from vlmrm_exp import device as hardware
from vlmrm_exp.errors import ConfigError
from vlmrm_exp.rewards.base import Capabilities, MissingWeights, RewardBatch, RewardModel, RewardSetup
from vlmrm_exp.rewards.embedding_store import EmbeddingStore, store_key, text_key
from vlmrm_exp.rewards.identity import image_identity
from vlmrm_exp.rewards.weights import hub_offline_reason

log = logging.getLogger("vlmrm_exp")

# Architectures the project registers with open_clip (vlmrm-tiny: 3.6 M params, random weights).
MODEL_CONFIG_DIR = Path(__file__).parent / "model_configs"
# bf16 = autocast around the encoders (the weights stay fp32); auto = bf16 where the hardware has
# it (CUDA, CPUs with amx_bf16/avx512_bf16), fp32 elsewhere (emulated bf16 is slower than fp32)
PRECISIONS = ("auto", "fp32", "bf16")
DEVICES = ("auto", "cpu", "cuda")  # cuda:N is accepted too
RESIZE_MODES = ("shortest", "squash")  # open_clip preprocess modes this batched resize implements
# open_clip's preprocessing fields a pretrained tag may set (its PreprocessCfg, less the tower's size)
PREPROCESS_KEYS = ("mode", "mean", "std", "interpolation", "resize_mode", "fill_color")


@contextmanager
def _open_clip_log(level: int):
    """open_clip's logger at ``level`` inside, back at WARNING after (its INFO narrates every build)."""
    logging.getLogger("open_clip").setLevel(level)
    try:
        yield
    finally:
        logging.getLogger("open_clip").setLevel(logging.WARNING)


def goal_baseline_matrix(goal, baseline, alpha: float):
    """alpha * P + (1 - alpha) * I for unit goal/baseline embeddings (torch tensors, shape (D,))."""
    import torch

    eye = torch.eye(goal.shape[0], dtype=goal.dtype, device=goal.device)
    if alpha == 0:
        return eye
    direction = goal - baseline
    direction = direction / direction.norm()
    return alpha * torch.outer(direction, direction) + (1 - alpha) * eye


def clip_reward(states, goal, matrix):
    """R = 1 - 1/2 ||M (s - g)||^2 for unit state embeddings (N, D); M is symmetric."""
    return 1 - 0.5 * ((states - goal) @ matrix).pow(2).sum(dim=-1)


def fold_normalisation(visual, scale, shift):
    """The image tower with the input normalisation x * scale + shift folded into its patch
    convolution (weights W * scale, bias sum(W * shift)), sharing every other layer; or None
    when that is not exact (a first layer that is not an unpadded, bias-free 3-channel conv).

    For open_clip's ViTs this removes the two passes over every pixel that normalising costs,
    which are a visible share of a small tower's forward pass on a CPU; the model itself is left
    unchanged."""

    import torch

    conv = getattr(visual, "conv1", None)
    if (
        not isinstance(conv, torch.nn.Conv2d)
        or conv.in_channels != 3
        or conv.groups != 1
        or conv.bias is not None
        or conv.padding not in ((0, 0), "valid")
    ):
        return None
    folded = torch.nn.Conv2d(
        3,
        conv.out_channels,
        conv.kernel_size,
        conv.stride,
        bias=True,
        device=conv.weight.device,
        dtype=conv.weight.dtype,
    )
    with torch.no_grad():
        folded.weight.copy_(conv.weight * scale.view(1, 3, 1, 1))
        folded.bias.copy_((conv.weight * shift.view(1, 3, 1, 1)).sum(dim=(1, 2, 3)))
    view = compat.module_view(visual)  # its own module table: only conv1 differs
    view.conv1 = folded
    return view.eval()


def resolve_weights(model: str, pretrained: str, cache_dir: str | None) -> tuple[str, dict]:
    """The local weights file for ``pretrained`` (a file path or a tag of ``model``) and the
    tag's settings (preprocessing, quick_gelu). Looks in the HF hub cache first, so a cached
    model loads without touching the network; downloads only when the hub is not offline."""
    import open_clip
    from huggingface_hub import hf_hub_download
    from huggingface_hub.errors import LocalEntryNotFoundError

    path = Path(pretrained).expanduser()
    if path.is_file():
        return str(path), {}
    tag_cfg = open_clip.get_pretrained_cfg(model, pretrained)
    if not tag_cfg:
        tags = ", ".join(open_clip.list_pretrained_tags_by_model(model)) or "none"
        raise ConfigError(
            f"rm.pretrained={pretrained!r}: neither a file nor a pretrained tag of rm.model={model} "
            f"(its tags: {tags})"
        )
    hub = tag_cfg.get("hf_hub", "")
    repo, filename = os.path.split(hub)
    filename = filename or "open_clip_pytorch_model.bin"
    for name in compat.open_clip_weight_file_names(filename):
        try:
            return hf_hub_download(repo, name, cache_dir=cache_dir, local_files_only=True), tag_cfg
        except LocalEntryNotFoundError:
            pass
    where = f"hub repo {repo}, file {filename}" if hub else f"url {tag_cfg.get('url')}"
    how = (
        f"fill the Hugging Face hub cache on a machine with network (`hf download {repo} {filename}`, or any "
        "run with network; HF_HOME or rm.cache_dir choose the cache) or set rm.pretrained=/path/to/open_clip_pytorch_model.bin; "
        "rm=clip_tiny has declared random weights for plumbing and tests"
    )
    offline = hub_offline_reason()
    if offline:
        raise MissingWeights(
            f"rm.model={model} rm.pretrained={pretrained}",
            f"not in the local cache and {offline}; {where}",
            how,
        )
    try:
        return open_clip.download_pretrained(tag_cfg, cache_dir=cache_dir), tag_cfg
    except Exception as e:  # noqa: BLE001 - any download failure means the same to the user
        reason = str(e).splitlines()[0][:160]
        raise MissingWeights(
            f"rm.model={model} rm.pretrained={pretrained}",
            f"not cached and the download failed: {where}: {reason}",
            how,
        ) from None


class CLIPReward(RewardModel):
    @classmethod
    def declare(cls, kwargs: dict) -> Capabilities:
        return Capabilities(frames=True, context=False, history=False, pure=True, env_reward=False)

    @classmethod
    def counterfactual(cls, kwargs: dict, instruction: str) -> dict | None:
        # goal and baseline swapped: the direction baseline -> goal reverses (none without a baseline)
        if not kwargs.get("baseline"):
            return None
        return {"goal": kwargs["baseline"], "baseline": kwargs["goal"]}

    def __init__(
        self,
        setup: RewardSetup | None = None,
        name: str = "clip",
        model: str = "ViT-H-14",
        pretrained: str | None = "laion2b_s32b_b79k",
        random_weights: bool = False,
        goal: str = "",
        baseline: str | None = None,
        alpha: float = 0.0,
        device: str = "auto",
        precision: str = "fp32",
        batch_size: int = 32,
        cache_dir: str | None = None,
        embedding_store: str | None = None,
        card: dict | None = None,
    ):
        del card  # the model's facts for task=plan (rm.card); open_clip builds it from `model`
        super().__init__(name)
        self._check_args(
            model, pretrained, random_weights, goal, baseline, alpha, device, precision, batch_size
        )
        self._check_store(embedding_store, setup)
        self._register_architectures(model)
        self._set_device_and_precision(device, precision)
        self.alpha, self.batch_size = float(alpha), batch_size
        # encoder calls (one per step while batch_size >= n_envs); model builds (with a store, a
        # job whose embeddings are all stored makes none; a resumed run counts its builds again)
        self.stats.update(image_forwards=0, model_builds=0)
        self._model = None
        self._resolve_weights(setup, model, pretrained, random_weights, cache_dir)  # missing: fails now
        self._prepare_pixels(model)
        self.store = (
            self._open_store(setup, embedding_store, model, pretrained)
            if embedding_store is not None
            else None
        )
        if self.store is None:
            self._model = self._build_model()  # loaded at start; with a store, on the first miss
        self._embed_prompts(model, goal, baseline)

    @property
    def model(self):
        """The open_clip model, built on first use. With rm.embedding_store a job whose frames and
        prompts are all stored never builds it: no weights read, no tower run."""
        if self._model is None:
            self._model = self._build_model()
        return self._model

    @staticmethod
    def _register_architectures(model: str) -> None:
        """Make the project's architectures known to open_clip and check ``model`` is one."""
        import open_clip

        logging.getLogger("open_clip").setLevel(logging.WARNING)  # its INFO lines narrate every model build
        open_clip.add_model_config(MODEL_CONFIG_DIR)
        if model not in open_clip.list_models():
            raise ConfigError(
                f"rm.model={model!r}: not an open_clip architecture (see open_clip.list_models())"
            )

    def _set_device_and_precision(self, device: str, precision: str) -> None:
        """Resolve ``auto`` for both; warn where bf16 would be emulated, hence slower than fp32."""
        import torch

        self.device = torch.device(hardware.resolve_device(device))
        if self.device.type == "cuda" and not torch.cuda.is_available():
            raise ConfigError(f"rm.device={device}: CUDA is not available here; allowed: auto, cpu")
        if precision == "auto":
            precision = hardware.auto_precision(self.device.type)
        self.precision = precision
        if precision == "bf16" and self.device.type == "cpu" and hardware.cpu_bf16_units() == "none":
            log.warning(
                "rm.precision=bf16 on a CPU without bf16 units (no amx_bf16/avx512_bf16): bf16 is emulated "
                "and several times slower than fp32 here (make bench measures it); rm.precision=fp32 is faster"
            )

    def _resolve_weights(
        self,
        setup: RewardSetup | None,
        model: str,
        pretrained: str | None,
        random_weights: bool,
        cache_dir: str | None,
    ) -> None:
        """Where the weights come from (pretrained: found now, loaded at the build; declared random
        ones: drawn from the run's seed, so two runs with one seed score alike) and how open_clip
        builds the model around them."""
        seed = setup.seed if setup is not None else 0
        if random_weights:
            log.warning(
                "rm.model=%s with RANDOM weights (declared random_weights=true): for plumbing and tests only",
                model,
            )
            weights, tag_cfg = None, {}
            self.weights_source = {"random_seed": seed}  # drawn from the run's seed, in _build_model
        else:
            weights, tag_cfg = resolve_weights(model, pretrained, cache_dir)
            # a tag names its weights; a file given by path may be replaced under the same name
            stat = Path(weights).stat() if not tag_cfg else None
            self.weights_source = (
                {"file_bytes": stat.st_size, "file_mtime_ns": stat.st_mtime_ns} if stat else {}
            )
        # every preprocessing key the tag sets, so that the weightless skeleton (_prepare_pixels)
        # preprocesses as the loaded model does
        preprocess = {k: v for k, v in tag_cfg.items() if k in PREPROCESS_KEYS}
        self._build_spec = {
            "model": model,
            "weights": weights,
            "seed": seed,
            "random_weights": random_weights,
            "options": {
                "force_quick_gelu": bool(tag_cfg.get("quick_gelu", False)),
                "force_preprocess_cfg": preprocess or None,
            },
        }

    def _build_model(self):
        """The open_clip model in eval mode, on ``self.device``, with its weights; the
        normalisation folded into its patch convolution where that is exact."""
        import open_clip
        import torch

        spec = self._build_spec
        # every generator manual_seed touches is put back: a model built late (rm.embedding_store,
        # mid-training or after a resume) leaves the run's CPU and CUDA random streams alone
        cuda = list(range(torch.cuda.device_count())) if torch.cuda.is_available() else []
        with torch.random.fork_rng(devices=cuda):
            torch.manual_seed(spec["seed"])
            # Declared random weights: our warning above says so; open_clip's "No pretrained weights
            # loaded" would say it again.
            with _open_clip_log(logging.ERROR if spec["random_weights"] else logging.WARNING):
                built = open_clip.create_model(
                    spec["model"], pretrained=spec["weights"], device=self.device, **spec["options"]
                ).eval()
        self.stats["model_builds"] += 1
        if open_clip.get_model_preprocess_cfg(built) != self.preprocess_cfg:  # the store's key holds it
            raise RuntimeError(
                f"rm.model={spec['model']}: the loaded model preprocesses as "
                f"{open_clip.get_model_preprocess_cfg(built)}, its skeleton as {self.preprocess_cfg}"
            )
        self._folded_visual = fold_normalisation(built.visual, self._scale, self._shift)
        if self._folded_visual is not None and not self._fold_matches(built):
            self._folded_visual = None  # a tower whose encode_image is more than visual(x): keep it as is
        return built

    def _prepare_pixels(self, model: str) -> None:
        """The tower's input size and the normalisation, folded into its patch conv where exact."""
        import open_clip
        import torch

        spec = self._build_spec
        # the architecture without weights or memory (~0.2 s for a ViT-H); "no pretrained weights" is the point
        with torch.device("meta"), _open_clip_log(logging.ERROR):
            skeleton = open_clip.create_model(
                spec["model"], pretrained=None, device="meta", **spec["options"]
            )
        self.preprocess_cfg = open_clip.get_model_preprocess_cfg(skeleton)
        if self.preprocess_cfg.get("resize_mode", "shortest") not in RESIZE_MODES:
            raise ConfigError(
                f"rm.model={model}: resize_mode {self.preprocess_cfg['resize_mode']!r} is not "
                f"supported; allowed: {', '.join(RESIZE_MODES)}"
            )
        mean = torch.tensor(self.preprocess_cfg["mean"], device=self.device).view(1, 3, 1, 1)
        std = torch.tensor(self.preprocess_cfg["std"], device=self.device).view(1, 3, 1, 1)
        size = self.preprocess_cfg["size"]
        self.input_size = (size, size) if isinstance(size, int) else tuple(size)  # (H, W) the tower takes
        # (x / 255 - mean) / std as one multiply-add on 0..255 pixels
        self._scale, self._shift = 1 / (255 * std), -mean / std
        # The same factors once per pixel and channel, channels-last like _pixels' output:
        # broadcasting a 3-vector over channels-last memory would make the innermost loop 3 long.
        h, w = self.input_size
        self._pixel_scale, self._pixel_shift = (
            t.view(3, 1, 1).expand(3, h, w).permute(1, 2, 0).contiguous().permute(2, 0, 1)
            for t in (self._scale, self._shift)
        )
        self._folded_visual = None  # set when the model is built

    def _open_store(self, setup: RewardSetup | None, root: str, model: str, pretrained) -> EmbeddingStore:
        """The embedding store of this image encoder under ``root``: keyed by the image side of the
        run's reward identity and what this build resolved (weights, device, preprocessing, the
        libraries that compute it), so nothing else can change an embedding it holds."""
        import open_clip
        import torch

        built = {
            # this encoder's own names: members of rm=ensemble share the run's identity node
            "model": model,
            "pretrained": pretrained,
            "weights": self.weights_source,
            "device": self.device.type,
            "precision": self.precision,
            "preprocess": self.preprocess_cfg,
            "input_size": self.input_size,
            "architecture": open_clip.get_model_config(model),  # a project config edited under its name
            "open_clip": open_clip.__version__,
            "torch": torch.__version__,
        }
        self.stats.update(embedding_store_hits=0, embedding_store_misses=0)
        return EmbeddingStore(root, {"identity": image_identity(setup.identity), "built": built})

    def _embed_prompts(self, model: str, goal: str, baseline: str | None) -> None:
        """The goal (and baseline) text embeddings, once per run: the hot path only encodes frames."""
        import open_clip
        import torch

        self.tokenizer = open_clip.get_tokenizer(model)
        texts = [goal] + ([baseline] if baseline else [])
        embedded = self.embed_texts(texts)
        self.goal_embedding = embedded[0]
        self.baseline_embedding = embedded[1] if baseline else None
        if self.alpha > 0 and torch.allclose(embedded[0], embedded[1]):
            raise ConfigError(
                f"rm.goal and rm.baseline embed identically ({goal!r}, {baseline!r}): with alpha > 0 "
                "there is no direction b -> g; use different prompts or alpha=0"
            )
        self.matrix = goal_baseline_matrix(self.goal_embedding, self.baseline_embedding, self.alpha)

    @staticmethod
    def _check_store(root, setup: RewardSetup | None) -> None:
        if root is None:
            return
        if not isinstance(root, str) or not root.strip():
            raise ConfigError(
                f"rm.embedding_store={root!r}: allowed: a directory (absolute, or relative to where "
                "the run starts) or null (off)"
            )
        if setup is None or setup.identity is None:
            raise ConfigError(
                "rm.embedding_store needs the run's reward identity: build the model with "
                "vlmrm_exp.rewards.scorer.Scorer(cfg, run_dir)"
            )

    @staticmethod
    def _check_args(model, pretrained, random_weights, goal, baseline, alpha, device, precision, batch_size):
        if random_weights and pretrained:
            raise ConfigError(
                f"rm.random_weights=true with rm.pretrained={pretrained!r}: set one of them "
                "(random_weights is for plumbing and tests)"
            )
        if not random_weights and not pretrained:
            raise ConfigError(
                f"rm.pretrained is null for rm.model={model}: name a pretrained tag or a weights file; "
                "random weights only when declared with rm.random_weights=true"
            )
        if not isinstance(goal, str) or not goal.strip():
            raise ConfigError(
                f"rm.goal={goal!r}: set prompt.clip.goal (or rm.goal) to the goal prompt "
                "(experiment=prompt_search: search.goal must index prompt.clip.candidates.goal)"
            )
        if not 0 <= alpha <= 1:
            raise ConfigError(f"rm.alpha={alpha}: must lie in [0, 1] (0 = cosine similarity)")
        if alpha > 0 and not baseline:
            raise ConfigError(
                f"rm.alpha={alpha} needs a baseline prompt (prompt.clip.baseline or rm.baseline)"
            )
        if str(device).split(":")[0] not in DEVICES:
            raise ConfigError(f"rm.device={device!r}: allowed: auto, cpu, cuda, cuda:N")
        if precision not in PRECISIONS:
            raise ConfigError(f"rm.precision={precision!r}: allowed: {', '.join(PRECISIONS)}")
        if not isinstance(batch_size, int) or batch_size < 1:
            raise ConfigError(f"rm.batch_size={batch_size!r}: must be an integer >= 1")

    def _autocast(self):
        import torch

        return torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.precision == "bf16")

    def embed_texts(self, texts: list[str]):
        """Unit text embeddings (len(texts), D), float32: from the embedding store where it holds
        them (the same model's text tower: the store's identity names the checkpoint)."""
        if self.store is None:
            return self._encode_texts(texts)
        keys = [text_key(t) for t in texts]
        return self._through_store(keys, lambda miss: self._encode_texts([texts[i] for i in miss]))[0]

    def _encode_texts(self, texts: list[str]):
        """One text at a time: a text's embedding is then the same whatever is encoded beside it
        (a batch can change the last bits), so a stored one equals a fresh one bit for bit."""
        import torch

        model = self.model
        with torch.inference_mode(), self._autocast():
            e = torch.cat([model.encode_text(self.tokenizer([t]).to(self.device)).float() for t in texts])
        return e / e.norm(dim=-1, keepdim=True)

    def _fold_matches(self, model) -> bool:
        """Whether the folded tower gives ``model.encode_image``'s embedding of a random image."""
        import torch

        # its own generator: building the model late (rm.embedding_store) leaves the run's RNG alone
        generator = torch.Generator(device=self.device).manual_seed(0)
        probe = torch.rand(1, 3, *self.input_size, device=self.device, generator=generator) * 255
        with torch.inference_mode():
            try:
                folded = self._folded_visual(probe.clone())
                plain = model.encode_image(self._normalise(probe.clone()))
            except Exception:  # noqa: BLE001 - any failure means: do not use the fold
                return False
        return (
            isinstance(folded, torch.Tensor)
            and folded.shape == plain.shape
            and torch.allclose(folded, plain, rtol=1e-3, atol=1e-4)
        )

    def _pixels(self, frames: np.ndarray):
        """uint8 (N, H, W, 3) -> float (N, 3, S, S) on 0..255, resized as open_clip's preprocess does.

        The result is channels-last in memory (an NCHW view of NHWC data): converting (and
        normalising, see _normalise) then run over contiguous memory, and the patch convolution
        takes that layout as fast as NCHW, so preprocessing stays small next to the forward pass
        (make bench measures the ratio)."""
        import torch
        import torch.nn.functional as F

        x = torch.from_numpy(np.ascontiguousarray(frames)).to(self.device)  # (N, H, W, 3) uint8
        out_h, out_w = self.input_size
        h, w = x.shape[1:3]
        if self.preprocess_cfg.get("resize_mode", "shortest") == "squash":
            new_h, new_w = out_h, out_w
        else:  # shortest side to the model's size, then a centre crop
            scale = max(out_h / h, out_w / w)
            new_h, new_w = max(out_h, round(h * scale)), max(out_w, round(w * scale))
        top, left = round((new_h - out_h) / 2), round((new_w - out_w) / 2)  # as torchvision's CenterCrop
        if (new_h, new_w) == (h, w):
            return (
                x[:, top : top + out_h, left : left + out_w]
                .to(torch.float32)
                .contiguous()
                .permute(0, 3, 1, 2)
            )
        mode = self.preprocess_cfg.get("interpolation", "bicubic")
        x = F.interpolate(
            x.permute(0, 3, 1, 2).float(),
            size=(new_h, new_w),
            mode=mode,
            antialias=mode in ("bilinear", "bicubic"),
            align_corners=False if mode != "nearest" else None,
        ).clamp_(0, 255)
        return (
            x[..., top : top + out_h, left : left + out_w]
            .permute(0, 2, 3, 1)
            .contiguous()
            .permute(0, 3, 1, 2)
        )

    def _normalise(self, x):
        """(x / 255 - mean) / std in place, for _pixels' output (the tower's input size)."""
        return x.mul_(self._pixel_scale).add_(self._pixel_shift)

    def embed_images(self, frames: np.ndarray):
        """Unit image embeddings (N, D), float32, order kept: from the embedding store where it
        holds them (rm.embedding_store), the rest encoded in ``batch_size`` chunks (and stored)."""
        if self.store is None:
            return self._encode_images(frames)
        keys = [store_key(f) for f in frames]
        out, missed = self._through_store(keys, lambda miss: self._encode_images(frames[miss]))
        self.stats["embedding_store_hits"] += len(keys) - missed
        self.stats["embedding_store_misses"] += missed
        return out

    def _through_store(self, keys: list[str], encode):
        """(the embedding of each key: stored, else computed by ``encode(indices of the missing
        keys)`` in one call, and stored; how many were missing)."""
        import torch

        rows = self.store.get(keys)
        miss = [i for i, row in enumerate(rows) if row is None]
        if miss:
            fresh = encode(miss)
            computed = fresh.cpu().numpy().copy()  # the store's copy: the caller may change its tensor
            self.store.put([keys[i] for i in miss], computed)
            if len(miss) == len(keys):
                return fresh, len(miss)
            for i, row in zip(miss, computed):
                rows[i] = row
        return torch.from_numpy(np.stack(rows)).to(self.device), len(miss)

    def _encode_images(self, frames: np.ndarray):
        """Unit image embeddings (N, D), float32, in ``batch_size`` chunks, order kept."""
        import torch

        out, model = [], self.model  # built first: the build decides the fold
        with torch.inference_mode(), self._autocast():
            for start in range(0, len(frames), self.batch_size):
                x = self._pixels(frames[start : start + self.batch_size])
                if self._folded_visual is not None:  # normalisation happens inside its patch convolution
                    e = self._folded_visual(x).float()
                else:
                    e = model.encode_image(self._normalise(x)).float()
                self.stats["image_forwards"] += 1
                out.append(e / e.norm(dim=-1, keepdim=True))
        return out[0] if len(out) == 1 else torch.cat(out)

    def rewards_from_embeddings(self, states) -> np.ndarray:
        return clip_reward(states, self.goal_embedding, self.matrix).cpu().numpy().astype(np.float32)

    def score(self, batch: RewardBatch) -> np.ndarray:
        return self.rewards_from_embeddings(self.embed_images(batch.frames))

    def close(self) -> None:
        if self.store is not None:
            self.store.close()  # the embeddings of this run, for the next job
        self._model = self._folded_visual = None
        if self.device.type == "cuda":
            import torch

            torch.cuda.empty_cache()
