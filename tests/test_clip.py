"""CLIPReward with rm=clip_tiny: the real open_clip code with a tiny random-weight architecture."""

from __future__ import annotations

import functools
import json
import time

import numpy as np
import pytest

from tests.conftest import compose
from vlmrm_exp.config import ConfigError
from vlmrm_exp.rewards import RewardBatch
from vlmrm_exp.rewards.base import MissingWeights
from vlmrm_exp.rewards.scorer import Scorer
from vlmrm_exp.run import run

ANGLES = (-0.3, -0.1, 0.0, 0.1, 0.3)


def build(overrides, run_dir):
    cfg = compose(["env=cartpole", "rm=clip_tiny", *overrides])
    scorer = Scorer(cfg, run_dir)
    return scorer.model, scorer.renderer


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    model, renderer = build([], tmp_path_factory.mktemp("clip"))
    frames = renderer([{"cart_position": 0.0, "pole_angle": a} for a in ANGLES])
    yield model, frames
    renderer.close()


def batch(frames):
    return RewardBatch(frames, [{"env_index": i} for i in range(len(frames))], np.zeros(len(frames)))


@functools.cache
def open_clip_preprocess():
    import open_clip

    return open_clip.create_model_and_transforms("vlmrm-tiny")[2]


def by_hand(model, frames, texts):
    """Unit embeddings of frames and texts the way open_clip's README does it: its own eval
    transforms on PIL images, its tokenizer, encode_image / encode_text of the same model;
    normalised with numpy (float64)."""
    import open_clip
    import torch
    from PIL import Image

    preprocess = open_clip_preprocess()
    with torch.no_grad():
        images = model.model.encode_image(torch.stack([preprocess(Image.fromarray(f)) for f in frames]))
        words = model.model.encode_text(open_clip.get_tokenizer("vlmrm-tiny")(texts))
    images, words = images.double().numpy(), words.double().numpy()
    return (
        images / np.linalg.norm(images, axis=1, keepdims=True),
        words / np.linalg.norm(words, axis=1, keepdims=True),
    )


def paper_reward(s, g, b, alpha):
    """R(s) = 1 - 1/2 ||(alpha P + (1 - alpha) I)(s - g)||^2, P the projection onto the line
    spanned by b -> g (Rocamonde et al. 2024, eq. 3), in numpy."""
    d = (g - b) / np.linalg.norm(g - b)
    m = alpha * np.outer(d, d) + (1 - alpha) * np.eye(len(g))
    return 1 - 0.5 * np.sum(((s - g) @ m.T) ** 2, axis=1)


def test_prompts_come_from_the_env_prompt_file():
    cfg = compose(["env=cartpole", "rm=clip_tiny"])
    assert cfg.rm.goal == "vertical pole" and cfg.rm.baseline == "a cart with a pole on it"
    assert compose(["env=minigrid", "rm=clip"]).rm.goal == "grid with red triangle on top of green square"


@pytest.fixture(scope="module")
def embedded(tiny):
    """The fixture's frames and the prompts embedded by hand: (s, g, b)."""
    model, frames = tiny
    cfg = compose(["env=cartpole", "rm=clip_tiny"])
    s, (g, b) = by_hand(model, frames, [cfg.rm.goal, cfg.rm.baseline])
    return s, g, b


@pytest.mark.parametrize("alpha", [0.0, 0.25, 1.0])
def test_reward_is_the_papers_formula_on_open_clips_embeddings(tmp_path, tiny, embedded, alpha):
    _, frames = tiny
    s, g, b = embedded
    regularised, renderer = build([f"rm.alpha={alpha}"], tmp_path)
    renderer.close()
    got = regularised.score(batch(frames))
    np.testing.assert_allclose(got, paper_reward(s, g, b, alpha), atol=5e-6)
    if alpha == 0:  # exactly the cosine similarity of frame and goal prompt
        np.testing.assert_allclose(got, s @ g, atol=5e-6)
    # the frames score apart by far more than the tolerance, and alpha changes the rewards
    assert np.ptp(got) > 5e-4
    assert np.abs(paper_reward(s, g, b, alpha) - paper_reward(s, g, b, 0.5)).max() > 1e-3


