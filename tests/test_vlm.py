"""Autoregressive VLM reward models with tiny random-weight models built offline here: the real
transformers code (processor, chat template, image tokens, batched generate, log-probabilities),
real rendering of the few-shot examples, absolute and relative modes, parsing and fallbacks."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import compose
from vlmrm_exp.config import ConfigError
from vlmrm_exp.rewards import RewardBatch, RewardModelUnavailable
from vlmrm_exp.rewards.scorer import Scorer
from vlmrm_exp.rewards.vlm import tiny
from vlmrm_exp.rewards.vlm.backend import (
    BACKENDS,
    TokenStep,
    VLMAnswer,
    VLMBackend,
    VLMRequest,
    expected_number,
)
from vlmrm_exp.rewards.vlm.modes import Absolute, Relative, Scale, mode_of
from vlmrm_exp.rewards.vlm.parsing import Fallback, parse_number
from vlmrm_exp.run import run

FAMILIES = ("qwen25_vl", "gemma3")


@pytest.fixture(scope="session")
def tiny_root(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("tiny_models")
    for family in FAMILIES:
        tiny.build(family, root)
    return root


def _model(overrides: list[str], run_dir: Path):
    cfg = compose(overrides)
    scorer = Scorer(cfg, run_dir)
    renderer, model = scorer.renderer, scorer.model
    return cfg, renderer, model


def _batch(frames: np.ndarray, step: int, start: bool | None = None) -> RewardBatch:
    ctxs = [
        {"env_index": i, "episode_step": step, "episode_start": step == 0 if start is None else start}
        for i in range(len(frames))
    ]
    return RewardBatch(frames, ctxs, np.zeros(len(frames)))


def _record(model) -> list[tuple]:
    """Wraps the model's backend: every generate call's (requests, answers) is kept, the real
    backend still answers."""
    calls, generate = [], model.backend.generate

    def recording(requests):
        answers = generate(requests)
        calls.append((list(requests), list(answers)))
        return answers

    model.backend.generate = recording
    return calls


def _images(request) -> list[np.ndarray]:
    """The images of a request's query (its last message), in order."""
    return [p["image"] for p in request.messages[-1]["content"] if p["type"] == "image"]


def _read(answer, low: float, high: float, previous: float, logprobs: bool = False) -> float:
    """What the docs say an answer scores: its number (the expected value with logprobs)
    clipped to [low, high], else the fallback `previous`."""
    value = (
        None
        if answer.error
        else (answer.expected if logprobs and answer.expected is not None else parse_number(answer.text))
    )
    return previous if value is None else min(max(float(value), low), high)


# ---- the tiny models


@pytest.mark.parametrize("family", FAMILIES)
def test_tiny_model_is_small_declared_random_and_built_once(tiny_root, family):
    path = Path(tiny.build(family, tiny_root))
    size = sum(f.stat().st_size for f in path.rglob("*") if f.is_file())
    assert size < 5 * 2**20
    assert json.loads((path / "config.json").read_text())["random_weights"] is True
    assert "RANDOM WEIGHTS" in (path / "README.md").read_text()
    stamp = (path / "model.safetensors").stat().st_mtime
    started = time.time()
    assert tiny.build(family, tiny_root) == str(path)
    assert time.time() - started < 0.5 and (path / "model.safetensors").stat().st_mtime == stamp


# ---- the transformers backend end to end


