"""The vLLM backend: VLM conversations sent to OpenAI-compatible vLLM servers, all at once.

One ``generate`` call carries every env's conversation of a vectorized step. They all go out
concurrently (bounded by ``concurrency``) from an asyncio loop that lives in a background
thread for the backend's lifetime, so HTTP connections stay open between steps. With several
``endpoints`` (data-parallel servers) each request goes to the endpoint with the fewest requests
in flight; an endpoint that fails to connect is skipped for a while, and failed requests are
retried elsewhere with exponential backoff.

Liveness: beside the requests, every endpoint's ``/health`` is polled every ``health_interval_s``
over its own connection (never queued behind generations). An endpoint that has not answered it
for ``dead_after_s`` (a killed or a hung server: SIGSTOP, a frozen node) is declared down at once:
its requests in flight are cut and retried elsewhere, and with no endpoint left the run stops
cleanly (RewardModelUnavailable) within about ``dead_after_s`` plus one health check (its
timeout and ``health_interval_s``) instead of after the long ``timeout_s`` of every retry. A
slow server that still answers ``/health`` keeps ``timeout_s``.

Recovery, before the run stops: a server this backend started is killed (whatever is left of it)
and started again on the same port, at most ``server.restarts`` times in the run's process; one
you started is waited for up to ``wait_s``. Either way the whole step is sent again (greedy
answers: the same rewards as if nothing had happened) and ``stats["server_restarts"]`` counts it.

API keys: a server this backend starts gets a random key of its own (``vllm serve`` reads it from
VLLM_API_KEY, so it appears in no command line or log), sent as ``Authorization: Bearer``; other
programs on the machine cannot use it. A server you started takes ``api_key`` (else the
VLLM_API_KEY environment variable, else none).

Images travel as base64 JPEG data URLs in ``image_url`` parts. The few-shot images are the same
in every request, so their encodings are cached by content; the server's prefix cache then
reuses their KV blocks across requests.

Requests go out through aiohttp, not the OpenAI client over httpx: with many requests in
flight the httpx transport gets far fewer requests per second from the same server than
aiohttp (what vLLM's own benchmark tool uses) does, and the client's response objects cost
more on top; the chat completions API is a JSON POST, so the body and the answer are plain
dicts here.

Numbers are forced with vLLM structured outputs (``structured_outputs: {regex: ...}``; the older
``guided_regex`` field is silently ignored by current vLLM, which would leave answers unforced).

Log-probabilities over a closed answer set (``VLMRequest.choices``) are exact up to the server's
top-k: the answer's own positions give the next-token distributions along its path, and each
other answer prefix worth following is one more request that continues the assistant message
by one token (``continue_final_message``); all of a step's requests walk their tries at once.
"""

from __future__ import annotations

import asyncio
import base64
import hashlib
import io
import json
import logging
import os
import random
import re
import secrets
import threading
import time
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from vlmrm_exp.rewards.vlm.backend import (
    END,
    RewardModelUnavailable,
    TokenStep,
    VLMAnswer,
    VLMBackend,
    VLMRequest,
    exact_expectation,
    expected_value,
)

log = logging.getLogger("vlmrm_exp")

HOW_TO_SERVE = (
    "start one with `make vllm-serve` (python -m vlmrm_exp.rewards.vlm.server rm=<this rm>), "
    "or let the run start it: rm.vllm.server.autostart=true"
)


def base_url(endpoint: str) -> str:
    """``host:port``, ``http://host:port`` or ``http://host:port/v1`` -> ``http://host:port/v1``."""
    url = endpoint.strip().rstrip("/")
    if "://" not in url:
        url = "http://" + url
    return url if url.endswith("/v1") else url + "/v1"


