"""``rm.mode``: what the VLM is asked, as one small class per mode behind one interface.

absolute: one frame -> a number on the prompt's scale. relative: the frame ``offset`` steps back
in the same stream's episode and the current frame -> progress (+1), no change (0), regression
(-1). Everything that differs between the two lives here (the prompt section, the answer scale
and its closed answer set, frames per query and per few-shot turn, which frames a step shows,
the reward before an episode's first answer, how few-shot examples are read, labelled and
written, whether the reward depends on history); ``VLMReward`` and ``Conversation`` hold a
``Mode`` and ask it. ``mode_of`` maps rm.mode's value to its class, the one place that does.
"""

from __future__ import annotations

import math
import re
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from vlmrm_exp.errors import ConfigError
from vlmrm_exp.rewards.base import stream_of

RELATIVE_CHOICES = {"-1": -1.0, "0": 0.0, "1": 1.0}
# Integer scales with at most this many answers get the exact log-probability expectation
# (VLMRequest.choices); wider ones (FetchReach's -320..0) and decimals the digit-by-digit one.
MAX_EXACT_ANSWERS = 201

Frames = list[np.ndarray]
Shot = tuple[Frames, float]  # one few-shot turn: its frames, its label


@dataclass(frozen=True)
class Scale:
    low: float
    high: float
    integer: bool = False

    def format(self, value: float) -> str:
        """How an example's reward is written in the conversation (as the model should answer)."""
        if self.integer:
            return str(round(value))
        return f"{value:.2f}".rstrip("0").rstrip(".") or "0"


def integer_answers(scale: Scale, regex: str | None) -> dict[str, float] | None:
    """The answers of a small integer scale that the forcing regex accepts (answer -> value), or None."""
    low, high = math.ceil(scale.low), math.floor(scale.high)
    if not scale.integer or high - low + 1 > MAX_EXACT_ANSWERS:
        return None
    answers = {str(v): float(v) for v in range(low, high + 1)}
    if regex:
        answers = {a: v for a, v in answers.items() if re.fullmatch(regex, a)}
    return answers or None


class Mode:
    """The interface. Class attributes: ``name`` (rm.mode's value, also the prompt section
    ``prompt.vlm.<name>``), ``frames`` (images per query and per few-shot turn), ``shown`` (what
    each of a query's images is, in the preview's words), ``shots_key`` (the few_shot config's
    list) and ``history`` (the reward depends on earlier frames: ``Capabilities.history``)."""

    name: str
    frames: int
    shown: tuple[str, ...]
    shots_key: str
    history: bool

    def answers(self, regex: str | None, env_scale: Scale) -> tuple[Scale, dict[str, float] | None]:
        """(the scale answers are clipped into, the closed answer set or None), given the mode's
        forcing regex and the env's own scale (``prompt.vlm.absolute.scale``)."""
        raise NotImplementedError

    def start(self, scale: Scale) -> float:
        """The fallback ``previous`` before an episode's first answer."""
        raise NotImplementedError

    def label(self, value: float, scale: Scale) -> str:
        """A few-shot label as the conversation writes it (as the model should answer)."""
        raise NotImplementedError

    def shots(self, few_shot: dict | None) -> list[dict]:
        """The few-shot config's examples for this mode."""
        return list((few_shot or {}).get(self.shots_key) or [])

    def examples(self, shots: list[dict], render: Callable[[list[dict]], Frames]) -> list[Shot]:
        """Each shot's frames (``render``: states -> frames) and its label as the config gives it."""
        raise NotImplementedError

    def view_examples(self, shot: dict, observe, tie: float) -> list[Shot]:
        """One shot seen from every view, per view: its frames and the label that holds there.
        ``observe(state)`` -> (a frame per view, minus the pixel distance per view)."""
        raise NotImplementedError

    def frames_to_show(self, frame: np.ndarray, ctx: dict, held: dict, offset: int) -> Frames | None:
        """The frames to show for this step, or None (nothing to compare with: no model call).
        ``held``: stream -> deque of (episode_step, frame), the frames kept between steps."""
        raise NotImplementedError


class Absolute(Mode):
    name = "absolute"
    frames, shown, shots_key, history = 1, ("the frame to score",), "examples", False

    def answers(self, regex, env_scale):
        return env_scale, integer_answers(env_scale, regex)

    def start(self, scale):
        return float(scale.low)  # the scale's worst

    def label(self, value, scale):
        return scale.format(value)

    def examples(self, shots, render):
        frames = render([s["state"] for s in shots])
        return [([frame], float(shot["reward"])) for shot, frame in zip(shots, frames)]

    def view_examples(self, shot, observe, tie):
        frames, labels = observe(shot["state"])
        return [([frame], label) for frame, label in zip(frames, labels)]

    def frames_to_show(self, frame, ctx, held, offset):
        return [frame]


class Relative(Mode):
    name = "relative"
    frames, shown, shots_key, history = 2, ("the earlier frame", "the current frame"), "pairs", True

    def answers(self, regex, env_scale):
        return Scale(-1.0, 1.0, True), RELATIVE_CHOICES

    def start(self, scale):
        return 0.0  # no change

    def label(self, value, scale):
        return str(int(value))

    def examples(self, shots, render):
        before = render([s["before"] for s in shots])
        after = render([s["after"] for s in shots])
        out = []
        for shot, b, a in zip(shots, before, after):
            label = int(shot["label"])
            if str(label) not in RELATIVE_CHOICES:
                raise ConfigError(f"few_shot pair label {shot['label']!r}: allowed values are -1, 0, 1")
            out.append(([b, a], label))
        return out

    def view_examples(self, shot, observe, tie):
        # the sign of the change in reward (minus the pixel distance), 0 within `tie` pixels
        (f0, r0), (f1, r1) = observe(shot["before"]), observe(shot["after"])
        return [
            ([b, a], 0.0 if abs(ra - rb) <= tie else float(np.sign(ra - rb)))
            for b, a, rb, ra in zip(f0, f1, r0, r1)
        ]

    def frames_to_show(self, frame, ctx, held, offset):
        step = ctx["episode_step"]
        buf = held.setdefault(stream_of(ctx), deque(maxlen=offset + 1))
        if ctx.get("episode_start"):
            buf.clear()
        # the newest frame at least `offset` steps back, else the oldest this episode has
        earlier = next((f for s, f in reversed(buf) if s <= step - offset), buf[0][1] if buf else None)
        buf.append((step, frame))
        return None if earlier is None else [earlier, frame]


MODES: dict[str, type[Mode]] = {mode.name: mode for mode in (Absolute, Relative)}


def mode_of(mode: str | Mode) -> Mode:
    """rm.mode's value as its Mode (a Mode passes through); ConfigError naming the allowed values."""
    if isinstance(mode, Mode):
        return mode
    cls = MODES.get(mode) if isinstance(mode, str) else None
    if cls is None:
        raise ConfigError(f"rm.mode={mode!r}: allowed values are {', '.join(MODES)}")
    return cls()
