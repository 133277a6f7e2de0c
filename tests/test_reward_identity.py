"""One reward identity (vlmrm_exp/rewards/identity.py) guards resume and keys reward tables.

Each part of what a reward means is changed in turn against a checkpoint written under the
base config: resume refuses in one line naming that key. Keys that only change where or how
fast the model runs are accepted. (A real run that writes and then refuses a checkpoint is
tests/test_checkpoint.py::test_checkpoint_of_another_config_is_refused.)
"""

from __future__ import annotations

import json
import zipfile

import pytest

from tests.conftest import compose
from vlmrm_exp.errors import ConfigError
from vlmrm_exp.learn.checkpoint import FORMAT_VERSION, resume_identity
from vlmrm_exp.rewards.identity import reward_identity
from vlmrm_exp.rewards.table import table_key
from vlmrm_exp.run import find_resume_checkpoint

VLM = ["env=cartpole", "rm=vlm_tiny", "rm.backend=transformers"]
VLLM = ["env=cartpole", "rm=vlm_tiny", "rm.backend=vllm"]
CLIP = ["env=cartpole", "rm=clip_tiny"]
FETCH = ["env=fetch_reach", "rm=depth_blind", "camera=front"]

# (base config, the change, the key the refusal must name)
REFUSED = [
    # the three resumes the consolidation issue measured as accepted
    (VLM, "few_shot=none", "few_shot.examples"),
    (VLM, "rm.logprobs=true", "rm.logprobs"),
    (VLM, "prompt.vlm.objective=Balance the pole", "prompt.vlm.objective"),
    (VLM, "rm.mode=relative", "rm.mode"),
    (VLM, "rm.fallback=0", "rm.fallback"),
    (VLM, "rm.max_tokens=6", "rm.max_tokens"),
    (VLM, "rm.transformers.dtype=bfloat16", "rm.transformers.dtype"),
    (VLLM, "rm.vllm.jpeg_quality=50", "rm.vllm.jpeg_quality"),
    (VLLM, "rm.vllm.server.extra_flags=[--kv-cache-dtype,fp8]", "rm.vllm.server.extra_flags"),
    (VLLM, "rm.vllm.server.quantization=fp8", "rm.vllm.server.quantization"),
    # tensor parallelism splits the matmuls: a greedy answer may change
    (VLLM, "rm.vllm.server.parallel={tensor:2,data:1}", "resolved.rm.vllm.server.tensor_parallel"),
    (VLM, "rm.tiny_processor=real", "rm.tiny_processor"),
    (VLLM, "rm.vllm.served_model_name=other", "rm.vllm.served_model_name"),
    (VLM, "scoring.every_k=2", "scoring.every_k"),
    (VLM, "scoring.fill=extrapolate", "scoring.fill"),
    (VLM, "env.render_size=[112,112]", "env.render_size"),
    (CLIP, "rm.pretrained=openai", "rm.pretrained"),
    (CLIP, "rm.precision=bf16", "rm.precision"),
    (CLIP, "rm.alpha=0.25", "rm.alpha"),
    (CLIP, "rm.goal=a pole", "rm.goal"),
    (CLIP, "scoring.gt_mix=0.5", "scoring.gt_mix"),
    (CLIP, "scoring.cache_size=16", "scoring.cache_size"),
    (FETCH, "env.success.threshold=0.1", "env.success.threshold"),
    (FETCH, "camera=side", "camera.name"),
    (FETCH, "env.views.front.azimuth=170", "camera.views.front.azimuth"),
    (FETCH, "scoring.views=[front,side]", "scoring.views"),
    (FETCH, "rm.scale=2", "rm.scale"),
    (FETCH, "env.normalize_obs=false", "env.normalize_obs"),
    # what the learner was built with
    (FETCH, "algo=ddpg", "algo._target_"),
    (FETCH, "env.algo_kwargs.sac.gamma=0.9", "env.algo_kwargs.sac.gamma"),
    (FETCH, "seed=1", "seed"),
    (FETCH, "n_envs=4", "n_envs"),
]

# Changes of where, how long or how fast a run goes: resume accepts them.
ACCEPTED = [
    (VLM, "total_timesteps=999"),
    (VLM, "rm.transformers.batch_size=4"),
    (VLM, "rm.transformers.device=cpu"),
    (VLM, "rm.log_answers=true"),
    (VLM, "rm.tiny_dir=/tmp/elsewhere"),
    (VLM, "rm.vllm.timeout_s=5"),
    (VLM, "rm.vllm.server.port=8123"),
    (VLM, "rm.vllm.endpoints=[http://127.0.0.1:9000/v1]"),
    (VLLM, "rm.vllm.server.parallel={tensor:1,data:2}"),  # replicas compute alike
    (VLM, "+rm.card={params_b:1.0,dtype:float32}"),
    (CLIP, "device=cpu"),
    (CLIP, "rm.batch_size=8"),
    (CLIP, "rm.embedding_store=/tmp/embeddings"),
    (FETCH, "env.vec_env=subproc"),
    (FETCH, "eval.n_episodes=7"),
    (FETCH, "torch_threads=2"),
    (FETCH, "task.checkpoint.every=50"),
]


