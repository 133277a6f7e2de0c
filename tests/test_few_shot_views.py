"""Few-shot examples from the camera that renders the query, labelled for that camera (real
rendering, the tiny random Qwen2.5-VL through the real transformers code), and the preview task."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from tests.conftest import compose
from vlmrm_exp.config import ConfigError
from vlmrm_exp.render import StateRenderer
from vlmrm_exp.rewards import RewardBatch, build_reward_model
from vlmrm_exp.rewards.setup import reward_setup
from vlmrm_exp.rewards.vlm import tiny
from vlmrm_exp.rewards.vlm.backend import VLMAnswer
from vlmrm_exp.run import run

SIDE = {"name": "side", "azimuth": 90.0, "elevation": -20.0, "distance": 1.6, "lookat": [1.3, 0.75, 0.55]}
FRONT = {**SIDE, "name": "front", "azimuth": 180.0}


@pytest.fixture(scope="module")
def tiny_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("tiny_models")
    tiny.build("qwen25_vl", root)
    return root


def _pixel_distance(cam: dict, a, b, size=224, fovy=45.0) -> float:
    """A pinhole projection written out here (MuJoCo's free camera), not vlmrm_exp's Camera."""
    az, el = math.radians(cam["azimuth"]), math.radians(cam["elevation"])
    f = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    up = np.array([-math.sin(el) * math.cos(az), -math.sin(el) * math.sin(az), math.cos(el)])
    right = np.cross(f, up)
    pos = np.asarray(cam["lookat"]) - cam["distance"] * f
    focal = size / 2 / math.tan(math.radians(fovy) / 2)

    def uv(p):
        r = np.asarray(p) - pos
        return np.array([focal * (r @ right) / (r @ f), -focal * (r @ up) / (r @ f)])

    return float(np.linalg.norm(uv(a) - uv(b)))


def test_a_side_query_gets_examples_rendered_and_labelled_from_the_side(tiny_root, tmp_path):
    cfg = compose(["env=fetch_reach", "camera=split", "rm=vlm_tiny", f"rm.tiny_dir={tiny_root}"])
    renderer = StateRenderer(cfg)
    env = renderer.env(0)
    landed = []  # where each example's gripper actually landed (read once per example, all views)
    context = env.context
    env.context = lambda: (c := context(), landed.append(c))[0]
    model = build_reward_model(cfg.rm, reward_setup(cfg, tmp_path, renderer))
    env.context = context
    try:
        assert [v.name for v in model.conversation.views] == ["front", "side"]
        sent = []
        model.backend.generate = lambda reqs: (sent.extend(reqs), [VLMAnswer("-3") for _ in reqs])[1]
        frame = renderer([{"gripper": [1.3, 0.7, 0.5]}])
        ctx = {"env_index": 0, "episode_step": 0, "episode_start": True, "camera": SIDE}
        model.score(RewardBatch(frame, [ctx], np.zeros(1)))
        messages = sent[0].messages
        examples = list(cfg.few_shot.examples)
        assert len(messages) == 1 + 2 * len(examples) + 1
        for k, ex in enumerate(examples):
            image = messages[1 + 2 * k]["content"][0]["image"].astype(float)
            state = dict(ex.state)
            side = np.abs(image - renderer([{**state, "camera": SIDE}])[0]).mean()
            front = np.abs(image - renderer([{**state, "camera": FRONT}])[0]).mean()
            assert side < front / 2, k  # drawn from the side (re-rendered poses differ a little)
            g, t = landed[k]["gripper"], landed[k]["target"]
            assert messages[2 + 2 * k]["content"][0]["text"] == str(round(-_pixel_distance(SIDE, g, t))), k
        # A front query gets the front set, whose labels are the config's own (front) ones.
        model.score(RewardBatch(frame, [{**ctx, "camera": FRONT}], np.zeros(1)))
        front_labels = [m["content"][0]["text"] for m in sent[1].messages[2:-1:2]]
        assert front_labels == [str(ex.reward) for ex in examples]
        # camera=random draws views no set was rendered from: the nearest static view's set.
        for azimuth, view in ((100.0, "side"), (170.0, "front"), (250.0, "front")):
            drawn = {**SIDE, "name": f"random_az{azimuth:.0f}", "azimuth": azimuth, "elevation": -30.0}
            assert model.conversation.prefix_for(drawn) is model.conversation.prefixes[view]
        # the run dir has the study's Figure 3 for this run, one block per view
        doc = json.loads((tmp_path / "few_shot_messages.json").read_text())
        assert list(doc["views"]) == ["front", "side"] and (tmp_path / "few_shot.png").is_file()
        assert doc["example_labels"]["side"] == [m["content"][0]["text"] for m in messages[2:-1:2]]
    finally:
        model.close()
        renderer.close()


def test_one_shared_example_set_as_the_study_describes_it(tiny_root, tmp_path):
    """few_shot.labels=null under camera=split: one example set, rendered from the few-shot
    config's own camera (front) with its own labels, in front of every query, side ones too."""
    cfg = compose(
        ["env=fetch_reach", "camera=split", "rm=vlm_tiny", f"rm.tiny_dir={tiny_root}", "few_shot.labels=null"]
    )
    renderer = StateRenderer(cfg)
    model = build_reward_model(cfg.rm, reward_setup(cfg, tmp_path, renderer))
    try:
        assert model.conversation.prefixes == {}
        sent = []
        model.backend.generate = lambda reqs: (sent.extend(reqs), [VLMAnswer("-3") for _ in reqs])[1]
        frame = renderer([{"gripper": [1.3, 0.7, 0.5]}])
        ctx = {"env_index": 0, "episode_step": 0, "episode_start": True}
        for cam in (SIDE, FRONT):
            model.score(RewardBatch(frame, [{**ctx, "camera": cam}], np.zeros(1)))
        examples = list(cfg.few_shot.examples)
        side, front = (r.messages[:-1] for r in sent)
        assert [m["content"][0]["text"] for m in side[2::2]] == [str(ex.reward) for ex in examples]
        for k, ex in enumerate(examples):
            image = side[1 + 2 * k]["content"][0]["image"]
            assert np.array_equal(image, front[1 + 2 * k]["content"][0]["image"]), k
            drawn = image.astype(float)
            state = dict(ex.state)
            from_front = np.abs(drawn - renderer([{**state, "camera": FRONT}])[0]).mean()
            from_side = np.abs(drawn - renderer([{**state, "camera": SIDE}])[0]).mean()
            assert from_front < from_side / 2, k
    finally:
        model.close()
        renderer.close()


def test_few_shot_preview_needs_no_model_and_writes_the_message_structure(tmp_path):
    result = run(compose(["task=few_shot_preview", "env=cartpole"]), tmp_path)
    cfg = compose(["env=cartpole"])
    assert result["views"] == ["env view"] and result["n_examples"] == len(cfg.few_shot.examples)
    assert result["example_labels"]["env view"] == [
        f"{ex.reward:.2f}".rstrip("0").rstrip(".") for ex in cfg.few_shot.examples
    ]
    doc = json.loads((tmp_path / "few_shot_messages.json").read_text())
    messages = doc["views"]["env view"]
    # system, then (user: image + question, assistant: the label) per example, then the query
    assert [m["role"] for m in messages] == ["system"] + ["user", "assistant"] * 14 + ["user"]
    assert messages[1]["content"][0] == {"type": "image", "image": "example image 1 (224x224)"}
    assert messages[-1]["content"][0] == {"type": "image", "image": "QUERY: the frame to score"}
    assert "## view: env view" in (tmp_path / "few_shot_messages.md").read_text()
    from PIL import Image

    assert Image.open(tmp_path / "few_shot.png").size[0] == 7 * (168 + 8)
    # relative mode: pairs, two images per turn, the earlier one first
    run(compose(["task=few_shot_preview", "env=cartpole", "task.mode=relative"]), tmp_path / "rel")
    rel = json.loads((tmp_path / "rel" / "few_shot_messages.json").read_text())["views"]["env view"]
    assert [p["image"] for p in rel[1]["content"] if p["type"] == "image"] == [
        "example image 1 (224x224)",
        "example image 2 (224x224)",
    ]


def test_few_shot_preview_without_examples_is_one_line(tmp_path):
    with pytest.raises(ConfigError, match="few_shot=none has no examples"):
        run(compose(["task=few_shot_preview", "env=cartpole", "few_shot=none"]), tmp_path)