class ImageEncoder:
    """uint8 (H, W, 3) arrays or PIL images -> JPEG data URLs, cached by content (LRU)."""

    def __init__(self, quality: int = 90, cache_size: int = 1024):
        self.quality, self.cache_size = quality, cache_size
        self._cache: OrderedDict[bytes, str] = OrderedDict()

    def __call__(self, image) -> str:
        from PIL import Image

        if isinstance(image, Image.Image):
            pil, raw = image.convert("RGB"), None
        else:
            arr = np.ascontiguousarray(image, dtype=np.uint8)
            pil, raw = None, arr
        key = hashlib.blake2b(raw.data if raw is not None else pil.tobytes(), digest_size=16).digest()
        key += repr(raw.shape if raw is not None else pil.size).encode()
        url = self._cache.get(key)
        if url is not None:
            self._cache.move_to_end(key)
            return url
        buf = io.BytesIO()
        (pil or Image.fromarray(raw)).save(buf, format="JPEG", quality=self.quality)
        url = "data:image/jpeg;base64," + base64.b64encode(buf.getvalue()).decode("ascii")
        self._cache[key] = url
        if len(self._cache) > self.cache_size:
            self._cache.popitem(last=False)
        return url


class _Endpoint:
    """One server: its client, the requests in flight on it, until when it is skipped, and its
    liveness (``dead`` is set while /health has not answered for ``dead_after_s``)."""

    def __init__(self, url: str, client):
        self.url, self.client = url, client
        self.in_flight, self.sent, self.down_until = 0, 0, 0.0
        self.last_alive = time.monotonic()
        self.dead = asyncio.Event()

    @property
    def health_url(self) -> str:
        return self.url[: -len("/v1")] + "/health"


def resolve_api_key(api_key: str | None) -> str | None:
    """The key for a server the user started: ``rm.vllm.api_key``, else $VLLM_API_KEY, else none."""
    return api_key or os.environ.get("VLLM_API_KEY") or None


# How servers spell special tokens in logprobs (<|im_end|>, <end_of_turn>, </s>): the end of the answer.
SPECIAL_TOKEN = re.compile(r"</?[^<>\s]+>")


def next_token_dist(entries: list[dict]) -> dict[str, float]:
    """{token: logprob} from OpenAI-style logprob entries, special tokens (and tokens that spell
    nothing) merged into END."""
    dist: dict[str, float] = {}
    for tok, lp in {e["token"]: e["logprob"] for e in entries if e.get("logprob") is not None}.items():
        key = END if SPECIAL_TOKEN.fullmatch(tok) else tok
        dist[key] = lp if key not in dist else float(np.logaddexp(dist[key], lp))
    return dist


# Not retried: the request itself is wrong (too long, too many images); other requests may be fine.
FATAL_STATUS = (400, 404, 413, 422)


class _HTTPError(Exception):
    """A non-200 answer from the server: its status and the first line of its message."""

    def __init__(self, status: int, text: str):
        try:
            message = json.loads(text).get("error", {}).get("message") or text
        except (ValueError, AttributeError):
            message = text
        super().__init__(f"HTTP {status}: {str(message).strip()[:300]}")
        self.status = status


class _ServerGone(Exception):
    """A request that could not reach any server (connection refused, timeouts) after all retries."""


# What may cut the exact log-probability expectation short without being a bug: a continuation
# request that failed, or a reply without the expected entries.
EXPECTATION_FAILURES = (_ServerGone, _HTTPError, json.JSONDecodeError, KeyError, IndexError)


class _EndpointDown(Exception):
    """The liveness check declared the endpoint a request was waiting on down."""


