"""The vLLM backend's failure paths and server command, without a vLLM server (fast).

The happy paths against a real CPU vLLM server are in test_vllm_integration.py.
"""

from __future__ import annotations

import math
import os
import signal
import socket
import stat
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import compose
from vlmrm_exp.errors import ConfigError
from vlmrm_exp.rewards.base import RewardModelUnavailable
from vlmrm_exp.rewards.vlm.server import VLLMServer, free_port
from vlmrm_exp.rewards.vlm.vllm_backend import VLLMBackend, base_url


def test_base_url_accepts_the_usual_spellings():
    assert base_url("127.0.0.1:8000") == "http://127.0.0.1:8000/v1"
    assert base_url("http://host:8001/") == "http://host:8001/v1"
    assert base_url("https://host/v1") == "https://host/v1"


def test_unreachable_endpoint_fails_fast_naming_url_and_remedy():
    url = f"http://127.0.0.1:{free_port()}/v1"
    started = time.monotonic()
    with pytest.raises(RewardModelUnavailable) as err:
        VLLMBackend("some/model", endpoints=[url], connect_timeout_s=2.0)
    assert time.monotonic() - started < 5
    msg = str(err.value)
    assert url in msg and "make vllm-serve" in msg and "rm.vllm.server.autostart=true" in msg
    assert "\n" not in msg


def test_run_with_unreachable_endpoint_stops_before_training(tmp_path):
    """The whole pipeline: rm=vlm_tiny on the vLLM backend, no server, no autostart."""
    from vlmrm_exp.run import run

    url = f"http://127.0.0.1:{free_port()}/v1"
    cfg = compose(
        [
            "env=cartpole",
            "rm=vlm_tiny",
            "rm.backend=vllm",
            "rm.tiny=qwen2_vl",
            f"rm.tiny_dir={tmp_path / 'models'}",
            "rm.vllm.server.autostart=false",
            f"rm.vllm.endpoints=[{url}]",
            "rm.vllm.connect_timeout_s=2",
        ]
    )
    with pytest.raises(RewardModelUnavailable, match="unreachable"):
        run(cfg, tmp_path / "run")
    assert not (tmp_path / "run" / "metrics.json").exists()


def _script(path, body: str) -> str:
    path.write_text("#!/bin/sh\n" + body)
    path.chmod(path.stat().st_mode | stat.S_IEXEC)
    return str(path)


def test_server_that_exits_at_start_up_reports_its_log(tmp_path):
    exe = _script(tmp_path / "vllm", 'echo "ValueError: no such model $2"\nexit 3\n')
    server = VLLMServer("some/model", executable=exe, port=None, log_dir=tmp_path, startup_timeout_s=30)
    with pytest.raises(RuntimeError, match="exited with code 3") as err:
        server.start()
    assert "no such model some/model" in str(err.value)
    assert (tmp_path / "vllm_server.log").is_file()


def test_server_never_healthy_times_out_and_its_process_group_is_stopped(tmp_path):
    # a "server" that starts a worker and never answers /health
    exe = _script(tmp_path / "vllm", f"sleep 300 &\necho $! > {tmp_path}/worker.pid\nwait\n")
    server = VLLMServer("m", executable=exe, port=None, log_dir=tmp_path, startup_timeout_s=2)
    with pytest.raises(TimeoutError, match="not healthy after"):
        server.start()
    worker = int((tmp_path / "worker.pid").read_text())
    deadline = time.monotonic() + 5
    while _running(worker) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _running(worker)