@pytest.mark.parametrize("family", FAMILIES)
def test_absolute_few_shot_scores_a_batch_on_the_scale(tiny_root, tmp_path, family):
    cfg, renderer, model = _model(
        [
            "env=cartpole",
            "rm=vlm_tiny",
            f"rm.tiny={family}",
            f"rm.tiny_dir={tiny_root}",
            "few_shot=cartpole",
            "rm.log_answers=true",
        ],
        tmp_path,
    )
    try:
        n_shots = len(cfg.few_shot.examples)
        prefix = model.conversation.prefix
        assert len(prefix) == 1 + 2 * n_shots  # the instructions, then one user/assistant turn per example
        assert sum(p["type"] == "image" for m in prefix for p in m["content"]) == n_shots
        assert prefix[2]["content"][0]["text"] == model.conversation.scale.format(
            cfg.few_shot.examples[0].reward
        )
        frames = renderer([{"pole_angle": 0.0}, {"pole_angle": 0.15}, {"cart_position": 1.0}])
        calls = _record(model)
        rewards = model.score(_batch(frames, 3))
        assert rewards.shape == (3,) and rewards.dtype == np.float32
        # one generate call for all envs; each request is the shared prefix (the very same
        # message objects) and the env's own frame
        ((requests, answers),) = calls
        assert len(requests) == 3
        for request, frame in zip(requests, frames):
            assert len(request.messages) == len(prefix) + 1
            assert all(a is b for a, b in zip(request.messages, prefix))
            (shown,) = _images(request)
            assert np.array_equal(shown, frame)
            assert request.messages[-1]["content"][-1]["text"] == cfg.prompt.vlm.absolute.query
            assert request.regex == cfg.prompt.vlm.absolute.regex and not request.logprobs
        # each env's reward is its own answer's number clipped to [0, 1] (fallback: the scale's low)
        want = [_read(a, 0.0, 1.0, previous=0.0) for a in answers]
        np.testing.assert_array_equal(rewards, np.float32(want))
        assert model.stats["calls"] == 3 and model.stats["backend_errors"] == 0
        assert model.stats["parse_failures"] == sum(parse_number(a.text) is None for a in answers)
        lines = [json.loads(x) for x in (tmp_path / "vlm_answers.jsonl").read_text().splitlines()]
        assert len(lines) == 4 and len(lines[0]["prefix"]) == len(prefix)
        assert [x["answer"] for x in lines[1:]] == [a.text for a in answers]
        assert [x["reward"] for x in lines[1:]] == [float(r) for r in rewards]
        # constrained decoding: answers spell numbers only
        assert all(set(x["answer"]) <= set("0123456789-.") for x in lines[1:])
    finally:
        model.close()
        renderer.close()


def test_relative_mode_compares_with_the_frame_offset_steps_back(tiny_root, tmp_path):
    cfg, renderer, model = _model(
        [
            "env=cartpole",
            "rm=vlm_tiny",
            f"rm.tiny_dir={tiny_root}",
            "few_shot=cartpole",
            "rm.mode=relative",
            "rm.offset=3",
            "rm.logprobs=true",
        ],
        tmp_path,
    )
    try:
        assert len(model.conversation.prefix) == 1 + 2 * len(cfg.few_shot.pairs)
        # a distinct frame for every env and step: env 0 plays steps 0-2 (a), then a new episode's
        # steps 0-2 (c); env 1 plays steps 0-5 of one episode (b)
        shots = renderer([{"cart_position": -1.1 + 0.2 * k, "pole_angle": 0.01 * k} for k in range(12)])
        assert len({x.tobytes() for x in shots}) == 12
        a, b, c = shots[0:3], shots[3:9], shots[9:12]
        calls = _record(model)
        previous = [0.0, 0.0]

        def step(items):
            """items: per env (frame, episode_step); returns the frames each env was shown."""
            ctxs = [
                {"env_index": i, "episode_step": t, "episode_start": t == 0} for i, (_, t) in enumerate(items)
            ]
            before = len(calls)
            rewards = model.score(RewardBatch(np.stack([x for x, _ in items]), ctxs, np.zeros(len(items))))
            requests, answers = calls[-1] if len(calls) > before else ([], [])
            shown, k = [], 0
            for i, (_, t) in enumerate(items):
                if t == 0:  # nothing earlier in the episode: no change, no model call
                    assert rewards[i] == 0.0
                    previous[i] = 0.0
                    shown.append(None)
                    continue
                # the answer's expected value (or number), clipped to [-1, 1]; the fallback: the previous reward
                assert rewards[i] == np.float32(_read(answers[k], -1.0, 1.0, previous[i], logprobs=True))
                previous[i] = float(rewards[i])
                assert requests[k].choices == {"-1": -1.0, "0": 0.0, "1": 1.0} and requests[k].logprobs
                shown.append(_images(requests[k]))
                k += 1
            assert k == len(requests)
            return shown

        def same(shown, *frames):
            return len(shown) == len(frames) and all(np.array_equal(x, y) for x, y in zip(shown, frames))

        assert step([(a[0], 0), (b[0], 0)]) == [None, None] and model.stats["calls"] == 0
        # offset 3: the newest frame at least 3 steps back, else the episode's oldest; earlier frame first
        shown = step([(a[1], 1), (b[1], 1)])
        assert same(shown[0], a[0], a[1]) and same(shown[1], b[0], b[1])
        shown = step([(a[2], 2), (b[2], 2)])
        assert same(shown[0], a[0], a[2]) and same(shown[1], b[0], b[2])  # the oldest, not step 1's
        shown = step([(c[0], 0), (b[3], 3)])  # env 0 starts a new episode, env 1 goes on
        assert shown[0] is None and same(shown[1], b[0], b[3])
        shown = step([(c[1], 1), (b[4], 4)])
        assert same(shown[0], c[0], c[1]) and same(shown[1], b[1], b[4])  # step 4 shows step 1's frame
        shown = step([(c[2], 2), (b[5], 5)])
        assert same(shown[0], c[0], c[2]) and same(
            shown[1], b[2], b[5]
        )  # env 0: its new episode's frames only
        assert model.stats["calls"] == 9
    finally:
        model.close()
        renderer.close()


