"""The log-probability expected value: exact over small answer sets (the answers' trie walked with
next-token distributions), checked against hand-computed values and against brute-force
teacher-forced scoring with a tiny random model; digit by digit elsewhere."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from vlmrm_exp.rewards.vlm import backend as backend_module
from vlmrm_exp.rewards.vlm import tiny
from vlmrm_exp.rewards.vlm.backend import END, TokenStep, VLMRequest, exact_expectation, expected_value
from vlmrm_exp.rewards.vlm.modes import RELATIVE_CHOICES, Scale, integer_answers
from vlmrm_exp.rewards.vlm.prompting import Conversation

lp = math.log
ZERO_TO_TEN = {str(v): float(v) for v in range(11)}
ZERO_TO_HUNDRED = {str(v): float(v) for v in range(101)}


def scripted(table: dict[str, dict[str, float]]):
    """next_token_logprobs from a table prefix -> {token: probability}; records the levels asked."""
    asked: list[list[str]] = []

    def next_token_logprobs(prefixes):
        asked.append(list(prefixes))
        return [{t: lp(p) for t, p in table[x].items()} for x in prefixes]

    return next_token_logprobs, asked


# ---- the trie walk on scripted distributions


def test_zero_to_ten_weighs_one_against_ten():
    # after "1" the model may stop (END) or go on to "10"; "15" is no answer and drops out; " " at
    # the start is no answer either; "10" and "2" end for sure (nothing extends them)
    walk, asked = scripted(
        {"": {"1": 0.5, "2": 0.3, "7": 0.2, " ": 0.1, END: 0.1}, "1": {END: 0.6, "0": 0.3, "5": 0.1}}
    )
    # p("1") = 0.5 * 0.6/0.9, p("10") = 0.5 * 0.3/0.9, p("2") = 0.3, p("7") = 0.2
    assert exact_expectation(ZERO_TO_TEN, walk) == pytest.approx(
        0.5 * (2 / 3 * 1 + 1 / 3 * 10) + 0.3 * 2 + 0.2 * 7
    )
    assert asked == [[""], ["1"]]  # "10" is never asked about: nothing extends it


def test_relative_minus_one_is_two_tokens():
    walk, asked = scripted({"": {"0": 0.5, "-": 0.3, "1": 0.2}, "-": {"1": 0.8, "2": 0.2}})
    assert exact_expectation(RELATIVE_CHOICES, walk) == pytest.approx(0.3 * -1 + 0.2 * 1)
    assert asked == [[""], ["-"]]


def test_zero_to_hundred_three_levels():
    walk, asked = scripted(
        {
            "": {"1": 0.5, "5": 0.5},
            "1": {END: 0.2, "0": 0.4, "2": 0.4},
            "5": {END: 1.0},
            "10": {END: 0.5, "0": 0.5},
        }
    )
    # 1: .5*.2; 10: .5*.4*.5; 100: .5*.4*.5; 12: .5*.4 (ends: "12x" is no answer); 5: .5
    assert exact_expectation(ZERO_TO_HUNDRED, walk) == pytest.approx(
        0.1 * 1 + 0.1 * 10 + 0.1 * 100 + 0.2 * 12 + 0.5 * 5
    )
    assert [sorted(level) for level in asked] == [[""], ["1", "5"], ["10"]]


def test_tokens_of_several_characters_and_paths_merged_by_text():
    # "10" as one token and as "1", "0": the same answer
    walk, _ = scripted({"": {"1": 0.5, "10": 0.5}, "1": {END: 0.5, "0": 0.5}})
    assert exact_expectation(ZERO_TO_TEN, walk) == pytest.approx(0.25 * 1 + 0.75 * 10)
    walk, _ = scripted({"": {"-1": 0.4, "0": 0.6}})
    assert exact_expectation(RELATIVE_CHOICES, walk) == pytest.approx(-0.4)


def test_unlikely_prefixes_are_not_followed_and_the_rest_renormalised():
    walk, asked = scripted({"": {"1": 1e-5, "2": 1 - 1e-5}})
    assert exact_expectation(ZERO_TO_TEN, walk) == pytest.approx(2.0)
    assert asked == [[""]]
    walk, _ = scripted({"": {"x": 1.0}})
    assert exact_expectation(ZERO_TO_TEN, walk) is None


def test_expected_value_exact_with_choices_digit_by_digit_without():
    walk, asked = scripted({"": {"0": 0.5, "-": 0.3, "1": 0.2}, "-": {"1": 1.0}})
    greedy = [TokenStep("0", {"0": lp(0.5), "1": lp(0.2)})]
    assert expected_value(greedy, VLMRequest([], choices=RELATIVE_CHOICES), walk) == pytest.approx(-0.1)
    # nothing allowed observed: the digit-by-digit value stands in
    assert expected_value(greedy, VLMRequest([], choices={"7": 7.0}), walk) == pytest.approx(0.2 / 0.7)
    # decimals (no choices): the approximation along the generated "0.8", the walk never asked
    asked.clear()
    steps = [
        TokenStep("0", {"0": 0.0}),
        TokenStep(".", {".": 0.0}),
        TokenStep("8", {"8": lp(0.6), "9": lp(0.4)}),
    ]
    assert expected_value(steps, VLMRequest([]), walk) == pytest.approx(0.84)
    assert asked == []


# ---- which scales get the exact answer set


def test_answer_sets_of_the_scales():
    assert integer_answers(Scale(0, 10, True), None) == ZERO_TO_TEN
    assert integer_answers(Scale(0, 100, True), r"[0-9]{1,2}") == {str(v): float(v) for v in range(100)}
    assert integer_answers(Scale(-320, 0, True), r"(0|-[1-9][0-9]{0,2})") is None  # 321 answers: too many
    assert integer_answers(Scale(0.0, 1.0, False), None) is None  # decimals
    prompt = {
        "absolute": {
            "instruction": "{low}..{high}",
            "query": "?",
            "scale": [0, 10],
            "integer": True,
            "regex": "(10|[0-9])",
        },
        "relative": {"instruction": "+-", "query": "?", "regex": "(-1|0|1)"},
    }
    assert Conversation(prompt, "absolute", {}).choices == ZERO_TO_TEN
    assert Conversation(prompt, "relative", {}).choices == RELATIVE_CHOICES
    decimal = {**prompt, "absolute": {**prompt["absolute"], "scale": [0.0, 1.0], "integer": False}}
    assert Conversation(decimal, "absolute", {}).choices is None


# ---- the transformers backend against brute force


@pytest.fixture(scope="module")
def tiny_root(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("tiny_models")


def teacher_forced_expectation(backend, conv: list[dict], answers: dict[str, float]) -> float:
    """Brute force: each answer scored in full, then EOS, as the chat template writes it; at every
    position the probability renormalised over all vocab tokens the answer set allows there."""
    import torch

    tok, proc, model = backend.tokenizer, backend.processor, backend.model
    vocab = [tok.decode([i]) for i in range(len(tok))]
    proper = {a[:i] for a in answers for i in range(len(a))}
    kw = {"tokenize": True, "return_dict": True, "return_tensors": "pt"}
    prompt_len = proc.apply_chat_template([conv], add_generation_prompt=True, **kw)["input_ids"].shape[1]
    (eos,) = backend.eos_ids
    p = {}
    for a in answers:
        inputs = proc.apply_chat_template(
            [conv + [{"role": "assistant", "content": [{"type": "text", "text": a}]}]], **kw
        )
        ids = inputs["input_ids"][0].tolist()
        answer_ids = tok.encode(a, add_special_tokens=False)
        assert ids[prompt_len : prompt_len + len(answer_ids) + 1] == answer_ids + [eos]
        with torch.inference_mode():
            logits = model(**inputs, use_cache=False).logits[0].float()
        logprobs = torch.log_softmax(logits, dim=-1)
        prob = 1.0
        for k, target in enumerate(answer_ids + [eos]):
            prefix = tok.decode(answer_ids[:k])
            allowed = [
                i for i, t in enumerate(vocab) if t and (prefix + t in answers or prefix + t in proper)
            ]
            allowed += [eos] if prefix in answers else []
            row = logprobs[prompt_len + k - 1]
            prob *= math.exp(row[target].item() - torch.logsumexp(row[allowed], 0).item())
        p[a] = prob
    return sum(p[a] * v for a, v in answers.items()) / sum(p.values())


# gemma3 (its token_type_ids grow with the prefix too) in the slow tests: brute force takes a while
@pytest.mark.parametrize("family", ["qwen25_vl", pytest.param("gemma3", marks=pytest.mark.slow)])
def test_transformers_exact_expectation_equals_teacher_forced_brute_force(tiny_root, family, monkeypatch):
    import torch
    from PIL import Image

    from vlmrm_exp.rewards.vlm.transformers_backend import TransformersBackend

    monkeypatch.setattr(backend_module, "MIN_PREFIX_PROB", 0.0)  # follow every prefix, as brute force does
    backend = TransformersBackend(tiny.build(family, tiny_root), batch_size=4)
    # a random model is nearly uniform; sharper logits make the answers' weights differ
    with torch.no_grad():
        backend.model.get_output_embeddings().weight.mul_(8.0)
    tok = backend.tokenizer
    # digits and "-" are single tokens here, so each answer has exactly one token path
    assert all(len(tok.decode([i])) == 1 for i in backend._tokens_made_of(set("-0123456789"))[0])
    rng = np.random.default_rng(0)
    frames = [Image.fromarray(rng.integers(0, 256, (32, 32, 3), dtype=np.uint8)) for _ in range(2)]
    # brute force costs a forward pass per answer: 0..100 is left to the scripted test, and a few
    # answers stand for a signed two-digit scale ("-1" and "1" are answers and go on)
    signed = {a: float(a) for a in ("-12", "-1", "0", "1", "12", "7")}
    cases = [
        (frames[0], ZERO_TO_TEN),
        (frames[0], RELATIVE_CHOICES),
        (frames[1], RELATIVE_CHOICES),
        (frames[1], signed),
    ]
    convs = [
        [{"role": "user", "content": [{"type": "image", "image": f}, {"type": "text", "text": "Reward:"}]}]
        for f, _ in cases
    ]
    requests = [VLMRequest(c, max_tokens=4, logprobs=True, choices=s) for c, (_, s) in zip(convs, cases)]
    answers = backend.generate(requests)
    for conv, req, answer in zip(convs, requests, answers):
        assert answer.error is None and answer.expected is not None
        oracle = teacher_forced_expectation(backend, conv, req.choices)
        assert answer.expected == pytest.approx(oracle, rel=1e-5, abs=1e-6)
    assert answers[1].expected != pytest.approx(answers[2].expected)  # it follows the frame