def _running(pid: int) -> bool:
    """Alive and not a zombie waiting to be reaped."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_autostart_failure_is_one_clear_error(tmp_path):
    exe = _script(tmp_path / "vllm", "exit 1\n")
    model = tmp_path / "m"  # a model dir, so the weights check passes and the server start is what fails
    model.mkdir()
    (model / "config.json").write_text("{}")
    with pytest.raises(RewardModelUnavailable, match=f"could not start the vLLM server for {model}"):
        VLLMBackend(
            str(model), run_dir=str(tmp_path), server={"autostart": True, "executable": exe, "port": None}
        )


def test_autostart_with_missing_weights_fails_before_starting_a_server(tmp_path):
    marker = tmp_path / "started"
    exe = _script(tmp_path / "vllm", f"touch {marker}\nexit 1\n")
    start = time.monotonic()
    with pytest.raises(RewardModelUnavailable, match="cannot load weights for rm.model=no-org/no-such-model"):
        VLLMBackend(
            "no-org/no-such-model",
            run_dir=str(tmp_path),
            server={"autostart": True, "executable": exe, "port": None},
        )
    assert not marker.exists() and time.monotonic() - start < 10


def test_taken_port_is_refused_before_starting(tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        server = VLLMServer("m", executable=_script(tmp_path / "vllm", "exit 0\n"), port=port)
        with pytest.raises(OSError, match=f"port 127.0.0.1:{port} is taken"):
            server.start()


def test_server_flags(monkeypatch, tmp_path):
    exe = _script(tmp_path / "vllm", "exit 0\n")
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "0,1,3")
    args = VLLMServer(
        "org/model",
        executable=exe,
        images_per_prompt=12,
        port=8123,
        max_model_len=4096,
        extra_flags=["--enforce-eager"],
    ).args
    assert args[:3] == [exe, "serve", "org/model"]
    assert args[args.index("--limit-mm-per-prompt") + 1] == '{"image": 12, "video": 0}'
    assert args[args.index("--data-parallel-size") + 1] == "3"
    assert args[args.index("--host") + 1] == "127.0.0.1" and args[args.index("--port") + 1] == "8123"
    assert "--enable-prefix-caching" in args and args[-1] == "--enforce-eager"
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "0,1,2,3")
    four = VLLMServer("m", executable=exe, port=1, parallel={"tensor": 2, "data": 2}).args
    assert four[four.index("--tensor-parallel-size") + 1] == "2"  # two replicas of two GPUs each
    assert four[four.index("--data-parallel-size") + 1] == "2"
    with pytest.raises(
        ConfigError, match="extra_flags has --tensor-parallel-size: set rm.vllm.server.parallel"
    ):
        VLLMServer("m", executable=exe, port=1, extra_flags=["--tensor-parallel-size", "2"])
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "")
    assert "--data-parallel-size" not in VLLMServer("m", executable=exe, port=1).args


def test_serve_entry_sizes_images_for_few_shot_and_mode(tmp_path):
    """`python -m vlmrm_exp.rewards.vlm.server <overrides>` serves what the run will send."""
    from vlmrm_exp.rewards.vlm.server import serve_command

    n_examples = len(compose(["env=cartpole", "few_shot=cartpole"]).few_shot.examples)
    n_pairs = len(compose(["env=cartpole", "few_shot=cartpole"]).few_shot.pairs)
    common = [
        "rm=vlm_tiny",
        "rm.tiny=qwen2_vl",
        f"rm.tiny_dir={tmp_path}",
        "env=cartpole",
        "few_shot=cartpole",
        "rm.vllm.endpoints=[http://127.0.0.1:8321/v1]",
        "rm.vllm.server.port=null",
        # the flags are checked, nothing is started: any executable stands in for `vllm`
        f"rm.vllm.server.executable={sys.executable}",
    ]
    absolute = serve_command(common).args
    relative = serve_command(common + ["rm.mode=relative"]).args
    assert (
        absolute[absolute.index("--limit-mm-per-prompt") + 1] == f'{{"image": {n_examples + 1}, "video": 0}}'
    )
    assert (
        relative[relative.index("--limit-mm-per-prompt") + 1]
        == f'{{"image": {2 * (n_pairs + 1)}, "video": 0}}'
    )
    assert absolute[absolute.index("--port") + 1] == "8321"  # where the run's clients look
    assert absolute[absolute.index("--dtype") + 1] == "float32" and "--enforce-eager" in absolute


class _ScriptedServer:
    """An OpenAI-compatible chat server (aiohttp.web, in a thread) that answers from a script:
    each POST takes the next (status, body) pair; it records the bodies it received. A request
    continuing an assistant message gets ``continuations[<the message so far>]`` as its one
    token's logprob entry (they come concurrently, in no fixed order)."""

    def __init__(
        self,
        script: list[tuple[int, dict]],
        model: str = "m",
        continuations: dict | None = None,
        api_key: str | None = None,
        port: int | None = None,
    ):
        import asyncio

        from aiohttp import web

        self.script, self.received, self.authorization = list(script), [], []

        async def health(_):
            return web.Response(text="ok")

        def refused(request) -> bool:  # vLLM's --api-key: /v1 needs "Authorization: Bearer <key>"
            self.authorization.append(request.headers.get("Authorization"))
            return api_key is not None and request.headers.get("Authorization") != f"Bearer {api_key}"

        async def models(request):
            if refused(request):
                return web.json_response({"error": "Unauthorized"}, status=401)
            return web.json_response({"data": [{"id": model}]})

        async def chat(request):
            if refused(request):
                return web.json_response({"error": "Unauthorized"}, status=401)
            self.received.append(body := await request.json())
            if body.get("continue_final_message"):
                return web.json_response(_reply("", [continuations[body["messages"][-1]["content"]]]))
            status, body = self.script.pop(0) if self.script else (200, _reply("0"))
            return web.json_response(body, status=status)

        app = web.Application(client_max_size=64 * 2**20)
        app.add_routes(
            [
                web.get("/health", health),
                web.get("/v1/models", models),
                web.post("/v1/chat/completions", chat),
            ]
        )
        self.port = port or free_port()
        self.loop = asyncio.new_event_loop()
        self.runner = web.AppRunner(app)
        self.loop.run_until_complete(self.runner.setup())
        self.loop.run_until_complete(web.TCPSite(self.runner, "127.0.0.1", self.port).start())
        self.url = f"http://127.0.0.1:{self.port}/v1"
        self.thread = threading.Thread(target=self.loop.run_forever, daemon=True)
        self.thread.start()

    def close(self):
        """Stop serving and free the port (connections are refused from then on)."""
        import asyncio

        asyncio.run_coroutine_threadsafe(self.runner.cleanup(), self.loop).result(timeout=10)
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join(timeout=5)


