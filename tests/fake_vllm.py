"""A stand-in for ``vllm serve`` in fast tests: the command line VLLMServer builds (``serve
<model> --host H --port P ...``), the three routes the backend uses, and every chat answered
"5". It serves until killed; each start appends its pid to ``$FAKE_VLLM_PIDS`` so a test can
kill the running one. The real server is in test_vllm_integration.py.
"""

from __future__ import annotations

import argparse
import os
import sys


def main(argv: list[str]) -> None:
    from aiohttp import web

    parser = argparse.ArgumentParser()
    parser.add_argument("command")
    parser.add_argument("model")
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, required=True)
    args, _ = parser.parse_known_args(argv)
    key = os.environ.get("VLLM_API_KEY")
    if os.environ.get("FAKE_VLLM_PIDS"):
        with open(os.environ["FAKE_VLLM_PIDS"], "a") as f:
            f.write(f"{os.getpid()}\n")

    def allowed(request) -> bool:
        return key is None or request.headers.get("Authorization") == f"Bearer {key}"

    async def health(_):
        return web.Response(text="ok")

    async def models(request):
        if not allowed(request):
            return web.json_response({"error": "Unauthorized"}, status=401)
        return web.json_response({"data": [{"id": args.model}]})

    async def chat(request):
        if not allowed(request):
            return web.json_response({"error": "Unauthorized"}, status=401)
        await request.json()
        message = {"role": "assistant", "content": "5"}
        return web.json_response({"choices": [{"index": 0, "message": message, "finish_reason": "stop"}]})

    app = web.Application(client_max_size=64 * 2**20)
    app.add_routes(
        [web.get("/health", health), web.get("/v1/models", models), web.post("/v1/chat/completions", chat)]
    )
    web.run_app(app, host=args.host, port=args.port, print=None)


if __name__ == "__main__":
    main(sys.argv[1:])
