"""The conversations a VLM reward model answers, few-shot examples first.

Every request is ``prefix + query``. The prefix (the instructions as a system turn, then one
user/assistant turn per few-shot example) is built once, at model construction, with example
images rendered from env states by the run's own renderer (``RewardSetup.render_states``), and
the very same message objects are reused in every request, so a server's prefix cache keeps
them. The query is the frame(s) to score plus a short question.

Prompt config (``conf/prompt/<env>.yaml``, section ``vlm``)::

    system: framing, one paragraph
    objective: the goal in one sentence (for {objective})
    absolute:
      instruction: the task text; may use {low}, {high}, {calibration}, {objective}
      query: the question after the frame
      scale: [low, high]          # answers are clipped into it
      integer: false              # answers (and example rewards) written as integers
      regex: forcing regex, bounded
      calibration: text put where {calibration} stands when few-shot examples are given
    relative:
      instruction: the comparison task text
      query: the question after the two frames
      regex: "(-1|0|1)"

Few-shot config (``conf/few_shot/<name>.yaml``)::

    examples: [{state: {...}, reward: 0.8}, ...]                    # absolute mode
    pairs: [{before: {...}, after: {...}, label: 1}, ...]          # relative mode
    camera: {azimuth: ..., ...}     # optional: the view the labels hold for (FetchReach pixels)
    labels: pixel_distance          # optional: relabel per view (vlmrm_exp/rewards/vlm/views.py)
    label_tie: 3                    # with it: pairs whose pixel change is within this are label 0

With ``labels: pixel_distance`` and the run's cameras known, the examples are rendered from
every view the model sees and there is one prefix per view (``prefixes``); ``request`` takes the
one of the query's camera (``prefix`` is the first view's).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from vlmrm_exp.errors import ConfigError
from vlmrm_exp.rewards.vlm.views import LABEL_KINDS, nearest, render_per_view

MODES = ("absolute", "relative")
RELATIVE_CHOICES = {"-1": -1.0, "0": 0.0, "1": 1.0}
# Integer scales with at most this many answers get the exact log-probability expectation
# (VLMRequest.choices); wider ones (FetchReach's -320..0) and decimals the digit-by-digit one.
MAX_EXACT_ANSWERS = 201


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


def _text(text: str) -> dict:
    return {"type": "text", "text": text}


def _image(frame: np.ndarray) -> dict:
    return {"type": "image", "image": frame}


def _section(prompt: dict, key: str, env_name: str) -> dict:
    section = prompt.get(key)
    if not section or not section.get("instruction") or not section.get("query"):
        raise ConfigError(
            f"prompt.vlm.{key}: env={env_name} has no VLM prompt for this mode "
            "(needs instruction and query in conf/prompt/<env>.yaml, section vlm)"
        )
    return section


class Conversation:
    """Builds requests for one mode; holds the rendered few-shot prefix (built once)."""

    def __init__(self, prompt: dict, mode: str, few_shot: dict, env_name: str = "?"):
        if mode not in MODES:
            raise ConfigError(f"rm.mode={mode!r}: allowed values are {', '.join(MODES)}")
        if not prompt:
            raise ConfigError(f"prompt.vlm: env={env_name} has no VLM prompt (conf/prompt/{env_name}.yaml)")
        self.mode = mode
        absolute = _section(prompt, "absolute", env_name)
        low, high = (float(v) for v in absolute["scale"])
        self.absolute_scale = Scale(low, high, bool(absolute.get("integer", False)))
        if mode == "absolute":
            section = absolute
            self.scale, self.regex = self.absolute_scale, section.get("regex")
            self.choices = integer_answers(self.scale, self.regex)
            shots = list((few_shot or {}).get("examples") or [])
        else:
            section = _section(prompt, "relative", env_name)
            self.scale, self.regex, self.choices = (
                Scale(-1.0, 1.0, True),
                section.get("regex"),
                RELATIVE_CHOICES,
            )
            shots = list((few_shot or {}).get("pairs") or [])
        # examples whose labels hold for one view (FetchReach pixel distances) render from it
        self.example_camera = (few_shot or {}).get("camera")
        # ...or from every view, relabelled there (views.py), when the config says what the labels are
        self.labels, self.label_tie = (
            (few_shot or {}).get("labels"),
            float((few_shot or {}).get("label_tie", 0)),
        )
        if self.labels is not None and self.labels not in LABEL_KINDS:
            raise ConfigError(f"few_shot.labels={self.labels!r}: allowed values are {', '.join(LABEL_KINDS)}")
        self.prefixes: dict[str, list[dict]] = {}  # view name -> its prefix (per-view examples only)
        self.views: list = []  # the cameras of `prefixes`, in order
        self.query_text = section["query"].strip()
        calibration = section.get("calibration", "") if shots else ""
        instruction = section["instruction"].format(
            low=self.scale.format(self.scale.low),
            high=self.scale.format(self.scale.high),
            calibration=calibration,
            objective=prompt.get("objective", ""),
        )
        # a placeholder left empty (zero-shot: no calibration note) must not leave a blank line
        instruction = "\n".join(line for line in instruction.splitlines() if line.strip())
        system = "\n\n".join(t.strip() for t in (prompt.get("system", ""), instruction) if t and t.strip())
        self.prefix: list[dict] = [{"role": "system", "content": [_text(system)]}]
        self.shots, self.n_examples = shots, len(shots)
        self._rendered = not shots

    @property
    def images_per_request(self) -> int:
        per_turn = 1 if self.mode == "absolute" else 2
        return per_turn * (self.n_examples + 1)

    def render_examples(self, render_states, cameras=None) -> None:
        """Render the few-shot examples once and append them to the prefix; with per-view labels
        and the run's ``cameras``, once per camera into ``prefixes``."""
        if self._rendered:
            return
        if render_states is None:
            raise ConfigError("few-shot examples need the run's renderer (RewardSetup.render_states)")
        if self.labels and cameras:
            base = self.prefix
            per_view = render_per_view(render_states, self.shots, self.mode, list(cameras), self.label_tie)
            for cam in cameras:
                turns = []
                for frames, label in per_view[cam.name]:
                    turns += [self._user(frames), self._assistant(self._label_text(label))]
                self.prefixes[cam.name] = base + turns
            self.views = list(cameras)
            self.prefix = self.prefixes[cameras[0].name]
        else:
            self.prefix += self._examples(self.shots, render_states)
        self._rendered = True

    def _label_text(self, label: float) -> str:
        return str(int(label)) if self.mode == "relative" else self.scale.format(label)

    def prefix_for(self, camera: dict | None) -> list[dict]:
        """The prefix whose examples were rendered from ``camera`` (a context's camera dict), or from
        the nearest view (camera=random); the one prefix when the examples are not per view."""
        if not self.prefixes:
            return self.prefix
        return self.prefixes[nearest(self.views, camera).name]

    def _examples(self, shots: list[dict], render_states) -> list[dict]:
        turns = []

        def render(states: list[dict]) -> np.ndarray:
            if self.example_camera:
                states = [{**s, "camera": self.example_camera} for s in states]
            return render_states(states)

        if self.mode == "absolute":
            frames = render([s["state"] for s in shots])
            for shot, frame in zip(shots, frames):
                turns += [self._user([frame]), self._assistant(self.scale.format(float(shot["reward"])))]
        else:
            before = render([s["before"] for s in shots])
            after = render([s["after"] for s in shots])
            for shot, b, a in zip(shots, before, after):
                label = int(shot["label"])
                if str(label) not in RELATIVE_CHOICES:
                    raise ConfigError(f"few_shot pair label {shot['label']!r}: allowed values are -1, 0, 1")
                turns += [self._user([b, a]), self._assistant(str(label))]
        return turns

    def _user(self, frames: list[np.ndarray]) -> dict:
        if len(frames) == 1:
            content = [_image(frames[0]), _text(self.query_text)]
        else:  # relative: the earlier frame, then the current one
            content = [
                _text("Earlier frame:"),
                _image(frames[0]),
                _text("Current frame:"),
                _image(frames[1]),
                _text(self.query_text),
            ]
        return {"role": "user", "content": content}

    @staticmethod
    def _assistant(answer: str) -> dict:
        return {"role": "assistant", "content": [_text(answer)]}

    def request(self, frames: list[np.ndarray], camera: dict | None = None) -> list[dict]:
        """The messages for one query: the shared prefix (call ``render_examples`` first; with
        per-view examples, the prefix of ``camera``'s view), then the frame (absolute) or the
        earlier and current frames (relative)."""
        return self.prefix_for(camera) + [self._user(frames)]
