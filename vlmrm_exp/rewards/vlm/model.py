"""VLMReward: an autoregressive VLM answers a number for each env's frame (the study's Section 3.1.2).

absolute: one frame + the prompt -> a number on the prompt's scale (CartPole: 0..1 progress;
    FetchReach: minus the pixel distance between gripper and target).
relative: the frame ``offset`` steps back in the same episode and the current frame ->
    progress (+1), no change (0), regression (-1). Each stream (an env, or an env's view under
    ``scoring.views``: ``stream_of(ctx)``) keeps a small frame buffer, cleared when its episode
    starts; the first scored step of an episode has nothing to compare with and gets 0 (no
    change) without a model call.
The two are ``Mode`` classes (modes.py), which hold everything that differs between them.

All envs' frames of a step go to the backend in one ``generate`` call. An answer that is an
error or unreadable takes the fallback and is counted (``stats``), never raising; only
``RewardModelUnavailable`` from the backend (the model is gone) stops a run. The fallback
``previous`` is the stream's previous reward in the same episode (the scale's worst, absolute,
or 0, relative, before the episode's first answer).
"""

from __future__ import annotations

import json
from collections import deque
from pathlib import Path

import numpy as np
from hydra.utils import get_class

from vlmrm_exp.errors import ConfigError
from vlmrm_exp.rewards.base import Capabilities, RewardBatch, RewardModel, RewardSetup, stream_of
from vlmrm_exp.rewards.vlm import tiny as tiny_models
from vlmrm_exp.rewards.vlm.backend import BACKENDS, VLMAnswer, VLMBackend, VLMRequest
from vlmrm_exp.rewards.vlm.modes import Absolute, mode_of
from vlmrm_exp.rewards.vlm.parsing import AnswerReader
from vlmrm_exp.rewards.vlm.preview import write_few_shot_preview
from vlmrm_exp.rewards.vlm.prompting import Conversation, prompt_style

DEFAULT_TINY_DIR = Path("outputs") / "tiny_models"  # relative: to the directory the run starts from
ANSWER_LOG = "vlm_answers.jsonl"


def resolve_model_path(
    model: str | None,
    random_weights: bool,
    tiny: str | None,
    tiny_dir: str | None,
    tiny_processor: str = "small",
) -> str:
    """The model to load: a hub id or local dir, or the declared tiny random model (built here)."""
    if tiny:
        if not random_weights:
            raise ConfigError(
                f"rm.tiny={tiny}: a tiny model has random weights; declare it with "
                "rm.random_weights=true (rm=vlm_tiny does)"
            )
        root = Path(tiny_dir or DEFAULT_TINY_DIR).expanduser().resolve()
        return tiny_models.build(tiny, root, processor=tiny_processor)
    if not model:
        raise ConfigError(
            "rm.model is not set: give a HF hub id (e.g. Qwen/Qwen2.5-VL-7B-Instruct) or a local dir"
        )
    if not random_weights and tiny_models.is_built(model):
        raise ConfigError(
            f"rm.model={model} holds random weights; only rm=vlm_tiny (rm.random_weights=true) may use them"
        )
    return model