@pytest.mark.parametrize("alpha", [0.0, 0.25, 0.5, 1.0])
def test_the_goal_embedding_scores_highest(tiny, alpha):
    import torch

    from vlmrm_exp.rewards.clip import clip_reward, goal_baseline_matrix

    model, frames = tiny
    g, b = model.goal_embedding, model.baseline_embedding
    others = torch.nn.functional.normalize(
        torch.randn(50, g.shape[0], generator=torch.Generator().manual_seed(0)), dim=-1
    )
    states = torch.cat([g[None], b[None], model.embed_images(frames), others])
    rewards = clip_reward(states, g, goal_baseline_matrix(g, b, alpha)).numpy()
    assert rewards[0] == pytest.approx(1.0, abs=1e-6)
    assert rewards.argmax() == 0 and (rewards[1:] < rewards[0]).all()


def test_alpha_one_ignores_directions_orthogonal_to_baseline_goal(tiny):
    import torch

    from vlmrm_exp.rewards.clip import clip_reward, goal_baseline_matrix

    model, frames = tiny
    g, b = model.goal_embedding, model.baseline_embedding
    d = (g - b) / (g - b).norm()
    noise = torch.randn(len(frames), g.shape[0], generator=torch.Generator().manual_seed(1))
    orthogonal = noise - (noise @ d)[:, None] * d  # no component along b -> g
    s = model.embed_images(frames)
    full = goal_baseline_matrix(g, b, 1.0)
    np.testing.assert_allclose(clip_reward(s + orthogonal, g, full), clip_reward(s, g, full), atol=1e-5)
    half = goal_baseline_matrix(g, b, 0.5)
    assert not np.allclose(clip_reward(s + orthogonal, g, half), clip_reward(s, g, half), atol=1e-3)


def test_batch_order_is_kept_across_envs_and_chunks(tmp_path, tiny):
    model, frames = tiny
    together = model.score(batch(frames))
    one_by_one = np.concatenate([model.score(batch(frames[i : i + 1])) for i in range(len(frames))])
    np.testing.assert_allclose(together, one_by_one, atol=1e-5)
    np.testing.assert_allclose(model.score(batch(frames[::-1])), together[::-1], atol=1e-5)
    assert len(np.unique(together.round(6))) == len(frames)  # distinct frames, so order matters
    chunked, renderer = build(["rm.batch_size=2"], tmp_path)
    renderer.close()
    np.testing.assert_allclose(chunked.score(batch(frames)), together, atol=1e-5)


def test_one_forward_per_step_for_all_envs(tiny):
    model, frames = tiny
    before = model.stats["image_forwards"]
    model.score(batch(frames))
    assert model.stats["image_forwards"] == before + 1


@pytest.mark.parametrize(
    "env, states",
    [
        ("taxi", [{"state": s} for s in (0, 123, 499)]),  # 456x536 frames: resize and centre crop both happen
        (
            "cartpole",
            [{"cart_position": x, "pole_angle": 0.1} for x in (-1.0, 0.0, 1.5)],
        ),  # model size: neither
    ],
)
def test_batched_preprocessing_matches_open_clip_transforms(tmp_path, env, states):
    import open_clip
    import torch
    from PIL import Image

    cfg = compose([f"env={env}", "rm=clip_tiny"])
    scorer = Scorer(cfg, tmp_path)
    renderer, model = scorer.renderer, scorer.model
    frames = renderer(states)
    renderer.close()
    _, _, preprocess = open_clip.create_model_and_transforms("vlmrm-tiny")
    reference = torch.stack([preprocess(Image.fromarray(f)) for f in frames])
    assert (model._normalise(model._pixels(frames)) - reference).abs().mean() < 0.005