@pytest.fixture(scope="module")
def checkpoint_of(tmp_path_factory):
    """Base config -> a run dir whose checkpoint's meta is what ``checkpoint.write`` stores for it
    (written once per base: composing is the cost of these tests)."""
    dirs = {}

    def make(base: list[str]):
        if tuple(base) not in dirs:
            run_dir = tmp_path_factory.mktemp("run")
            meta = {"version": FORMAT_VERSION, "num_timesteps": 10, "final": False}
            meta["identity"] = resume_identity(compose(base))
            with zipfile.ZipFile(run_dir / "checkpoint.zip", "w") as zf:
                zf.writestr("meta.json", json.dumps(meta))
            assert find_resume_checkpoint(compose(base), run_dir) is not None  # unchanged: resumes
            dirs[tuple(base)] = run_dir
        return dirs[tuple(base)]

    return make


@pytest.mark.parametrize("base,change,key", REFUSED, ids=[c for _, c, _ in REFUSED])
def test_resume_refuses_a_changed_reward_in_one_line_naming_the_key(base, change, key, checkpoint_of):
    run_dir = checkpoint_of(base)
    with pytest.raises(ConfigError) as refused:
        find_resume_checkpoint(compose(base + [change]), run_dir)
    message = str(refused.value)
    assert message.startswith(f"{key}=") and "was trained with" in message, message
    assert "\n" not in message


@pytest.mark.parametrize("base,change", ACCEPTED, ids=[c for _, c in ACCEPTED])
def test_resume_accepts_what_only_changes_how_the_run_goes(base, change, checkpoint_of):
    assert find_resume_checkpoint(compose(base + [change]), checkpoint_of(base)) is not None


def test_the_table_key_is_the_identity_less_the_keys_applied_around_the_table():
    states = [{"taxi_row": 0}]

    def key(*overrides):
        return table_key(reward_identity(compose(["env=taxi", "rm=vlm_tiny", *overrides])), states, None)

    base = key()
    # what the tabled model answers: a new table
    for change in ("few_shot=none", "prompt.vlm.objective=Drive", "rm.logprobs=true", "rm.fallback=0"):
        assert key(change) != base, change
    # applied to the table's rewards, or only how the run goes: the same table
    for change in (
        "scoring.every_k=2",
        "scoring.gt_mix=0.5",
        "scoring.gt_scale=2",
        "env.n_envs=3",  # in the env node, but runtime-only
        "env.total_timesteps=9",
        "rm.log_answers=true",
    ):
        assert key(change) == base, change


def test_an_auto_precision_counts_as_what_it_resolves_to_here(checkpoint_of, monkeypatch):
    """rm.precision=auto is bf16 on a CPU with bf16 units and fp32 without: a checkpoint written
    on one kind of machine is not resumed on the other (the stored "auto" alone would agree)."""
    from vlmrm_exp import device

    base = ["env=cartpole", "rm=clip_tiny", "rm.precision=auto", "device=cpu"]
    monkeypatch.setattr(device, "cpu_bf16_units", lambda: "amx_bf16")
    run_dir = checkpoint_of(base)
    monkeypatch.setattr(device, "cpu_bf16_units", lambda: "none")
    with pytest.raises(
        ConfigError, match=r"^resolved.rm.precision=fp32: .* with resolved.rm.precision=bf16;"
    ):
        find_resume_checkpoint(compose(base), run_dir)


def test_random_weights_make_the_seed_part_of_the_reward():
    """CLIP's declared random weights are drawn from the run's seed: a table of seed 0's random
    model must not serve seed 1; real weights do not depend on the seed."""
    from vlmrm_exp.rewards.identity import table_identity

    def table(rm: str, seed: int) -> dict:
        return table_identity(reward_identity(compose(["env=minigrid", f"rm={rm}", f"seed={seed}"])))

    assert table("clip_tiny", 0) != table("clip_tiny", 1)
    assert table("clip_tiny", 0)["resolved"]["seed"] == 0
    assert table("clip", 0) == table("clip", 1)


def test_parallel_auto_counts_the_tensor_parallel_size_it_plans_for_the_visible_gpus(
    checkpoint_of, monkeypatch
):
    """Gemma-3-27B bf16 plans tensor 2 on 4 x 48 GiB and tensor 1 (data 4) on 4 x 80 GiB: a run
    checkpointed on the one is not resumed on the other, and on the same cards it is."""
    from vlmrm_exp import device

    base = ["env=fetch_reach", "camera=front", "rm=gemma3"]
    monkeypatch.setattr(device, "gpu_inventory", lambda: (4, 48.0, "A6000"))
    run_dir = checkpoint_of(base)
    assert find_resume_checkpoint(compose(base), run_dir) is not None
    monkeypatch.setattr(device, "gpu_inventory", lambda: (4, 80.0, "H100"))
    with pytest.raises(
        ConfigError,
        match=r"^resolved.rm.vllm.server.tensor_parallel=1: .* with resolved.rm.vllm.server.tensor_parallel=2;",
    ):
        find_resume_checkpoint(compose(base), run_dir)