class VLLMBackend(VLMBackend):
    """Answers conversations with a vLLM server's chat completions API.

    Arguments after ``seed`` are the keys of ``rm.vllm``:
      endpoints: server base URLs (data-parallel servers are balanced by requests in flight).
      served_model_name: the model id the server serves, when it differs from ``model``.
      concurrency: requests in flight at once over all endpoints.
      timeout_s: per-request timeout; retries/backoff_s: attempts after the first, and the first wait
          (doubling, with jitter) between them.
      connect_timeout_s: the start-up check of each endpoint; jpeg_quality: image encoding.
      api_key: the key of a server you started (None: $VLLM_API_KEY, else none); an autostarted
          server gets a random one instead.
      health_interval_s / dead_after_s: the liveness check (see the module docstring).
      wait_s: how long a lost server you started is waited for before the run stops (0: not at all).
      top_logprobs: alternatives per position read for ``VLMAnswer.expected``.
      extra_body: fields added to every chat completions body as they are, e.g. vLLM's
          ``{"ignore_eos": true}`` so that every answer is ``max_tokens`` long (the throughput
          benchmark, to match ``vllm bench serve --ignore-eos``). None (the default, and training's):
          nothing added.
      server: ``rm.vllm.server`` (see server.py); with ``autostart: true`` this backend starts
          ``vllm serve`` for ``model`` and uses it instead of ``endpoints``.
    """

    def __init__(
        self,
        model: str,
        max_images: int = 1,
        run_dir: str | None = None,
        seed: int = 0,
        *,
        endpoints: list[str] | tuple = ("http://127.0.0.1:8000/v1",),
        served_model_name: str | None = None,
        api_key: str | None = None,
        concurrency: int = 64,
        timeout_s: float = 120.0,
        retries: int = 4,
        backoff_s: float = 1.0,
        connect_timeout_s: float = 5.0,
        jpeg_quality: int = 90,
        top_logprobs: int = 10,
        health_interval_s: float = 2.0,
        dead_after_s: float = 15.0,
        wait_s: float = 0.0,
        extra_body: dict | None = None,
        server: dict | None = None,
    ):
        del seed  # greedy decoding: nothing to seed
        self.model_name = served_model_name or model
        self._api_key = resolve_api_key(api_key)  # never logged
        self.health_interval_s, self.dead_after_s = float(health_interval_s), float(dead_after_s)
        self.wait_s = float(wait_s)
        self.concurrency, self.timeout_s = int(concurrency), float(timeout_s)
        self.retries, self.backoff_s, self.top_logprobs = int(retries), float(backoff_s), int(top_logprobs)
        self.encode = ImageEncoder(jpeg_quality)
        self.extra_body = dict(extra_body or {})
        # peak_in_flight: most requests in flight at once (all of a step's envs, when concurrency allows)
        # server_restarts: servers restarted, or waited back, after being lost (then the step is resent)
        self.stats = {"requests": 0, "retries": 0, "errors": 0, "peak_in_flight": 0, "server_restarts": 0}
        self.server = None
        self.max_restarts = int((server or {}).get("restarts", 0))
        if server and server.get("autostart"):
            endpoints = [self._autostart(model, max_images, run_dir, server, float(connect_timeout_s))]
        if not endpoints:
            raise RewardModelUnavailable(f"rm.vllm.endpoints is empty; {HOW_TO_SERVE}")
        self.urls = [base_url(e) for e in endpoints]
        try:
            for url in self.urls:
                self._check(url, float(connect_timeout_s))
        except RewardModelUnavailable:
            self.close()
            raise
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever, name="vllm-client", daemon=True)
        self._thread.start()
        self._endpoints = self._run(self._make_endpoints())
        self._watchers = self._run(self._start_watchers())
        self._probe(max_images)

    def _autostart(
        self, model: str, max_images: int, run_dir: str | None, server: dict, timeout: float
    ) -> str:
        """Start ``vllm serve`` (or use the one already serving this model at host:port); its URL."""
        from vlmrm_exp.rewards.vlm.server import VLLMServer
        from vlmrm_exp.rewards.weights import check_hf_model

        if server.get("port"):
            url = f"http://{server.get('host', '127.0.0.1')}:{server['port']}/v1"
            try:  # a server someone started, with the user's key (rm.vllm.api_key / $VLLM_API_KEY)
                self._check(url, min(timeout, 2.0))
                log.info("vLLM server already running at %s with %s: using it", url, self.model_name)
                return url
            except RewardModelUnavailable:
                pass
        check_hf_model(model)  # seconds, instead of a server start-up that fails on missing weights
        if self.model_name != model:  # rm.vllm.served_model_name: serve under that name
            server = {
                **server,
                "extra_flags": [*server.get("extra_flags", []), "--served-model-name", self.model_name],
            }
        key = secrets.token_urlsafe(32)  # this run's server: only this run can use it
        try:
            self.server = VLLMServer(
                model, images_per_prompt=max_images, log_dir=run_dir, api_key=key, **server
            ).start()
            self._api_key = key
        except (OSError, RuntimeError, TimeoutError) as e:
            raise RewardModelUnavailable(f"could not start the vLLM server for {model}: {e}") from None
        return self.server.url

    # ---- start-up check -------------------------------------------------------------------
    def _headers(self) -> dict:
        return {"Authorization": f"Bearer {self._api_key}"} if self._api_key else {}

    def _check(self, url: str, timeout: float) -> None:
        """The endpoint answers /health and /v1/models within ``timeout`` and serves our model."""
        import httpx

        try:
            health = httpx.get(url[: -len("/v1")] + "/health", timeout=timeout)
            health.raise_for_status()
            models = httpx.get(url + "/models", timeout=timeout, headers=self._headers())
            if models.status_code == 401:
                raise RewardModelUnavailable(
                    f"vLLM endpoint {url} refuses our API key (401 Unauthorized); give the key it was started "
                    "with as rm.vllm.api_key or in VLLM_API_KEY"
                )
            models.raise_for_status()
            served = [m["id"] for m in models.json().get("data", [])]
        except (httpx.HTTPError, ValueError, KeyError) as e:
            raise RewardModelUnavailable(
                f"vLLM endpoint {url} is unreachable ({type(e).__name__}: {e}); {HOW_TO_SERVE}"
            ) from None
        if self.model_name not in served:
            raise RewardModelUnavailable(
                f"vLLM endpoint {url} serves {', '.join(served) or 'no model'}, "
                f"not {self.model_name}; start it with this model, or set "
                "rm.vllm.served_model_name to the name it serves"
            )

    def _probe(self, images: int) -> None:
        """One request with as many frame-sized images as a conversation holds: a server started with
        a smaller --limit-mm-per-prompt or --max-model-len fails here, not as a fallback reward in
        every step of a long run."""
        blank = np.full((224, 224, 3), 128, dtype=np.uint8)
        content = [{"type": "image", "image": blank} for _ in range(max(1, images))]
        content.append({"type": "text", "text": "0"})
        answer = self.generate([VLMRequest([{"role": "user", "content": content}], max_tokens=1)])[0]
        self.stats.update(requests=0, errors=0, peak_in_flight=0)
        if answer.error is not None:
            self.close()
            raise RewardModelUnavailable(
                f"vLLM server {self.urls[0]} rejects a conversation with {images} images ({answer.error}); "
                "serve it for this run's rm/few_shot/env (python -m vlmrm_exp.rewards.vlm.server <the run's "
                "overrides>), raise rm.vllm.server.max_model_len, or use fewer few-shot examples"
            )

    # ---- the event loop in the background thread ------------------------------------------
    def _run(self, coro):
        return asyncio.run_coroutine_threadsafe(coro, self._loop).result()

    async def _make_endpoints(self) -> list[_Endpoint]:
        import aiohttp

        # Our own retries (across endpoints) handle failures; each pool fits all requests in flight.
        self._semaphore = asyncio.Semaphore(self.concurrency)
        self._all_dead = asyncio.Event()
        headers = self._headers()
        timeout = aiohttp.ClientTimeout(total=self.timeout_s)
        return [
            _Endpoint(
                url,
                aiohttp.ClientSession(
                    connector=aiohttp.TCPConnector(limit=self.concurrency),
                    headers=headers,
                    timeout=timeout,
                ),
            )
            for url in self.urls
        ]

    def _pick(self) -> _Endpoint:
        """The up endpoint with the fewest requests in flight (all live ones if none is up)."""
        now = time.monotonic()
        live = [e for e in self._endpoints if not e.dead.is_set()] or self._endpoints
        up = [e for e in live if e.down_until <= now] or live
        return min(up, key=lambda e: e.in_flight)

    # ---- liveness ------------------------------------------------------------------------
    async def _start_watchers(self) -> list[asyncio.Task]:
        import aiohttp

        # A session of its own: health checks never wait behind the generations' connection pool.
        probe_timeout = max(1.0, min(5.0, self.dead_after_s / 3))
        self._health = aiohttp.ClientSession(timeout=aiohttp.ClientTimeout(total=probe_timeout))
        return [asyncio.ensure_future(self._watch(e)) for e in self._endpoints]

    async def _watch(self, endpoint: _Endpoint) -> None:
        import aiohttp

        while True:
            try:
                async with self._health.get(endpoint.health_url) as resp:
                    alive = resp.status == 200
            except (TimeoutError, aiohttp.ClientError, OSError):
                alive = False
            now = time.monotonic()
            if alive:
                endpoint.last_alive = now
                if endpoint.dead.is_set():
                    endpoint.dead.clear()
                    self._all_dead.clear()
                    log.warning("vLLM endpoint %s answers /health again", endpoint.url)
            elif not endpoint.dead.is_set() and now - endpoint.last_alive >= self.dead_after_s:
                endpoint.dead.set()
                log.warning(
                    "vLLM endpoint %s has not answered /health for %.0f s: taken as down",
                    endpoint.url,
                    now - endpoint.last_alive,
                )
                if all(e.dead.is_set() for e in self._endpoints):
                    self._all_dead.set()
            await asyncio.sleep(self.health_interval_s)

    def _down_message(self) -> str:
        now = time.monotonic()
        return "; ".join(
            f"{e.url} has not answered /health for {now - e.last_alive:.0f} s (killed or hung)"
            for e in self._endpoints
        )

    async def _post(self, endpoint: _Endpoint, body: dict):
        """One attempt on ``endpoint``, cut short if the liveness check declares it down meanwhile."""
        post = asyncio.ensure_future(self._post_once(endpoint, body))
        down = asyncio.ensure_future(endpoint.dead.wait())
        try:
            await asyncio.wait({post, down}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            down.cancel()
        if post.done():
            return post.result()
        post.cancel()
        raise _EndpointDown(f"{endpoint.url} has not answered /health for {self.dead_after_s:.0f} s")

    async def _post_once(self, endpoint: _Endpoint, body: dict):
        async with endpoint.client.post(endpoint.url + "/chat/completions", json=body) as resp:
            if resp.status == 200:
                return await resp.json()
            return _HTTPError(resp.status, await resp.text())

    # ---- requests -------------------------------------------------------------------------
    def generate(self, requests: list[VLMRequest]) -> list[VLMAnswer]:
        """One answer per request; a lost server is restarted (or waited for) and the step resent."""
        while True:
            try:
                return self._generate(requests)
            except RewardModelUnavailable as lost:
                given_up = self._recover(lost)
                if given_up is not None:
                    raise RewardModelUnavailable(f"{lost}{given_up}") from None

    def _recover(self, lost: RewardModelUnavailable) -> str | None:
        """After ``lost``: None once a server answers again (ours restarted, yours back within
        ``wait_s``), else why the run stops (the restarts spent, the wait run out, a pre-emption
        signal: the run must checkpoint now, not after a long wait)."""
        from vlmrm_exp.errors import stop_pending

        if stop_pending():
            return "; a stop signal is pending: not waiting for it"
        if self.server is not None:
            if self.stats["server_restarts"] >= self.max_restarts:
                return f"; rm.vllm.server.restarts={self.max_restarts} spent"
            self.stats["server_restarts"] += 1
            log.warning(
                "%s; restarting it (%d of rm.vllm.server.restarts=%d)",
                lost,
                self.stats["server_restarts"],
                self.max_restarts,
            )
            try:
                self.server.restart(give_up=stop_pending)
            except (OSError, RuntimeError, TimeoutError) as e:
                return f"; restarting it failed: {e}"
        else:
            if self.wait_s <= 0:
                return ""
            log.warning("%s; waiting up to %.0f s for it to answer again (rm.vllm.wait_s)", lost, self.wait_s)
            deadline = time.monotonic() + self.wait_s
            while not self._any_up():
                if time.monotonic() > deadline:
                    return f"; not back within rm.vllm.wait_s={self.wait_s:g} s"
                if stop_pending():
                    return "; a stop signal arrived while waiting for it"
                time.sleep(self.health_interval_s)
            self.stats["server_restarts"] += 1
        self._run(self._revive())
        return None

    async def _revive(self) -> None:
        """Every endpoint as new after a recovery: alive, not skipped, fresh connections (the
        pooled ones went to the process that is gone)."""
        import aiohttp

        for e in self._endpoints:
            old = e.client
            e.client = aiohttp.ClientSession(
                connector=aiohttp.TCPConnector(limit=self.concurrency),
                headers=self._headers(),
                timeout=old.timeout,
            )
            await old.close()
            e.last_alive, e.down_until = time.monotonic(), 0.0
            e.dead.clear()
        self._all_dead.clear()

    def _generate(self, requests: list[VLMRequest]) -> list[VLMAnswer]:
        if not requests:
            return []
        bodies = [self._body(r) for r in requests]
        results = self._run(self._gather(bodies))
        answers, gone = [], 0
        for req, res in zip(requests, results):
            if isinstance(res, _ServerGone):
                gone += 1
                answers.append(VLMAnswer(error=str(res)))
            elif isinstance(res, _HTTPError):
                answers.append(VLMAnswer(error=str(res).splitlines()[0]))
            elif isinstance(res, json.JSONDecodeError):  # a 200 reply that is not JSON
                answers.append(VLMAnswer(error=f"{type(res).__name__}: {res}".splitlines()[0][:300]))
            elif isinstance(res, BaseException):
                raise res  # not a transport or parse failure: a bug, which fails the run (run.learn)
            else:
                answers.append(self._answer(req, res))
        exact = [
            k
            for k, (req, a) in enumerate(zip(requests, answers))
            if req.logprobs and req.choices and a.error is None
        ]
        if exact:  # each walk waits on its own continuation requests: threads let them all overlap
            with ThreadPoolExecutor(max_workers=min(len(exact), self.concurrency)) as pool:
                values = list(pool.map(lambda k: self._exact_expected(requests[k], results[k]), exact))
            for k, value in zip(exact, values):
                if value is not None:
                    answers[k].expected = value
        if gone and self._all_dead.is_set():
            where = f" (server log: {self.server.log_path})" if self.server and self.server.log_path else ""
            raise RewardModelUnavailable(f"vLLM server lost: {self._down_message()}{where}")
        if gone and not self._any_up():
            where = f" (server log: {self.server.log_path})" if self.server and self.server.log_path else ""
            raise RewardModelUnavailable(
                f"no vLLM server answers any more ({', '.join(self.urls)}) after {self.retries} retries: "
                f"{next(a.error for a in answers if a.error)}{where}"
            )
        # counted only once the step stands: a step resent after a recovery counts once
        self.stats["requests"] += len(requests)
        self.stats["errors"] += sum(a.error is not None for a in answers)
        return answers

    def _body(self, req: VLMRequest) -> dict:
        body = {
            "model": self.model_name,
            "messages": [self._message(m) for m in req.messages],
            "max_tokens": req.max_tokens,
            "temperature": 0.0,
        }
        if req.regex:
            body["structured_outputs"] = {"regex": req.regex}
        if req.logprobs:
            body.update(logprobs=True, top_logprobs=self.top_logprobs)
        body.update(self.extra_body)
        return body

    def _message(self, message: dict) -> dict:
        content = message["content"]
        if isinstance(content, str):
            return message
        parts = []
        for part in content:
            if part.get("type") == "image":
                parts.append({"type": "image_url", "image_url": {"url": self.encode(part["image"])}})
            else:
                parts.append(part)
        return {**message, "content": parts}

    async def _gather(self, bodies: list[dict]) -> list:
        return await asyncio.gather(*(self._send(b) for b in bodies), return_exceptions=True)

    async def _send(self, body: dict):
        import aiohttp

        async with self._semaphore:
            for attempt in range(self.retries + 1):
                endpoint = self._pick()
                endpoint.in_flight += 1
                endpoint.sent += 1
                self.stats["peak_in_flight"] = max(
                    self.stats["peak_in_flight"], sum(e.in_flight for e in self._endpoints)
                )
                try:
                    answer = await self._post(endpoint, body)
                    if not isinstance(answer, _HTTPError):
                        return answer
                    last = answer
                    if last.status in FATAL_STATUS:
                        raise last
                except (TimeoutError, aiohttp.ClientConnectionError) as e:  # refused, reset, timed out
                    endpoint.down_until = time.monotonic() + self.backoff_s * 2**attempt
                    last = e
                except _EndpointDown as e:
                    last = e
                except aiohttp.ClientError as e:
                    last = e
                finally:
                    endpoint.in_flight -= 1
                if self._all_dead.is_set():
                    break  # no endpoint is alive: no point retrying
                if attempt < self.retries:
                    self.stats["retries"] += 1
                    try:  # the backoff, cut short when the last endpoint is declared down
                        await asyncio.wait_for(
                            self._all_dead.wait(), self.backoff_s * 2**attempt * (0.5 + random.random())
                        )
                        break
                    except TimeoutError:
                        pass
            first_line = str(last).splitlines()[0][:300] if str(last) else ""
            raise _ServerGone(
                f"{type(last).__name__} from {endpoint.url} after {attempt} retries: {first_line}"
            )

    def _answer(self, req: VLMRequest, response: dict) -> VLMAnswer:
        choice = response["choices"][0]
        raw = choice["message"].get("content") or ""
        expected = None
        tokens = (choice.get("logprobs") or {}).get("content") if req.logprobs else None
        if tokens:
            steps, text = [], ""
            for t in tokens:
                if len(text) >= len(raw):  # the end-of-turn token and anything after the content
                    break
                text += t["token"]
                steps.append(
                    TokenStep(t["token"], {a["token"]: a["logprob"] for a in t.get("top_logprobs") or []})
                )
            expected = expected_value(steps, req)
        generated = (response.get("usage") or {}).get("completion_tokens")
        return VLMAnswer(
            text=raw.strip(), expected=expected, output_tokens=None if generated is None else int(generated)
        )

    def _exact_expected(self, req: VLMRequest, response: dict) -> float | None:
        """``exact_expectation`` over ``req.choices``, or None (then ``expected`` stays the digit-by-digit
        value) when the answer has no logprobs or a continuation request fails.

        Only the server's top-k alternatives are seen at each prefix: tokens missing from it count
        as probability ~0, and the expectation is renormalised over what was observed."""
        known, prefix = {}, ""
        for t in (response["choices"][0].get("logprobs") or {}).get("content") or []:
            known[prefix] = next_token_dist([t, *(t.get("top_logprobs") or [])])
            prefix += t["token"]
        if "" not in known:
            return None

        def next_token_logprobs(prefixes: list[str]) -> list[dict[str, float]]:
            missing = [p for p in prefixes if p not in known]
            replies = (
                self._run(self._gather([self._continuation_body(req, p) for p in missing])) if missing else []
            )
            for p, reply in zip(missing, replies):
                if isinstance(reply, Exception):
                    raise reply
                entries = (reply["choices"][0].get("logprobs") or {}).get("content") or [{}]
                known[p] = next_token_dist([entries[0], *(entries[0].get("top_logprobs") or [])])
            return [known[p] for p in prefixes]

        try:
            return exact_expectation(req.choices, next_token_logprobs)
        except EXPECTATION_FAILURES as e:  # the digit-by-digit value stands in
            log.warning("vLLM backend: exact expected value failed (%s: %s)", type(e).__name__, str(e)[:200])
            return None

    def _continuation_body(self, req: VLMRequest, prefix: str) -> dict:
        """One token after the partial answer ``prefix``, with its top-k alternatives. No regex: the
        walk itself keeps to the answers (the server's logprobs are the model's own either way)."""
        body = self._body(VLMRequest(req.messages, max_tokens=1, logprobs=True))
        body["messages"].append({"role": "assistant", "content": prefix})
        body.update(continue_final_message=True, add_generation_prompt=False)
        return body

    def _any_up(self) -> bool:
        import httpx

        for url in self.urls:
            try:
                if httpx.get(url[: -len("/v1")] + "/health", timeout=5.0).status_code == 200:
                    return True
            except httpx.HTTPError:
                pass
        return False

    def close(self) -> None:
        loop = getattr(self, "_loop", None)
        if loop is not None and loop.is_running():

            async def _close_clients():
                for task in getattr(self, "_watchers", []):
                    task.cancel()
                for e in getattr(self, "_endpoints", []):
                    await e.client.close()
                if getattr(self, "_health", None) is not None:
                    await self._health.close()

            try:
                self._run(_close_clients())
            finally:
                loop.call_soon_threadsafe(loop.stop)
                self._thread.join(timeout=5)
                loop.close()
            self._loop = None
        if self.server is not None:
            self.server.close()
            self.server = None