def _reply(text: str, logprobs: list | None = None, completion_tokens: int | None = None) -> dict:
    choice = {"index": 0, "message": {"role": "assistant", "content": text}, "finish_reason": "stop"}
    if logprobs is not None:
        choice["logprobs"] = {"content": logprobs}
    reply = {"id": "x", "object": "chat.completion", "choices": [choice]}
    if completion_tokens is not None:
        reply["usage"] = {"prompt_tokens": 20, "completion_tokens": completion_tokens}
    return reply


def _ask(**kw):
    from vlmrm_exp.rewards.vlm.backend import VLMRequest

    content = [{"type": "image", "image": np.zeros((8, 8, 3), np.uint8)}, {"type": "text", "text": "score?"}]
    return VLMRequest([{"role": "user", "content": content}], **kw)


def test_client_retries_server_errors_not_bad_requests_and_reads_answers():
    """The HTTP side of VLLMBackend without vLLM: 5xx is retried, 4xx is the answer's error, the
    regex travels as structured_outputs, and logprob answers give the expected value."""
    tokens = [
        {
            "token": "7",
            "logprob": -0.1,
            "top_logprobs": [{"token": "7", "logprob": -0.1}, {"token": "3", "logprob": -2.4}],
        }
    ]
    server = _ScriptedServer(
        [
            (200, _reply("0")),  # the start-up probe
            (503, {"error": {"message": "overloaded"}}),
            (200, _reply(" 7 ", tokens)),
            (400, {"error": {"message": "prompt too long"}}),
        ]
    )
    backend = VLLMBackend("m", endpoints=[server.url], retries=2, backoff_s=0.01)
    try:
        first = backend.generate([_ask(regex="[0-9]", logprobs=True)])[0]
        second = backend.generate([_ask()])[0]
    finally:
        backend.close()
        server.close()
    assert first.error is None and first.text == "7"
    # no answer set: digit by digit, over the digits seen at the one position
    p7, p3 = math.exp(-0.1), math.exp(-2.4)
    assert first.expected == pytest.approx((7 * p7 + 3 * p3) / (p7 + p3))
    assert second.error == "HTTP 400: prompt too long"
    assert backend.stats["retries"] == 1  # the 503 only; the 400 is not retried
    assert server.received[1]["structured_outputs"] == {"regex": "[0-9]"}
    assert server.received[1]["messages"][0]["content"][0]["image_url"]["url"].startswith(
        "data:image/jpeg;base64,"
    )


