"""The frame-embedding store (rm.embedding_store; vlmrm_exp/rewards/embedding_store.py) with the
real open_clip code of rm=clip_tiny (fp32 on the CPU): what it returns is what the encoder
computes, bit for bit; a change of anything the image embedding depends on misses and a change
of the text side hits; concurrent writers never show a reader a partial shard; a sweep's later
jobs run no image forward."""

from __future__ import annotations

import json
import multiprocessing
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from tests.conftest import compose
from tests.store_writer import expected_rows, write_shards
from vlmrm_exp.errors import ConfigError
from vlmrm_exp.rewards import build_reward_model
from vlmrm_exp.rewards.embedding_store import EmbeddingStore, store_key, write_atomically
from vlmrm_exp.rewards.identity import TEXT_SIDE, image_identity, reward_identity
from vlmrm_exp.rewards.scorer import Scorer
from vlmrm_exp.rewards.setup import reward_setup
from vlmrm_exp.run import run

REPO = Path(__file__).resolve().parents[1]
ANGLES = (-0.3, -0.1, 0.0, 0.1, 0.3)
BASE = ["env=cartpole", "rm=clip_tiny", "device=cpu"]


def clip(overrides: list[str], run_dir: Path):
    """The run's CLIPReward built as training builds it (no renderer: frames are given)."""
    cfg = compose(BASE + overrides)
    return build_reward_model(cfg.rm, reward_setup(cfg, run_dir, None))


@pytest.fixture(scope="module")
def frames(tmp_path_factory):
    scorer = Scorer(compose(BASE), tmp_path_factory.mktemp("frames"))
    rendered = scorer.renderer([{"pole_angle": a} for a in ANGLES])
    scorer.close()
    return rendered


def test_embeddings_read_from_the_store_equal_freshly_computed_ones_bit_for_bit(tmp_path, frames):
    """fp32 on the CPU. "Freshly" means in the same batch: a batch of 3 and one of 5 can differ
    in the last bits of a frame's embedding (as rm.batch_size can), so each side is compared
    with the store-off model's embedding of the same batch."""
    import torch

    store = f"rm.embedding_store={tmp_path / 'store'}"
    off = clip([], tmp_path)
    first, rest = off.embed_images(frames[:3]), off.embed_images(frames[3:])
    cold = clip([store], tmp_path)
    assert torch.equal(cold.embed_images(frames[:3]), first)  # computed (and stored) now
    cold.close()  # writes the shard
    warm = clip([store], tmp_path)
    read = warm.embed_images(frames)  # 3 from the store, 2 computed now in one batch
    assert warm.stats["embedding_store_hits"] == 3 and warm.stats["embedding_store_misses"] == 2
    assert warm.stats["image_forwards"] == 1
    assert torch.equal(read[:3], first) and torch.equal(read[3:], rest) and read.dtype == torch.float32
    # and the rewards from stored embeddings are the store-off model's
    np.testing.assert_array_equal(
        warm.rewards_from_embeddings(read), off.rewards_from_embeddings(torch.cat([first, rest]))
    )


@pytest.fixture(scope="module")
def second_architecture(tmp_path_factory):
    """vlmrm-tiny-b: vlmrm-tiny with 3 vision layers, registered with open_clip for this test."""
    import open_clip

    from vlmrm_exp.rewards.clip import MODEL_CONFIG_DIR

    spec = json.loads((MODEL_CONFIG_DIR / "vlmrm-tiny.json").read_text())
    spec["vision_cfg"]["layers"] = 3
    folder = tmp_path_factory.mktemp("arch")
    (folder / "vlmrm-tiny-b.json").write_text(json.dumps(spec))
    open_clip.add_model_config(folder)
    return "vlmrm-tiny-b"


@pytest.fixture(scope="module")
def other_weights(tmp_path_factory):
    """A weights file of the tiny architecture that differs from the seed-0 random weights."""
    import torch

    path = tmp_path_factory.mktemp("weights") / "tiny.pt"
    torch.save(clip(["seed=1"], path.parent).model.state_dict(), path)
    return path


