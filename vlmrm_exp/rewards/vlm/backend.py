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

Errors. ``generate`` never raises on one bad answer: that answer comes back with ``error`` set
(and empty ``text``), the rest of the batch is kept. It raises ``RewardModelUnavailable`` only
when the model cannot answer at all any more (server gone after all retries).

Log-probabilities. With ``VLMRequest.logprobs`` the backend also fills ``VLMAnswer.expected``,
a smoother reward than the sampled number: the probability-weighted answer. Backends compute
it from per-position token distributions with ``expected_value`` below (``expected_number``,
or ``expected_choice`` for closed answer sets), so every backend means the same thing by it.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

from vlmrm_exp.rewards.base import RewardModelUnavailable

__all__ = ["BACKENDS", "RewardModelUnavailable", "TokenStep", "VLMAnswer", "VLMBackend", "VLMRequest",
           "expected_choice", "expected_number", "expected_value"]

# rm.backend -> the class implementing it ("module.Class", imported only when chosen).
BACKENDS: dict[str, str] = {
    "vllm": "vlmrm_exp.rewards.vlm.vllm_backend.VLLMBackend",
    "transformers": "vlmrm_exp.rewards.vlm.transformers_backend.TransformersBackend",
}


@dataclass
class VLMRequest:
    """One conversation to answer.

    messages: the chat (see the module docstring); the last message is the user's query.
    regex: the answer must match it in full (forced by constrained decoding where the backend can,
        e.g. vLLM ``structured_outputs: {regex: ...}``). Bounded, so ``max_tokens`` cannot cut it.
    max_tokens: generation limit; greedy decoding (temperature 0) always.
    logprobs: also compute ``VLMAnswer.expected``.
    choices: for answers from a small closed set (relative mode: {"-1": -1.0, "0": 0.0, "1": 1.0}),
        the value of each answer string; ``expected`` is then taken over these answers. The
        answers must differ in their first character (their first token decides them).
    """

    messages: list[dict]
    regex: str | None = None
    max_tokens: int = 8
    logprobs: bool = False
    choices: dict[str, float] | None = None


@dataclass
class VLMAnswer:
    """text: the generated answer (stripped); expected: the log-probability expected value, or
    None when not asked for or not computable; error: None, or one line saying what went wrong."""

    text: str = ""
    expected: float | None = None
    error: str | None = None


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


def expected_choice(steps: list[TokenStep], choices: dict[str, float]) -> float | None:
    """Expected value over a closed set of answers, from the first answer token's distribution.

    Each alternative at the first position counts for the answer it starts (its text is a prefix
    of exactly one answer, or an answer is a prefix of it); alternatives starting no answer are
    dropped and the rest renormalised. None if no alternative starts an answer.
    """
    first = next((s for s in steps if s.token.strip()), None)
    if first is None:
        return None

    def answer_of(t: str) -> str | None:
        hits = [a for a in choices if t and (a.startswith(t) or t.startswith(a))]
        return hits[0] if len(hits) == 1 else None

    probs = _softmax_over(first.top_logprobs or {first.token: 0.0}, lambda t: answer_of(t) is not None)
    if not probs:
        return None
    return float(sum(p * choices[answer_of(t)] for t, p in probs.items()))


def expected_number(steps: list[TokenStep]) -> float | None:
    """Expected value of a generated number, digit by digit.

    The sign, the decimal point and the number of digits come from the generated answer; each
    position that generated a single digit contributes the expectation of that digit over the
    digit alternatives at that position (renormalised), times its place value. So "0.8" with
    p("8") = 0.6, p("9") = 0.4 at the last position gives 0.84. Multi-digit tokens count at face
    value. None if the answer holds no number.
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


def expected_value(steps: list[TokenStep], request: VLMRequest) -> float | None:
    """``VLMAnswer.expected`` for ``request``: over its ``choices`` when it has them, else the number."""
    return expected_choice(steps, request.choices) if request.choices else expected_number(steps)