class VLMReward(RewardModel):
    @classmethod
    def declare(cls, kwargs: dict) -> Capabilities:
        # relative mode shows an earlier frame; a bad rm.mode is refused here, at config validation
        history = mode_of(kwargs.get("mode", Absolute.name)).history
        remembers = (
            kwargs.get("fallback", "previous") == "previous"
        )  # a failed answer repeats the last reward
        # context=False although a context's camera picks the few-shot set (views.py): the frame itself
        # shows which camera drew it, so the reward stays a function of the frame (the cache holds).
        return Capabilities(
            frames=True,
            context=False,
            history=history,
            pure=not (history or remembers),
            env_reward=False,
            examples=True,
        )

    @classmethod
    def check(cls, rm: dict, few_shot: dict, env: dict) -> None:
        """A request longer than the model's context (rm.vllm.server.max_model_len) is refused with
        its numbers; an autostarted server's weights must fit a GPU layout (plan.py)."""
        from vlmrm_exp.rewards.vlm.plan import check_prompt_fits, server_layout

        check_prompt_fits(rm, few_shot, env)
        server = (rm.get("vllm") or {}).get("server") or {}
        if rm.get("backend") == "vllm" and server.get("autostart"):
            server_layout(server, rm.get("card"), rm_name=rm.get("name", "?"))

    @classmethod
    def counterfactual(cls, kwargs: dict, instruction: str) -> dict | None:
        # the opposite objective in place of the mode's instruction; the rest of the prompt (and
        # the few-shot examples, labelled for the true goal) stays
        prompt = dict(kwargs.get("prompt") or {})
        mode = kwargs.get("mode", Absolute.name)
        return {"prompt": {**prompt, mode: {**(prompt.get(mode) or {}), "instruction": instruction}}}

    def __init__(
        self,
        setup: RewardSetup,
        name: str = "vlm",
        model: str | None = None,
        backend: str = "vllm",
        mode: str = Absolute.name,
        offset: int = 1,
        prompt: dict | None = None,
        logprobs: bool = False,
        fallback: str | float = "previous",
        max_tokens: int = 8,
        log_answers: bool = False,
        random_weights: bool = False,
        tiny: str | None = None,
        tiny_dir: str | None = None,
        tiny_processor: str = "small",
        card: dict | None = None,
        vllm: dict | None = None,
        transformers: dict | None = None,
    ):
        super().__init__(name)
        if backend not in BACKENDS:
            raise ConfigError(f"rm.backend={backend!r}: allowed values are {', '.join(BACKENDS)}")
        if not isinstance(offset, int) or isinstance(offset, bool) or offset < 1:
            raise ConfigError(f"rm.offset={offset!r}: must be an integer >= 1")
        self.offset, self.logprobs, self.max_tokens = offset, bool(logprobs), int(max_tokens)
        self.caps = self.declare({"mode": mode, "fallback": fallback})
        self.mode = mode_of(mode)
        prompt = prompt if prompt is not None else (setup.prompt or {}).get("vlm")
        prompt_style(prompt, self.mode, setup.env_name, self.logprobs)
        self.conversation = Conversation(prompt or {}, self.mode, setup.few_shot or {}, setup.env_name)
        self.scale = self.conversation.scale
        # free-form answers (prompt.style=verbatim) get the prompt's own, longer limit
        self.max_tokens = self.conversation.max_tokens or self.max_tokens
        self.stats = {"calls": 0, "parse_failures": 0, "backend_errors": 0}
        # Before an episode's first answer, the fallback "previous" is the scale's worst (absolute) or 0 (relative).
        self.reader = AnswerReader(
            fallback, self.scale.low, self.scale.high, self.mode.start(self.scale), self.stats
        )
        path = resolve_model_path(model, random_weights, tiny, tiny_dir, tiny_processor)
        backend_kwargs = {"vllm": vllm, "transformers": transformers}.get(backend) or {}
        # an autostarted server is laid out by the model's card (rm.vllm.server.parallel=auto)
        if backend == "vllm" and backend_kwargs.get("server"):
            backend_kwargs = {**backend_kwargs, "server": {**backend_kwargs["server"], "card": card}}
        # The backend loads (or connects) first: a missing model fails before any rendering.
        self.backend: VLMBackend = get_class(BACKENDS[backend])(
            model=path,
            max_images=self.conversation.images_per_request,
            run_dir=setup.run_dir,
            seed=setup.seed,
            **backend_kwargs,
        )
        self.conversation.render_examples(setup.render_states, setup.cameras)
        # The study's Figure 3 for this run: the examples as the model sees them, and the messages.
        write_few_shot_preview(self.conversation, setup.run_dir)
        self._frames: dict = {}  # stream -> deque of (episode_step, frame): the mode's, relative mode only
        self._log = self._open_answer_log(setup.run_dir, path, backend) if log_answers else None

    def _open_answer_log(self, run_dir, path: str, backend: str):
        """The run's answer log, opened for the run and headed by what every answer shares."""
        log = open(Path(run_dir) / ANSWER_LOG, "a", encoding="utf-8", buffering=1)  # noqa: SIM115 - open for the run
        log.write(
            json.dumps(
                {
                    "prefix": _describe(self.conversation.prefix),
                    "mode": self.mode.name,
                    "model": path,
                    "backend": backend,
                }
            )
            + "\n"
        )
        return log

    def _reward(self, answer: VLMAnswer, stream) -> tuple[float, bool]:
        """(reward, read): the answer's value clipped to the scale, or the fallback."""
        if answer.error is not None:
            return self.reader.read(None, stream, failed=True)
        value = (
            answer.expected
            if self.logprobs and answer.expected is not None
            else self.conversation.parse(answer.text)
        )
        return self.reader.read(value, stream)

    def _server_restarts(self) -> int | None:
        """The backend's count of lost servers brought back (None: a backend without servers)."""
        return getattr(self.backend, "stats", {}).get("server_restarts")

    def score(self, batch: RewardBatch) -> np.ndarray:
        rewards = np.zeros(len(batch), dtype=np.float32)
        asked, requests = [], []
        for j, ctx in enumerate(batch.contexts):
            self.reader.begin(ctx)  # nothing of the last episode carries over
            frames = self.mode.frames_to_show(batch.frames[j], ctx, self._frames, self.offset)
            if frames is None:
                continue  # relative mode, first frame of the episode: no change
            asked.append(j)
            requests.append(
                VLMRequest(
                    self.conversation.request(frames, ctx.get("camera")),
                    regex=self.conversation.regex,
                    max_tokens=self.max_tokens,
                    logprobs=self.logprobs,
                    choices=self.conversation.choices,
                )
            )
        restarts = self._server_restarts()
        answers = self.backend.generate(requests) if requests else []
        if restarts is not None:  # rm/server_restarts: over the run, across resumes (stats are checkpointed)
            self.stats["server_restarts"] = (
                self.stats.get("server_restarts", 0) + self._server_restarts() - restarts
            )
        if len(answers) != len(requests):
            raise RuntimeError(
                f"{type(self.backend).__name__}.generate returned {len(answers)} answers "
                f"for {len(requests)} requests"
            )
        self.stats["calls"] += len(requests)
        for k, (j, answer) in enumerate(zip(asked, answers)):
            ctx = batch.contexts[j]
            stream = stream_of(ctx)
            rewards[j], read = self._reward(answer, stream)
            if self._log is not None:
                self._log.write(
                    json.dumps(
                        {
                            "env_index": ctx["env_index"],
                            "episode_step": ctx["episode_step"],
                            "query": _describe(requests[k].messages[-1:]),
                            "answer": answer.text,
                            "expected": answer.expected,
                            "error": answer.error,
                            "read": read,
                            "reward": float(rewards[j]),
                        }
                    )
                    + "\n"
                )
        return rewards

    def state(self) -> dict:
        # What the next rewards depend on: each stream's earlier frames and previous reward.
        return {
            "previous": dict(self.reader.previous),
            "frames": {k: (list(buf), buf.maxlen) for k, buf in self._frames.items()},
        }

    def load_state(self, state: dict) -> None:
        self.reader.previous = dict(state["previous"])
        self._frames = {k: deque(items, maxlen=maxlen) for k, (items, maxlen) in state["frames"].items()}

    def close(self) -> None:
        self.backend.close()
        if self._log is not None:
            self._log.close()
            self._log = None


def _describe(messages: list[dict]) -> list[dict]:
    """Messages as JSON: text kept, images as <image HxW>."""
    out = []
    for m in messages:
        parts = []
        for p in m["content"]:
            if p["type"] == "text":
                parts.append(p["text"])
            else:
                shape = getattr(p["image"], "shape", None) or getattr(p["image"], "size", ())
                parts.append(f"<image {'x'.join(str(s) for s in shape[:2])}>")
        out.append({"role": m["role"], "content": parts})
    return out