@pytest.fixture(scope="module")
def base_store(tmp_path_factory, frames):
    """A store holding the base model's embeddings of ``frames`` (read-only for the tests)."""
    root = tmp_path_factory.mktemp("store")
    model = clip([f"rm.embedding_store={root}"], root)
    model.embed_images(frames)
    model.close()
    return root, model.store.dir


def _interpolation_bilinear(monkeypatch):
    import open_clip

    real = open_clip.get_model_preprocess_cfg
    monkeypatch.setattr(
        open_clip, "get_model_preprocess_cfg", lambda m: {**real(m), "interpolation": "bilinear"}
    )


def _bf16_units(units):
    def patch(monkeypatch):
        from vlmrm_exp import device

        monkeypatch.setattr(device, "cpu_bf16_units", lambda: units)

    return patch


# (name, the change, a patch of what the build resolves) -> a miss
IMAGE_SIDE = [
    ("model", ["rm.model=@arch"], None),
    ("pretrained and random_weights", ["rm.random_weights=false", "rm.pretrained=@weights"], None),
    ("precision", ["rm.precision=bf16"], None),
    ("render size", ["env.render_size=[112,112]"], None),
    ("random weights' seed", ["seed=1"], None),
    ("preprocessing (interpolation)", [], _interpolation_bilinear),
]
# -> a hit: only the text side or the reward formula changes
TEXT_SIDE_CHANGES = [
    ["rm.goal=a pole upright"],
    ["prompt.clip.baseline=a cart"],
    ["rm.alpha=1.0"],
    ["rm.alpha=0.0", "rm.baseline=null"],
]


def _assert_miss_and_fresh(changed, frames):
    import torch

    got = changed.embed_images(frames)  # the same frame bytes as the stored ones
    assert changed.stats["embedding_store_hits"] == 0 and changed.stats["embedding_store_misses"] == len(
        frames
    )
    assert changed.stats["image_forwards"] == 1
    # what this model's encoder computes (the stored embeddings differ, but for the render size)
    assert torch.equal(got, changed._encode_images(frames))


@pytest.mark.parametrize("name, change, patch", IMAGE_SIDE, ids=[c[0] for c in IMAGE_SIDE])
def test_a_changed_image_side_key_never_reads_a_stale_embedding(
    tmp_path, frames, base_store, monkeypatch, second_architecture, other_weights, name, change, patch
):
    root, base_dir = base_store
    change = [c.replace("@arch", second_architecture).replace("@weights", str(other_weights)) for c in change]
    if patch is not None:
        patch(monkeypatch)
    changed = clip([f"rm.embedding_store={root}", *change], tmp_path)
    assert changed.store.dir != base_dir
    _assert_miss_and_fresh(changed, frames)


def test_an_auto_precision_that_resolves_otherwise_misses(tmp_path, frames, monkeypatch):
    """rm.precision=auto on a CPU without bf16 units (fp32) and on one with them (bf16)."""
    store = [f"rm.embedding_store={tmp_path}", "rm.precision=auto"]
    _bf16_units("none")(monkeypatch)
    first = clip(store, tmp_path)
    first.embed_images(frames)
    first.close()
    _bf16_units("amx_bf16")(monkeypatch)
    _assert_miss_and_fresh(clip(store, tmp_path), frames)


@pytest.mark.parametrize("change", TEXT_SIDE_CHANGES, ids=[" ".join(c) for c in TEXT_SIDE_CHANGES])
def test_a_changed_text_side_reads_the_stored_embeddings(tmp_path, frames, base_store, change):
    root, base_dir = base_store
    changed = clip([f"rm.embedding_store={root}", *change], tmp_path)
    assert changed.store.dir == base_dir
    rewards = changed.rewards_from_embeddings(changed.embed_images(frames))
    assert changed.stats["embedding_store_hits"] == len(frames) and changed.stats["image_forwards"] == 0
    # the rewards of this prompt on embeddings computed now, without the store
    np.testing.assert_array_equal(rewards, changed.rewards_from_embeddings(changed._encode_images(frames)))