def test_extra_body_goes_into_every_request_and_generated_tokens_are_read_back():
    """VLLMBackend(extra_body={"ignore_eos": True}) (the throughput benchmark's like-for-like
    request) sends it in every body, the probe's included, beside the request's own max_tokens
    and nothing else; answers carry usage.completion_tokens. By default nothing is added."""
    script = [(200, _reply("0", completion_tokens=1)), (200, _reply("1 2 3", completion_tokens=4))]
    server = _ScriptedServer(script)
    backend = VLLMBackend("m", endpoints=[server.url], retries=0, extra_body={"ignore_eos": True})
    try:
        answer = backend.generate([_ask(max_tokens=4)])[0]
    finally:
        backend.close()
    default_server = _ScriptedServer([(200, _reply("0")), (200, _reply("7"))])
    default = VLLMBackend("m", endpoints=[default_server.url], retries=0)
    try:
        plain = default.generate([_ask(max_tokens=4)])[0]
    finally:
        default.close()
        default_server.close()
        server.close()
    assert answer.error is None and answer.text == "1 2 3" and answer.output_tokens == 4
    assert [b["ignore_eos"] for b in server.received] == [True, True]  # the probe and the request
    body = server.received[1]
    assert body["max_tokens"] == 4 and body["temperature"] == 0.0
    assert set(body) == {"model", "messages", "max_tokens", "temperature", "ignore_eos"}  # no regex
    assert plain.text == "7" and plain.output_tokens is None  # a reply without usage
    assert all("ignore_eos" not in b for b in default_server.received)


def _entry(token: str, probs: dict[str, float]) -> dict:
    """One position's logprob entry: the chosen token and its top alternatives."""
    top = [{"token": t, "logprob": math.log(p)} for t, p in probs.items()]
    return {"token": token, "logprob": math.log(probs[token]), "top_logprobs": top}


def test_exact_expected_value_continues_the_answer_one_token_at_a_time():
    """Over an answer set the prefixes off the generated path are asked for with requests that
    continue the assistant message by one token; the path's own positions are not asked again."""
    end = "<|im_end|>"
    relative = [_entry("0", {"0": 0.5, "-": 0.3, "1": 0.2}), _entry(end, {end: 0.9, "0": 0.1})]
    zero_to_ten = [_entry("2", {"2": 0.4, "1": 0.4, "7": 0.2}), _entry(end, {end: 1.0})]
    continuations = {
        "-": _entry("1", {"1": 0.8, "2": 0.2}),  # "-2" is no answer: -1 for sure
        "1": _entry(end, {end: 0.6, "0": 0.3, "5": 0.1}),
    }  # "1" or "10"; "15" is no answer
    script = [(200, _reply("0")), (200, _reply("0", relative)), (200, _reply("2", zero_to_ten))]
    server = _ScriptedServer(script, continuations=continuations)
    backend = VLLMBackend("m", endpoints=[server.url], retries=0)
    try:
        choices = {"-1": -1.0, "0": 0.0, "1": 1.0}
        first = backend.generate([_ask(regex="(-1|0|1)", logprobs=True, choices=choices)])[0]
        asked_first = [b for b in server.received if b.get("continue_final_message")]
        second = backend.generate(
            [_ask(regex="(10|[0-9])", logprobs=True, choices={str(v): float(v) for v in range(11)})]
        )[0]
    finally:
        backend.close()
        server.close()
    assert first.text == "0" and first.expected == pytest.approx(0.3 * -1 + 0.2 * 1)
    # p("1") = 0.4 * 0.6/0.9, p("10") = 0.4 * 0.3/0.9
    assert second.text == "2"
    assert second.expected == pytest.approx(0.4 * 2 + 0.4 * (2 / 3 * 1 + 1 / 3 * 10) + 0.2 * 7)
    continued = [b for b in server.received if b.get("continue_final_message")]
    assert [b["messages"][-1] for b in continued] == [
        {"role": "assistant", "content": "-"},
        {"role": "assistant", "content": "1"},
    ]
    assert len(asked_first) == 1
    for body in continued:
        assert body["add_generation_prompt"] is False and body["max_tokens"] == 1
        assert body["logprobs"] is True and body["top_logprobs"] == backend.top_logprobs
        assert "structured_outputs" not in body  # the walk keeps to the answers itself
        assert body["messages"][:-1] == server.received[1]["messages"]  # the same conversation
    assert server.received[1]["structured_outputs"] == {"regex": "(-1|0|1)"}