def test_normalisation_folded_into_the_patch_conv_gives_the_same_embeddings(tmp_path, tiny):
    import torch

    model, frames = tiny
    assert model._folded_visual is not None  # a ViT: the fold applies
    with torch.inference_mode():
        unfolded = model.model.encode_image(model._normalise(model._pixels(frames)))
        folded = model._folded_visual(model._pixels(frames))
    torch.testing.assert_close(folded, unfolded, rtol=1e-4, atol=1e-5)
    assert model.model.visual.conv1.bias is None  # the model itself is unchanged
    assert model._fold_matches(model.model)


def test_fold_is_not_used_where_encode_image_is_more_than_the_tower(tmp_path, tiny, monkeypatch):
    import open_clip

    model, frames = tiny
    # as in CoCa-like models: encode_image post-processes what the tower returns (here in a way
    # the embedding's normalisation does not undo)
    monkeypatch.setattr(
        open_clip.CLIP, "encode_image", lambda self, x, normalize=False: self.visual(x).flip(-1)
    )
    plain, renderer = build([], tmp_path)
    renderer.close()
    assert plain._folded_visual is None
    cfg = compose(["env=cartpole", "rm=clip_tiny"])
    s, (g, b) = by_hand(plain, frames, [cfg.rm.goal, cfg.rm.baseline])  # through the patched encode_image
    got = plain.score(batch(frames))
    np.testing.assert_allclose(got, paper_reward(s, g, b, cfg.rm.alpha), atol=5e-6)  # scored the plain way
    assert np.abs(got - model.score(batch(frames))).max() > 1e-3  # which the tower alone would not give


def test_bf16_autocast_runs_and_tracks_fp32(tmp_path, tiny):
    model, frames = tiny
    bf16, renderer = build(["rm.precision=bf16"], tmp_path)
    renderer.close()
    a, b = model.score(batch(frames)), bf16.score(batch(frames))
    assert b.dtype == np.float32 and np.isfinite(b).all()
    np.testing.assert_allclose(a, b, atol=0.02)


def test_local_weights_file_loads_those_weights(tmp_path, tiny):
    import torch

    model, frames = tiny
    path = tmp_path / "weights.pt"
    torch.save(model.model.state_dict(), path)
    loaded, renderer = build(["rm.random_weights=false", f"rm.pretrained={path}"], tmp_path)
    renderer.close()
    np.testing.assert_allclose(loaded.score(batch(frames)), model.score(batch(frames)), atol=1e-6)


def test_missing_weights_fail_fast_with_one_clear_line(tmp_path, monkeypatch):
    from huggingface_hub import constants

    monkeypatch.setattr(constants, "HF_HUB_OFFLINE", True)
    cfg = compose(["env=cartpole", "rm=clip_vitb32", f"rm.cache_dir={tmp_path / 'empty_cache'}"])
    start = time.time()
    with pytest.raises(MissingWeights) as err:
        run(cfg, tmp_path / "run")
    message = str(err.value)
    assert "\n" not in message
    for part in (
        "rm.model=ViT-B-32",
        "rm.pretrained=laion2b_s34b_b79k",
        "rm.pretrained=/path/to",
        "laion/CLIP-ViT-B-32-laion2B-s34B-b79K",
    ):
        assert part in message
    assert time.time() - start < 20  # before any env, learner or model weights are built
    assert not (tmp_path / "run" / "metrics.json").exists()


def test_unreachable_hub_fails_at_once_instead_of_retrying(tmp_path, monkeypatch):
    from huggingface_hub import constants

    monkeypatch.setattr(constants, "HF_HUB_OFFLINE", False)
    monkeypatch.setattr(
        constants, "ENDPOINT", "https://127.0.0.1:9"
    )  # nothing listens there: refused at once
    for proxy in ("HTTPS_PROXY", "https_proxy", "ALL_PROXY", "all_proxy"):
        monkeypatch.delenv(proxy, raising=False)
    start = time.time()
    with pytest.raises(MissingWeights, match=r"rm.pretrained=laion2b_s34b_b79k \(.*127.0.0.1 is unreachable"):
        build(
            [
                "rm.random_weights=false",
                "rm.model=ViT-B-32",
                "rm.pretrained=laion2b_s34b_b79k",
                f"rm.cache_dir={tmp_path}",
            ],
            tmp_path,
        )
    assert time.time() - start < 10