def test_logprob_expected_value_is_a_smooth_score_on_the_scale(tiny_root, tmp_path):
    _, renderer, model = _model(
        [
            "env=pendulum",
            "rm=vlm_tiny",
            "rm.tiny=gemma3",
            f"rm.tiny_dir={tiny_root}",
            "rm.logprobs=true",
            "rm.log_answers=true",
        ],
        tmp_path,
    )
    try:
        rewards = model.score(_batch(renderer([{"angle": 0.0}, {"angle": 3.0}]), 1))
        assert np.all((rewards >= 0.0) & (rewards <= 1.0))
        lines = [json.loads(x) for x in (tmp_path / "vlm_answers.jsonl").read_text().splitlines()[1:]]
        assert all(x["expected"] is not None for x in lines)
    finally:
        model.close()
        renderer.close()


def test_fetch_reach_examples_render_from_their_own_camera(tiny_root, tmp_path):
    cfg, renderer, model = _model(
        [
            "env=fetch_reach",
            "camera=random",
            "rm=vlm_tiny",
            f"rm.tiny_dir={tiny_root}",
            "few_shot=fetch_reach",
        ],
        tmp_path,
    )
    try:
        ex = cfg.few_shot.examples[4]
        shown = model.conversation.prefix[1 + 2 * 4]["content"][0]["image"]
        state = {**ex.state, "camera": dict(cfg.few_shot.camera)}
        # (rendered again after other states the arm's pose differs a little, the view does not)
        front = np.abs(shown.astype(float) - renderer([state])[0]).mean()
        run_camera = np.abs(shown.astype(float) - renderer([dict(ex.state)])[0]).mean()
        assert front < run_camera / 2
        assert model.conversation.scale.integer and model.conversation.scale.format(-37.0) == "-37"
    finally:
        model.close()
        renderer.close()


# ---- parsing and fallbacks


@pytest.mark.parametrize(
    "text,value",
    [
        ("0.85", 0.85),
        ("-23", -23.0),
        ("Reward: -41 pixels", -41.0),
        ("+1", 1.0),
        ("\u22125", -5.0),
        (".5", 0.5),
        ("1,5", 1.5),
        ("reward=0.3, maybe 0.4", 0.3),
        ("  7\n", 7.0),
        ("", None),
        (None, None),
        ("no idea", None),
        ("-", None),
        ("...", None),
    ],
)
def test_parse_number(text, value):
    got = parse_number(text)
    assert got == value if value is None else math.isclose(got, value)


def test_fallback_spec():
    assert Fallback("previous").value(0.7) == 0.7
    assert Fallback(-1).value(0.7) == -1.0
    with pytest.raises(ConfigError, match="rm.fallback"):
        Fallback("zero")


class ScriptedBackend(VLMBackend):
    """Stands in for a model that misbehaves in ways a tiny random one cannot be made to:
    garbage, out-of-range numbers, failed requests."""

    script = ("0.4", "garbage", "5", None, "-0.5", "0.25")

    def __init__(self, model, max_images, run_dir, seed, **kwargs):
        self.answers = iter(self.script)
        self.requests: list = []  # every request, in order

    def generate(self, requests):
        out = []
        for request in requests:
            self.requests.append(request)
            text = next(self.answers)
            out.append(VLMAnswer(error="HTTP 500") if text is None else VLMAnswer(text=text))
        return out


@pytest.mark.parametrize("fallback,expected_fallback", [("previous", 0.4), ("0.1", 0.1)])
def test_bad_answers_take_the_fallback_are_counted_and_clipped(
    tiny_root, tmp_path, monkeypatch, fallback, expected_fallback
):
    monkeypatch.setitem(BACKENDS, "scripted", f"{__name__}.ScriptedBackend")
    _, renderer, model = _model(
        [
            "env=cartpole",
            "rm=vlm_tiny",
            f"rm.tiny_dir={tiny_root}",
            "rm.backend=scripted",
            f"rm.fallback={fallback}",
        ],
        tmp_path,
    )
    try:
        frame = renderer([{}])
        got = [float(model.score(_batch(frame, s))[0]) for s in range(6)]
        # 0.4; garbage -> fallback; 5 -> clipped to 1; HTTP error -> fallback; -0.5 -> 0; 0.25
        fb_after_1 = 1.0 if fallback == "previous" else expected_fallback
        np.testing.assert_array_equal(got, np.float32([0.4, expected_fallback, 1.0, fb_after_1, 0.0, 0.25]))
        assert model.stats == {"calls": 6, "parse_failures": 1, "backend_errors": 1}
        assert len(model.backend.requests) == 6
        assert all(np.array_equal(_images(r)[0], frame[0]) for r in model.backend.requests)
    finally:
        model.close()
        renderer.close()