def test_api_key_of_a_server_the_user_started(monkeypatch):
    """rm.vllm.api_key, else $VLLM_API_KEY, goes out as a Bearer token; a wrong one is one clear line."""
    server = _ScriptedServer([], api_key="user-key")
    try:
        monkeypatch.setenv("VLLM_API_KEY", "user-key")
        backend = VLLMBackend("m", endpoints=[server.url], retries=0)
        assert backend.generate([_ask()])[0].error is None
        backend.close()
        monkeypatch.delenv("VLLM_API_KEY")
        backend = VLLMBackend("m", endpoints=[server.url], retries=0, api_key="user-key")
        backend.close()
        with pytest.raises(
            RewardModelUnavailable, match="refuses our API key .*rm.vllm.api_key or in VLLM_API_KEY"
        ):
            VLLMBackend("m", endpoints=[server.url], retries=0)
    finally:
        server.close()
    assert set(server.authorization[:-1]) == {"Bearer user-key"} and server.authorization[-1] is None


def test_server_key_reaches_vllm_through_its_environment_only(tmp_path):
    exe = _script(tmp_path / "vllm", "exit 0\n")
    server = VLLMServer("m", executable=exe, port=1, api_key="s3cret-key")
    assert "s3cret-key" not in " ".join(server.args) and "--api-key" not in server.args
    assert server.process_env()["VLLM_API_KEY"] == "s3cret-key"


def test_a_bug_in_sending_fails_instead_of_taking_the_fallback(monkeypatch):
    """Only transport and parse failures become error answers (the fallback reward); an exception
    of any other kind inside the client is a bug and reaches the run, which checkpoints and fails."""
    server = _ScriptedServer([(200, _reply("0"))])
    backend = VLLMBackend("m", endpoints=[server.url], retries=0, backoff_s=0.01)

    async def broken(endpoint, body):
        raise TypeError("a bug in the client")

    try:
        monkeypatch.setattr(backend, "_post_once", broken)
        with pytest.raises(TypeError, match="a bug in the client"):
            backend.generate([_ask()])
    finally:
        backend.close()
        server.close()


# ---- servers that come back: a lost autostarted server is restarted, one you started waited for


def _fake_vllm(tmp_path) -> str:
    """``vllm`` as tests/fake_vllm.py (its pids in tmp_path/pids, one line per start)."""
    fake = Path(__file__).with_name("fake_vllm.py")
    return _script(tmp_path / "vllm", f'FAKE_VLLM_PIDS={tmp_path}/pids exec {sys.executable} {fake} "$@"\n')


def _started(tmp_path) -> list[int]:
    return [int(p) for p in (tmp_path / "pids").read_text().split()]


def _autostarted(tmp_path, restarts: int) -> VLLMBackend:
    model = tmp_path / "m"  # a model dir, so the weights check passes
    model.mkdir(exist_ok=True)
    (model / "config.json").write_text("{}")
    server = {"autostart": True, "executable": _fake_vllm(tmp_path), "port": None, "restarts": restarts}
    return VLLMBackend(
        str(model),
        run_dir=str(tmp_path),
        server=server,
        dead_after_s=1.0,
        health_interval_s=0.2,
        retries=1,
        backoff_s=0.05,
    )


def test_killed_autostarted_server_is_restarted_on_its_port_and_the_step_resent(tmp_path):
    backend = _autostarted(tmp_path, restarts=1)
    try:
        url = backend.server.url
        assert [a.text for a in backend.generate([_ask()])] == ["5"]
        os.killpg(_started(tmp_path)[0], signal.SIGKILL)
        answers = backend.generate([_ask(), _ask()])  # the server is gone when the step goes out
        pids = _started(tmp_path)
        assert backend.server.url == url and len(pids) == 2 and _running(pids[1])
        assert [a.text for a in answers] == ["5", "5"] and all(a.error is None for a in answers)
        # the lost attempt is not counted: the resent step is
        assert backend.stats["server_restarts"] == 1 and backend.stats["errors"] == 0
        assert backend.stats["requests"] == 3
        os.killpg(pids[1], signal.SIGKILL)  # restarts=1 is spent: the run stops
        with pytest.raises(RewardModelUnavailable, match=r"; rm.vllm.server.restarts=1 spent$"):
            backend.generate([_ask()])
        assert backend.stats["server_restarts"] == 1 and len(_started(tmp_path)) == 2
    finally:
        backend.close()