@pytest.mark.parametrize(
    "overrides, match",
    [
        (["rm.random_weights=false"], "rm.pretrained is null"),
        (["rm.pretrained=/no/such/file.bin"], "rm.random_weights=true with rm.pretrained"),
        (
            ["rm.random_weights=false", "rm.pretrained=/no/such/file.bin"],
            "neither a file nor a pretrained tag",
        ),
        (["rm.alpha=1.5"], r"rm.alpha=1.5: must lie in \[0, 1\]"),
        (["rm.baseline=null"], "needs a baseline prompt"),
        (["rm.precision=fp16"], "allowed: auto, fp32, bf16"),
    ],
)
def test_bad_settings_are_one_line_config_errors(tmp_path, overrides, match):
    with pytest.raises(ConfigError, match=match):
        build(overrides, tmp_path)


def test_short_cartpole_training_with_clip_tiny(tmp_path, monkeypatch):
    import vlmrm_exp.evaluate as evaluate

    evals = []  # the evaluation's reward wrapper: how many frames it had scored

    class Counting(evaluate.RewardModelVecEnv):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            evals.append(self)

    monkeypatch.setattr(evaluate, "RewardModelVecEnv", Counting)
    cfg = compose(["env=cartpole", "rm=clip_tiny", "eval.n_episodes=2", "scoring.cache_size=256"])
    metrics = run(cfg, tmp_path)
    saved = json.loads((tmp_path / "metrics.json").read_text())
    # A2C: rollouts of 5 steps x 2 envs reach 300 exactly; every step's frame scored
    assert saved["total_timesteps"] == 300 and saved["rm_calls"] == 300 and saved["rm_calls_per_step"] == 1.0
    # the frame cache composed with CLIP saw every training frame; rm/* count training, like rm_calls
    (evaluation,) = evals
    hits, misses = metrics["rm/cache_hits"], metrics["rm/cache_misses"]
    assert hits + misses == saved["rm_calls"]
    assert evaluation.calls > 0 and saved["eval_rm_calls"] == evaluation.calls
    assert metrics["rm/cache_hit_rate"] == hits / (hits + misses)


@pytest.mark.parametrize("units, warned", [("none", True), ("amx_bf16", False)])
def test_bf16_on_a_cpu_without_bf16_units_warns_that_fp32_is_faster(
    tmp_path, monkeypatch, caplog, units, warned
):
    from vlmrm_exp import device

    monkeypatch.setattr(device, "cpu_bf16_units", lambda: units)
    with caplog.at_level("WARNING", logger="vlmrm_exp"):
        _, renderer = build(["rm.precision=bf16", "device=cpu"], tmp_path)
    renderer.close()
    assert any("rm.precision=fp32 is faster" in r.message for r in caplog.records) == warned


@pytest.mark.parametrize(
    "units,expected", [("none", "fp32"), ("unknown", "fp32"), ("amx_bf16,avx512_bf16", "bf16")]
)
def test_precision_auto_takes_bf16_only_where_the_cpu_has_bf16_units(
    tmp_path, monkeypatch, caplog, units, expected
):
    import logging

    from vlmrm_exp import device

    monkeypatch.setattr(device, "cpu_bf16_units", lambda: units)
    with caplog.at_level(logging.INFO, logger="vlmrm_exp"):
        model, renderer = build(["rm.precision=auto", "device=cpu"], tmp_path)
    renderer.close()
    assert model.precision == expected
    assert [r.message for r in caplog.records if r.message.startswith("rm.precision=auto")] == [
        f"rm.precision=auto: {expected} ("
        + (units if expected == "bf16" else f"bf16 units on this CPU: {units}")
        + ")"
    ]
