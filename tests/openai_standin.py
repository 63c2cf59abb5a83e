"""An OpenAI-compatible stand-in server on 127.0.0.1, started inside a test (never the network).

``StandIn(mode)`` serves ``GET /v1/models`` and ``POST /v1/chat/completions`` from a thread
(``models_ok``: the model list answers even when the mode makes completions fail, as when a
server breaks in the middle of a sweep), and Ollama's routes (``/api/chat``, ``/api/generate``,
``/api/show``) for the self-hosted recipes. ``requests`` lists (path, JSON body) of every POST;
``usage`` is the (prompt, completion) token count each answer reports.
Modes: ``ok`` (a scripted answer, or one built by ``answer(messages)``), ``500``, ``404``, ``401``,
``hang`` (never answers until stopped), ``garbage`` (not JSON), ``truncated`` (half a JSON body),
``big`` (a 1 MB answer), ``surrogate`` (an answer holding a lone surrogate), ``empty``
(an empty answer), ``drip`` (a good answer whose body comes one byte every ``drip_s`` seconds,
after the headers) and ``drip_head`` (the status line and headers drip too): never idle for
long, so only a wall-clock bound stops them. ``refused()`` returns a base URL on which nothing listens.
"""

from __future__ import annotations

import json
import socket
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Callable

MODEL = "standin-model"


def refused() -> str:
    """Return an api_base on 127.0.0.1 where nothing listens (connection refused)."""
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return f"http://127.0.0.1:{port}/v1"


def _completion(text: str, finish: str = "stop", usage: tuple[int, int] = (10, 5)) -> dict:
    return {"id": "chatcmpl-standin", "object": "chat.completion", "created": 0, "model": MODEL,
            "choices": [{"index": 0, "message": {"role": "assistant", "content": text}, "finish_reason": finish}],
            "usage": {"prompt_tokens": usage[0], "completion_tokens": usage[1], "total_tokens": sum(usage)}}


def _ollama(path: str, model: str | None, text: str, usage: tuple[int, int]) -> dict:
    """Return Ollama's answer body for ``/api/chat`` or ``/api/generate``."""
    body = {"model": model, "done": True, "prompt_eval_count": usage[0], "eval_count": usage[1]}
    if path.endswith("/api/generate"):
        return {**body, "response": text}
    return {**body, "message": {"role": "assistant", "content": text}}


class StandIn:
    """The server; ``calls`` counts chat completions, ``mode`` may be changed while it runs."""

    def __init__(self, mode: str = "ok", answer: Callable[[list], str] | str = "[]",
                 models: tuple[str, ...] = (MODEL,), models_ok: bool = False,
                 usage: tuple[int, int] = (10, 5), drip_s: float = 0.5) -> None:
        self.mode, self.answer, self.models, self.models_ok = mode, answer, models, models_ok
        self.drip_s = drip_s
        self.usage = usage
        self.calls = 0
        self.requests: list[tuple[str, dict]] = []
        self._stop = threading.Event()
        outer = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def log_message(self, *args):  # quiet
                pass

            def _send(self, code: int, body: bytes, ctype: str = "application/json") -> None:
                self.send_response(code)
                self.send_header("Content-Type", ctype)
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

            def do_GET(self):
                if outer.mode in ("500", "404", "401", "hang") and not outer.models_ok:
                    return outer._fail(self)
                if self.path.rstrip("/").endswith("/models"):
                    data = [{"id": m, "object": "model", "owned_by": "standin"} for m in outer.models]
                    return self._send(200, json.dumps({"object": "list", "data": data}).encode())
                self._send(404, b'{"error": {"message": "not found"}}')

            def do_POST(self):
                length = int(self.headers.get("Content-Length") or 0)
                body = json.loads(self.rfile.read(length) or b"{}")
                outer.requests.append((self.path, body))
                if self.path.endswith("/api/show"):  # Ollama's model info, asked before a call
                    return self._send(200, json.dumps({"model_info": {}, "details": {}, "template": ""}).encode())
                outer.calls += 1
                mode = outer.mode
                if mode in ("500", "404", "401", "hang"):
                    return outer._fail(self)
                if mode == "garbage":
                    return self._send(200, b"<html>this is not json</html>", "text/html")
                if mode == "truncated":
                    full = json.dumps(_completion("[]")).encode()
                    return self._send(200, full[: len(full) // 2])
                messages = body.get("messages") or [{"role": "user", "content": body.get("prompt", "")}]
                text = outer.answer(messages) if callable(outer.answer) else outer.answer
                if mode == "big":
                    text = "x" * 1_000_000
                elif mode == "surrogate":
                    text = "Kitchen \ud800"
                elif mode == "empty":
                    text = ""
                if self.path.endswith(("/api/chat", "/api/generate")):
                    return self._send(200, json.dumps(_ollama(self.path, body.get("model"), text, outer.usage)).encode())
                raw = json.dumps(_completion(text, usage=outer.usage), ensure_ascii=True).encode()
                if mode in ("drip", "drip_head"):
                    return outer._drip(self, raw)
                self._send(200, raw)

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.server.daemon_threads = True
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    def _fail(self, h: BaseHTTPRequestHandler) -> None:
        if self.mode == "hang":
            self._stop.wait(120)
            return
        code = {"500": 500, "401": 401}.get(self.mode, 404)
        msg = b'{"error": {"message": "stand-in failure", "type": "server_error"}}'
        h.send_response(code)
        h.send_header("Content-Type", "application/json")
        h.send_header("Content-Length", str(len(msg)))
        h.end_headers()
        h.wfile.write(msg)

    def _drip(self, h: BaseHTTPRequestHandler, body: bytes) -> None:
        """Send a 200 answer with ``body`` one byte every ``drip_s`` s (the head too in ``drip_head``)
        until it is sent, the client hangs up or the server stops."""
        head = (f"HTTP/1.1 200 OK\r\nContent-Type: application/json\r\nContent-Length: {len(body)}\r\n"
                "\r\n").encode()
        if self.mode == "drip":
            h.wfile.write(head)
            data = body
        else:
            data = head + body
        try:
            for i in range(len(data)):
                h.wfile.write(data[i:i + 1])
                h.wfile.flush()
                if self._stop.wait(self.drip_s):
                    return
        except OSError:  # the client gave up and closed the connection
            return

    @property
    def root(self) -> str:
        """Return the server's address (``http://127.0.0.1:PORT``: Ollama's api_base)."""
        return f"http://127.0.0.1:{self.server.server_address[1]}"

    @property
    def base(self) -> str:
        """Return the OpenAI-compatible api_base of the server (``http://127.0.0.1:PORT/v1``)."""
        return f"{self.root}/v1"

    def __enter__(self) -> "StandIn":
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self.server.shutdown()
        self.server.server_close()