@pytest.mark.parametrize(
    "mode, script, want",
    [
        # absolute FetchReach, scale [-320, 0]: env 0's first answer is unreadable and takes the scale's
        # worst (it has no previous reward yet); afterwards each env falls back to its OWN previous reward
        (
            "absolute",
            [("garbage", "-50"), ("-7", None), ("x", "-400"), ("5", "y")],
            [(-320, -50), (-7, -50), (-7, -320), (0, -320)],
        ),
        # relative: step 0 is never asked (0, no change); before any answer the fallback is 0, not -1
        ("relative", [None, ("garbage", "1"), ("-1", "x"), (None, "0")], [(0, 0), (0, 1), (-1, 1), (-1, 0)]),
    ],
)
def test_fallback_previous_is_each_envs_own_reward(tiny_root, tmp_path, monkeypatch, mode, script, want):
    monkeypatch.setitem(BACKENDS, "scripted", f"{__name__}.ScriptedBackend")
    monkeypatch.setattr(ScriptedBackend, "script", [t for answers in script if answers for t in answers])
    _, renderer, model = _model(
        [
            "env=fetch_reach",
            "rm=vlm_tiny",
            f"rm.tiny_dir={tiny_root}",
            "rm.backend=scripted",
            "few_shot=none",
            f"rm.mode={mode}",
            "rm.fallback=previous",
        ],
        tmp_path,
    )
    try:
        rng = np.random.default_rng(0)
        frames = rng.integers(0, 256, size=(4, 2, 8, 8, 3), dtype=np.uint8)  # (step, env): all distinct
        got = [model.score(_batch(frames[t], t)).tolist() for t in range(4)]
        np.testing.assert_array_equal(got, np.float32(want))
        answers = [t for a in script if a for t in a]
        assert model.stats == {
            "calls": len(answers),
            "backend_errors": answers.count(None),
            "parse_failures": sum(a is not None and parse_number(a) is None for a in answers),
        }
        # each request shows its own env's frame of that step (relative: after the previous one)
        asked = [(t, e) for t in range(4) for e in range(2) if script[t]]
        for request, (t, e) in zip(model.backend.requests, asked, strict=True):
            shown = _images(request)
            assert np.array_equal(shown[-1], frames[t, e])
            if mode == "relative":
                assert len(shown) == 2 and np.array_equal(shown[0], frames[t - 1, e])
    finally:
        model.close()
        renderer.close()


def test_expected_value_helpers():
    lp = math.log
    steps = [
        TokenStep("0", {"0": 0.0}),
        TokenStep(".", {".": 0.0}),
        TokenStep("8", {"8": lp(0.6), "9": lp(0.4)}),
    ]
    assert expected_number(steps) == pytest.approx(0.84)
    steps = [
        TokenStep("-", {"-": 0.0}),
        TokenStep("2", {"2": lp(0.5), "3": lp(0.5), " ": lp(0.2)}),
        TokenStep("3"),
    ]
    assert expected_number(steps) == pytest.approx(-28.0)
    assert expected_number([TokenStep("ab")]) is None
    # the exact expectation over answer sets: tests/test_logprob_expectation.py


# ---- configs, missing weights, a training run


@pytest.mark.parametrize("rm", ["qwen25vl", "qwen25vl_7b", "gemma3", "gemma3_4b", "vlm_tiny"])
@pytest.mark.parametrize("env", ["cartpole", "pendulum", "minigrid", "taxi", "fetch_reach"])
def test_vlm_configs_compose_and_validate(rm, env):
    from vlmrm_exp.config import validate

    cfg = compose([f"env={env}", f"rm={rm}", f"few_shot={env}"])
    validate(cfg)
    assert cfg.rm.prompt.absolute.regex and cfg.rm.prompt.relative.regex
    assert 10 <= len(cfg.few_shot.examples) <= 16 and 10 <= len(cfg.few_shot.pairs) <= 16