def test_the_image_identity_is_the_rm_identity_less_its_text_side():
    """Derived, not listed: every rm key but TEXT_SIDE counts, a new one included; keys that
    only change how the model runs do not."""
    identity = reward_identity(compose(BASE))
    base = image_identity(identity)
    assert {f"rm.{k}" for k in identity["rm"]} - {f"rm.{k}" for k in base["rm"]} == set(TEXT_SIDE)
    assert image_identity(reward_identity(compose(BASE + ["+rm.new_key=1"]))) != base
    for runtime in ("rm.embedding_store=/elsewhere", "rm.batch_size=2", "device=cuda"):
        assert image_identity(reward_identity(compose(BASE + [runtime]))) == base, runtime


def test_two_writers_at_once_and_a_reader_that_sees_only_complete_shards(tmp_path):
    shards, rows, dim = 8, 1000, 128  # 0.5 MB a shard: each write takes a while
    ctx = multiprocessing.get_context("spawn")
    barrier = ctx.Barrier(3)
    writers = [ctx.Process(target=write_shards, args=(tmp_path, w, barrier, shards, rows, dim)) for w in "ab"]
    for p in writers:
        p.start()
    reader = EmbeddingStore(tmp_path, {"test": "concurrent"})
    barrier.wait()
    seen = []
    while any(p.is_alive() for p in writers):
        reader.refresh()
        seen.append(len(reader))
        time.sleep(0.001)
    for p in writers:
        p.join()
        assert p.exitcode == 0
    reader.refresh()
    assert len(reader) == 2 * shards * rows and seen == sorted(seen)
    assert all(n % rows == 0 for n in seen)  # whole shards only
    keys = [f"{w}-{s}-{s * rows + i}" for w in "ab" for s in range(shards) for i in range(rows)]
    np.testing.assert_array_equal(np.stack(reader.get(keys)), expected_rows(keys, dim))
    assert not [p for p in reader.dir.iterdir() if p.suffix == ".tmp"]  # every write was renamed


def test_a_write_that_died_leaves_nothing_a_reader_takes(tmp_path):
    store = EmbeddingStore(tmp_path, {"test": "crash"})

    def dies(f):
        f.write(b"PK\x03\x04 half a zip")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_atomically(store.dir / "0-1-dead.npz", dies)
    (store.dir / ".0-2-killed.npz.9.abc.tmp").write_bytes(b"PK\x03\x04 a writer killed mid-write")
    store.put(["k-1"], np.ones((1, 4)))
    store.flush()
    fresh = EmbeddingStore(tmp_path, {"test": "crash"})
    assert len(fresh) == 1 and fresh.get(["k-1"])[0].tolist() == [1.0] * 4
    assert store_key(np.zeros((2, 2, 3), np.uint8)) != store_key(np.zeros((3, 2, 2), np.uint8))


@pytest.mark.parametrize(
    "overrides, match",
    [(["rm.embedding_store=''"], "rm.embedding_store='': allowed: a directory")],
)
def test_a_bad_store_setting_is_a_one_line_config_error(tmp_path, overrides, match):
    with pytest.raises(ConfigError, match=match):
        clip(overrides, tmp_path)


def test_the_store_needs_the_runs_identity(tmp_path):
    from vlmrm_exp.rewards.clip import CLIPReward

    with pytest.raises(ConfigError, match="rm.embedding_store needs the run's reward identity"):
        CLIPReward(
            None,
            model="vlmrm-tiny",
            pretrained=None,
            random_weights=True,
            goal="a pole",
            embedding_store=str(tmp_path),
        )