def test_hung_autostarted_server_is_killed_and_restarted(tmp_path):
    """SIGSTOP: the process is there and ignores SIGTERM; the restart must kill it (SIGKILL)."""
    backend = _autostarted(tmp_path, restarts=3)
    try:
        hung = _started(tmp_path)[0]
        os.killpg(hung, signal.SIGSTOP)
        assert backend.generate([_ask()])[0].text == "5"
        assert not _running(hung) and backend.stats["server_restarts"] == 1
    finally:
        backend.close()


def _serve_on(port: int) -> _ScriptedServer:
    return _ScriptedServer([], port=port)


def _waiting_backend(url: str, wait_s: float) -> VLLMBackend:
    """A backend on a server the user started: down after 0.5 s of silence, then waited for."""
    return VLLMBackend(
        "m",
        endpoints=[url],
        wait_s=wait_s,
        dead_after_s=0.5,
        health_interval_s=0.2,
        retries=1,
        backoff_s=0.05,
    )


def test_a_server_you_started_is_waited_for_up_to_wait_s(tmp_path):
    server = _ScriptedServer([(200, _reply("0")), (200, _reply("7"))])
    port = server.port
    backend = _waiting_backend(server.url, wait_s=30)
    back = {}
    try:
        server.close()  # gone: connections refused
        timer = threading.Timer(3.0, lambda: back.setdefault("server", _serve_on(port)))
        timer.start()
        started = time.monotonic()
        answer = backend.generate([_ask()])[0]
        took = time.monotonic() - started
        assert answer.error is None and answer.text == "0"  # the new server's default answer
        assert took >= 3.0 and backend.stats["server_restarts"] == 1
    finally:
        backend.close()
        timer.join()
        if "server" in back:
            back["server"].close()


def test_a_server_you_started_that_stays_away_stops_the_run_after_wait_s():
    server = _ScriptedServer([(200, _reply("0"))])
    backend = _waiting_backend(server.url, wait_s=1.5)
    try:
        server.close()
        started = time.monotonic()
        with pytest.raises(RewardModelUnavailable, match=r"; not back within rm.vllm.wait_s=1.5 s$"):
            backend.generate([_ask()])
        assert 1.5 <= time.monotonic() - started < 10 and backend.stats["server_restarts"] == 0
    finally:
        backend.close()


def test_a_pending_stop_signal_cuts_the_wait_for_a_lost_server_short():
    """SLURM follows its pre-emption signal with a kill: a run waiting rm.vllm.wait_s for its server
    must give up at once and checkpoint (run.learn then stops as for the signal)."""
    from vlmrm_exp.learn.signals import SignalCatcher

    server = _ScriptedServer([(200, _reply("0"))])
    backend = _waiting_backend(server.url, wait_s=120)
    catcher = SignalCatcher()
    try:
        server.close()
        with catcher:
            threading.Timer(2.0, lambda: setattr(catcher, "received", signal.SIGTERM)).start()
            started = time.monotonic()
            with pytest.raises(RewardModelUnavailable, match="; a stop signal arrived while waiting for it$"):
                backend.generate([_ask()])
            assert time.monotonic() - started < 10  # not the 120 s wait
    finally:
        backend.close()


def test_a_pending_stop_signal_stops_a_restart_that_is_still_starting(tmp_path):
    """A restarted server that takes long to come up is given up (and stopped) once a signal is pending."""
    exe = _script(tmp_path / "vllm", f"sleep 300 &\necho $! > {tmp_path}/worker.pid\nwait\n")  # never healthy
    server = VLLMServer("m", executable=exe, port=None, log_dir=tmp_path, startup_timeout_s=600)
    calls = []
    started = time.monotonic()
    with pytest.raises(TimeoutError, match="given up after"):
        server.start(give_up=lambda: calls.append(1) or len(calls) >= 3)
    assert time.monotonic() - started < 30 and server.proc is None
