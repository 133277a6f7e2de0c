"""The interface between the VLM reward model and whatever runs the VLM (vLLM server, transformers).

``VLMReward`` (model.py) builds the conversations and reads the numbers; a backend only turns a
batch of conversations into a batch of answers. One call carries every env's frame of a
vectorized step, so a backend should run them together (one batched ``generate``, or all
requests in flight at once against a server).

Construction. ``VLMReward`` looks the backend up in ``BACKENDS`` (``rm.backend`` -> "module.Class")
and calls::

    Backend(model=rm.model, max_images=<images in one conversation>, run_dir=<run dir>, seed=<seed>,
            **rm.<backend>)        # e.g. rm.vllm or rm.transformers, the backend's own sub-config

A constructor loads (or connects to) the model and fails at once, before training starts, with
one clear line when it cannot (weights missing offline, endpoint unreachable): raise
``RewardModelUnavailable`` naming the model or URL and how to provide it.

Messages. OpenAI-style chat messages::

    [{"role": "system", "content": [{"type": "text", "text": "..."}]},
     {"role": "user", "content": [{"type": "text", "text": "..."},
                                  {"type": "image", "image": <uint8 (H, W, 3) array or PIL image>}]},
     {"role": "assistant", "content": [{"type": "text", "text": "0.8"}]},   # a few-shot answer
     ...]

Images are always ``{"type": "image", "image": ...}`` parts holding pixels; a backend converts
them to what its model takes (a server: a base64 JPEG ``image_url`` part). The few-shot turns
come first and are the same objects in every request, so a server's prefix cache reuses them.

Errors. ``generate`` never raises on one answer that failed for an expected reason (a server
error, a timeout after the retries, a reply that is not JSON, GPU out of memory): that answer
comes back with ``error`` set (and empty ``text``), the rest of the batch is kept. It raises
``RewardModelUnavailable`` when the model cannot answer at all any more (server gone after all
retries), and lets any other exception through: that is a bug, which fails the run.

Log-probabilities. With ``VLMRequest.logprobs`` the backend also fills ``VLMAnswer.expected``,
a smoother reward than the sampled number: the probability-weighted answer. Backends compute
it with ``expected_value`` below, so every backend means the same thing by it: exact over a
small closed answer set (``VLMRequest.choices``; ``exact_expectation`` walks the answers' trie
with next-token distributions the backend supplies), else digit by digit along the generated
answer (``expected_number``, an approximation).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field

from vlmrm_exp.rewards.base import RewardModelUnavailable

__all__ = [
    "BACKENDS",
    "END",
    "RewardModelUnavailable",
    "TokenStep",
    "VLMAnswer",
    "VLMBackend",
    "VLMRequest",
    "exact_expectation",
    "expected_number",
    "expected_value",
]

# rm.backend -> the class implementing it ("module.Class", imported only when chosen).
BACKENDS: dict[str, str] = {
    "vllm": "vlmrm_exp.rewards.vlm.vllm_backend.VLLMBackend",
    "transformers": "vlmrm_exp.rewards.vlm.transformers_backend.TransformersBackend",
    # TEST MODEL (rm=vlm_scripted): answers a number computed from the pixels, loads nothing
    "scripted": "vlmrm_exp.testing.scripted_vlm.ScriptedVLMBackend",
}


@dataclass
class VLMRequest:
    """One conversation to answer.

    messages: the chat (see the module docstring); the last message is the user's query.
    regex: the answer must match it in full (forced by constrained decoding where the backend can,
        e.g. vLLM ``structured_outputs: {regex: ...}``). Bounded, so ``max_tokens`` cannot cut it.
    max_tokens: generation limit; greedy decoding (temperature 0) always.
    logprobs: also compute ``VLMAnswer.expected``.
    choices: the allowed answers when they are few (relative mode: {"-1": -1.0, "0": 0.0, "1": 1.0};
        a small integer scale: {"0": 0.0, ..., "10": 10.0}), answer string -> value; ``expected`` is
        then exact over them (``exact_expectation``). None: digit by digit (``expected_number``).
    """

    messages: list[dict]
    regex: str | None = None
    max_tokens: int = 8
    logprobs: bool = False
    choices: dict[str, float] | None = None


@dataclass
class VLMAnswer:
    """text: the generated answer (stripped); expected: the log-probability expected value, or
    None when not asked for or not computable; error: None, or one line saying what went wrong;
    output_tokens: tokens generated, where the backend reports them (a vLLM server's
    ``usage.completion_tokens``), else None."""

    text: str = ""
    expected: float | None = None
    error: str | None = None
    output_tokens: int | None = None


class VLMBackend:
    """Base class of backends. Subclasses implement ``generate`` and, if they hold resources, ``close``."""

    def generate(self, requests: list[VLMRequest]) -> list[VLMAnswer]:
        """One answer per request, in order. Never raises on a single bad answer."""
        raise NotImplementedError

    def close(self) -> None:
        """Stop servers, free memory. Called once at the end of a run."""


@dataclass
class TokenStep:
    """One generated position: the chosen token's text and the top alternatives' log-probabilities
    (token text -> logprob, the chosen one included), as a backend or server reports them."""

    token: str
    top_logprobs: dict[str, float] = field(default_factory=dict)


def _softmax_over(top: dict[str, float], keep) -> dict[str, float]:
    """Probabilities of the alternatives whose stripped text passes ``keep``, renormalised."""
    picked = {}
    for tok, lp in top.items():
        t = tok.strip()
        if keep(t) and lp is not None and math.isfinite(lp):
            picked[t] = picked.get(t, 0.0) + math.exp(lp)
    total = sum(picked.values())
    return {t: p / total for t, p in picked.items()} if total > 0 else {}


def expected_number(steps: list[TokenStep]) -> float | None:
    """Expected value of a generated number, digit by digit: an approximation, for answer sets too
    large to enumerate (decimals, wide pixel scales).

    The sign, the decimal point and the number of digits come from the generated answer; each
    position that generated a single digit contributes the expectation of that digit over the
    digit alternatives at that position (renormalised), times its place value. So "0.8" with
    p("8") = 0.6, p("9") = 0.4 at the last position gives 0.84. Multi-digit tokens count at face
    value. What it misses: alternatives with another sign or length ("1" vs "10", "0.8" vs "1"),
    and that a later digit's distribution depends on the earlier ones (it is read along the
    generated path only). None if the answer holds no number.
    """
    text = "".join(s.token for s in steps)
    m = re.search(r"-?\d+(\.\d+)?", text)
    if not m:
        return None
    number = m.group(0)
    sign = -1.0 if number.startswith("-") else 1.0
    int_len = len(number.lstrip("-").split(".")[0])
    # walk the tokens, tracking each character's offset in `text`
    value, digit_index, offset = 0.0, 0, 0
    for s in steps:
        for j, ch in enumerate(s.token):
            pos = offset + j
            if m.start() <= pos < m.end() and ch.isdigit():
                place = 10.0 ** (int_len - 1 - digit_index)
                digit = float(ch)
                if s.token.strip() == ch and s.top_logprobs:
                    probs = _softmax_over(s.top_logprobs, lambda t: len(t) == 1 and t.isdigit())
                    if probs:
                        digit = sum(p * int(t) for t, p in probs.items())
                value += digit * place
                digit_index += 1
        offset += len(s.token)
    return sign * value


# The end-of-answer entry of a next-token distribution (EOS, or the end of the forced regex): a
# token that spells nothing, so ``prefix + END == prefix``.
END = ""
# Answer prefixes reached with at most this probability are not continued (cost stays small).
MIN_PREFIX_PROB = 1e-4

# prefixes -> one {token text: logprob} per prefix, END included where the model may stop there
NextTokenLogprobs = Callable[[list[str]], list[dict[str, float]]]


def exact_expectation(
    answers: dict[str, float], next_token_logprobs: NextTokenLogprobs, min_prob: float | None = None
) -> float | None:
    """The expected value over a small set of answer strings: sum_a p(a) v(a) / sum_a p(a).

    p(a) is the probability that decoding forced to the answer set writes exactly ``a`` and stops:
    the product, over a's tokens and then END, of the model's next-token probabilities
    renormalised over what the answer set allows after the prefix (tokens that lead on to an
    answer; END where the prefix is an answer). So an answer that nothing extends ends there for
    sure (the forced regex ends it), while "1" on a 0..10 scale ends only as far as the model puts
    END before "0".

    The answers' trie is walked level by level from the empty prefix, one ``next_token_logprobs``
    call per level (a backend batches it). It takes prefix texts, not token ids: tokens may spell
    several characters ("10"), and paths that spell the same text are merged and continued from
    one distribution, the one after that text's own tokens (what a server continuing a message
    computes). Prefixes reached with probability <= ``min_prob`` are not continued; their mass, and
    that of allowed tokens a backend did not report (a server's top-k), is missing from both sums,
    so the expectation is renormalised over what was reached. None if no answer was reached.
    """
    min_prob = MIN_PREFIX_PROB if min_prob is None else min_prob
    proper_prefixes = {a[:i] for a in answers for i in range(len(a))}
    reached: dict[str, float] = {}
    level = {"": 1.0}
    while level:
        texts = list(level)
        next_level: dict[str, float] = {}
        for text, dist in zip(texts, next_token_logprobs(texts)):
            allowed: dict[str, float] = {}
            for tok, lp in dist.items():
                longer = text + tok
                ok = text in answers if tok == END else (longer in answers or longer in proper_prefixes)
                if ok and lp is not None and math.isfinite(lp):
                    allowed[tok] = allowed.get(tok, 0.0) + math.exp(lp)
            total = sum(allowed.values())
            for tok, p in allowed.items():
                longer, q = text + tok, level[text] * p / total
                if tok != END and longer in proper_prefixes:  # an answer may go on: ask what comes next
                    if q > min_prob:
                        next_level[longer] = next_level.get(longer, 0.0) + q
                else:  # END, or an answer nothing extends
                    reached[longer] = reached.get(longer, 0.0) + q
        level = next_level
    total = sum(reached.values())
    return sum(p * answers[a] for a, p in reached.items()) / total if total > 0 else None


def expected_value(
    steps: list[TokenStep], request: VLMRequest, next_token_logprobs: NextTokenLogprobs | None = None
) -> float | None:
    """``VLMAnswer.expected`` for ``request``: exact over its ``choices`` when it has them and the
    backend supplies next-token distributions, else digit by digit along the generated ``steps``."""
    if request.choices and next_token_logprobs is not None:
        value = exact_expectation(request.choices, next_token_logprobs)
        if value is not None:
            return value
    return expected_number(steps)