def test_a_warm_landscape_job_runs_no_image_forward(tmp_path):
    """Jobs of a prompt and an alpha search (task=landscape): the first encodes the frames once; a
    job with a new prompt builds the model for that prompt only; a job that changes only alpha
    builds no model at all. Their rewards are the store-off jobs' exactly."""
    job = ["task=landscape", "task.points=6", f"rm.embedding_store={tmp_path / 'store'}"]
    stored = {"image_forwards": 0, "embedding_store_hits": 7, "embedding_store_misses": 0}
    cold = run(compose(BASE + job), tmp_path / "cold")
    assert cold["rm_stats"] == {
        "image_forwards": 1,
        "model_builds": 1,
        "embedding_store_hits": 0,
        "embedding_store_misses": 7,
    }
    new_prompt = ["rm.goal=a pole upright", "rm.alpha=0.25"]
    warm = run(compose(BASE + job + new_prompt), tmp_path / "warm")
    assert warm["rm_stats"] == {**stored, "model_builds": 1}  # for its goal's text embedding
    alpha_only = run(compose(BASE + job + ["rm.alpha=0.25"]), tmp_path / "alpha")
    assert alpha_only["rm_stats"] == {**stored, "model_builds": 0}
    for stored_job, overrides in ((warm, new_prompt), (alpha_only, ["rm.alpha=0.25"])):
        off = run(compose(BASE + job[:2] + overrides), tmp_path / f"off{len(overrides)}")
        assert stored_job["rewards"] == off["rewards"]
        assert off["rm_stats"] == {"image_forwards": 1, "model_builds": 1}
    assert json.loads((tmp_path / "warm" / "landscape.json").read_text())["rm_stats"] == warm["rm_stats"]


@pytest.mark.slow
def test_the_12_job_prompt_search_encodes_each_frame_once(tmp_path):
    """The real multirun command: one job runs the image forward, the other 11 read the store."""
    sweep, store = tmp_path / "sweep", tmp_path / "store"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "vlmrm_exp",
            "-m",
            "experiment=prompt_search",
            "task=landscape",
            "env=cartpole",
            "rm=clip_tiny",
            "task.points=5",
            "verbose=false",
            f"rm.embedding_store={store}",
            f"hydra.sweep.dir={sweep}",
        ],
        cwd=REPO,
        env=dict(os.environ, HF_HUB_OFFLINE="1"),
        check=True,
        capture_output=True,
    )
    jobs = sorted((p.parent for p in sweep.glob("*/landscape.json")), key=lambda d: int(d.name.split("_")[0]))
    stats = [json.loads((d / "landscape.json").read_text())["rm_stats"] for d in jobs]
    assert len(stats) == 12 and sum(s["image_forwards"] for s in stats) == 1
    assert sum(s["embedding_store_hits"] for s in stats) == 11 * 5
    # a job builds the model only when it brings a prompt no earlier job embedded
    seen, builds = set(), []
    for d in jobs:
        rm = OmegaConf.load(d / ".hydra" / "config.yaml").rm
        texts = {rm.goal, rm.baseline}
        builds.append(int(bool(texts - seen)))
        seen |= texts
    assert [s["model_builds"] for s in stats] == builds and 0 < sum(builds) < 12


def test_two_encoders_under_one_run_identity_keep_their_own_stores(tmp_path, second_architecture):
    """Members of rm=ensemble are built with the run's setup, whose identity node is the whole
    ensemble's: each CLIP keys its store by its own model and pretrained tag too."""
    from dataclasses import replace

    from vlmrm_exp.rewards.clip import CLIPReward

    cfg = compose([*BASE, f"rm.embedding_store={tmp_path / 'store'}"])
    setup = reward_setup(cfg, tmp_path, None)
    kwargs = {k: v for k, v in OmegaConf.to_container(cfg.rm, resolve=True).items() if k != "_target_"}
    a = CLIPReward(setup=setup, **kwargs)
    b = CLIPReward(setup=replace(setup), **{**kwargs, "model": second_architecture})
    assert a.store.dir != b.store.dir and a.store.dir.parent == b.store.dir.parent
    a.close()
    b.close()