def test_missing_weights_fail_fast_with_a_clear_message(tmp_path):
    cfg = compose(["env=cartpole", "rm=qwen25vl_7b", "rm.backend=transformers", "total_timesteps=8"])
    started = time.time()
    with pytest.raises(RewardModelUnavailable, match=r"Qwen/Qwen2.5-VL-7B-Instruct.*rm.model="):
        run(cfg, tmp_path)
    assert time.time() - started < 10


def test_random_weights_need_the_declaration(tiny_root, tmp_path):
    path = tiny.build("qwen25_vl", tiny_root)
    cfg = compose(["env=cartpole", "rm=qwen25vl_7b", "rm.backend=transformers", f"rm.model={path}"])
    with pytest.raises(ConfigError, match="random weights"):
        run(cfg, tmp_path)


@pytest.mark.slow  # ~60-80 s on the shared 2 cores (one generate call per vectorized step)
def test_short_cartpole_training_run_with_the_tiny_vlm(tiny_root, tmp_path):
    # zero-shot keeps it to seconds on 2 cores (each few-shot call re-encodes 14 example images)
    cfg = compose(
        [
            "env=cartpole",
            "rm=vlm_tiny",
            f"rm.tiny_dir={tiny_root}",
            "few_shot=none",
            "total_timesteps=40",
            "eval.n_episodes=2",
            "rm.log_answers=true",
            "rm.max_tokens=4",
        ]
    )
    metrics = run(cfg, tmp_path)
    assert metrics["total_timesteps"] >= 40
    assert metrics["rm/calls"] >= 40 and metrics["rm/backend_errors"] == 0
    assert "rm/parse_failures" in metrics and (tmp_path / "metrics.json").is_file()
    assert (tmp_path / "vlm_answers.jsonl").stat().st_size > 0


def test_modes_behind_one_interface():
    """rm.mode's two values map to their classes (anything else is refused naming both); each
    says which frames a step shows, and only relative holds frames (VLMReward checkpoints them)."""
    assert type(mode_of("absolute")) is Absolute and type(mode_of("relative")) is Relative
    with pytest.raises(ConfigError, match=r"^rm.mode='sideways': allowed values are absolute, relative$"):
        mode_of("sideways")
    frames = [np.full((2, 2, 3), k, np.uint8) for k in range(4)]
    held: dict = {}
    ctx = [{"env_index": 0, "episode_step": t, "episode_start": t == 0} for t in range(4)]
    assert [Absolute().frames_to_show(f, c, held, 2) for f, c in zip(frames, ctx)] == [[f] for f in frames]
    assert held == {}
    shown = [Relative().frames_to_show(f, c, held, 2) for f, c in zip(frames, ctx)]
    assert shown[0] is None and [len(s) for s in shown[1:]] == [2, 2, 2]
    assert [s[0] is frames[k] for k, s in zip((0, 0, 1), shown[1:])] == [True] * 3  # oldest, then 2 back
    assert [t for t, _ in held[0]] == [1, 2, 3] and held[0].maxlen == 3
    scale = Scale(-320.0, 0.0, True)
    assert (Absolute().start(scale), Relative().start(scale)) == (-320.0, 0.0)
    assert (Absolute().label(-37.0, scale), Relative().label(-1.0, scale)) == ("-37", "-1")
    few_shot = {"examples": [{"state": {}}], "pairs": [{}, {}]}
    assert (len(Absolute().shots(few_shot)), len(Relative().shots(few_shot))) == (1, 2)


def test_transformers_backend_takes_the_fallback_only_for_expected_failures():
    """Out of memory on one batch: an error answer per request (the fallback reward, counted by
    the model). Any other exception is a bug and propagates (the run checkpoints, then fails)."""
    from types import SimpleNamespace

    import torch

    from vlmrm_exp.rewards.vlm.transformers_backend import TransformersBackend

    def backend(fail_with):
        def generate(chunk):
            if len(chunk) == 1:  # the second batch of 2 + 1 requests
                raise fail_with
            return [VLMAnswer(text="0.5") for _ in chunk]

        return SimpleNamespace(batch_size=2, _generate=generate)

    requests = [VLMRequest([{"role": "user", "content": "x"}]) for _ in range(3)]
    answers = TransformersBackend.generate(backend(torch.OutOfMemoryError("CUDA out of memory")), requests)
    assert [a.text for a in answers] == ["0.5", "0.5", ""] and [a.error for a in answers[:2]] == [None, None]
    assert answers[2].error == "OutOfMemoryError: CUDA out of memory"
    with pytest.raises(TypeError, match="a bug"):
        TransformersBackend.generate(backend(TypeError("a bug")), requests)
