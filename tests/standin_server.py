"""A stand-in model server on 127.0.0.1 for the recipe tests: the HTTP routes of an
OpenAI-compatible server (vLLM, llama.cpp's ``llama-server``: ``/v1/chat/completions``) and of
Ollama (``/api/chat``, ``/api/generate``, ``/api/show``), answering EPoG's location questions
with the first option not yet searched. It runs in a thread of the test process, binds only
to the loopback address, and records every request it served."""

from __future__ import annotations

import json
import re
import threading
from contextlib import contextmanager
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Iterator

_OPTION = re.compile(r"^- (\S+): \S+$", re.M)
_EXCLUDED = re.compile(r"do not choose these\): (.+)$", re.M)


def answer(prompt: str) -> str:
    """Return the answer to one of EPoG's prompts: the first listed option not excluded."""
    excluded = set(x.strip() for m in _EXCLUDED.findall(prompt) for x in m.split(","))
    options = [o for o in _OPTION.findall(prompt) if o not in excluded]
    key = "room" if "Which room" in prompt else "receptacle" if "which receptacle" in prompt else None
    if key and options:
        return json.dumps({key: options[0]})
    return json.dumps({"analysis": "no idea", "actions": []})


class _Handler(BaseHTTPRequestHandler):
    server: "StandIn"

    def log_message(self, *args) -> None:  # quiet
        pass

    def do_POST(self) -> None:  # noqa: N802 - the http.server API
        body = json.loads(self.rfile.read(int(self.headers.get("content-length", 0))) or b"{}")
        self.server.requests.append((self.path, body))
        if self.path.endswith("/api/show"):
            self._send({"model_info": {}, "details": {}, "template": ""})
            return
        messages = body.get("messages") or [{"role": "user", "content": body.get("prompt", "")}]
        text = answer(str(messages[-1].get("content", "")))
        if self.path.endswith("/api/generate"):
            self._send({"model": body.get("model"), "response": text, "done": True, "prompt_eval_count": 120,
                        "eval_count": 9})
        elif self.path.endswith("/api/chat"):
            self._send({"model": body.get("model"), "message": {"role": "assistant", "content": text}, "done": True,
                        "prompt_eval_count": 120, "eval_count": 9})
        elif self.path.endswith("/chat/completions"):
            self._send({"id": "cmpl-1", "object": "chat.completion", "created": 0, "model": body.get("model"),
                        "choices": [{"index": 0, "message": {"role": "assistant", "content": text},
                                     "finish_reason": "stop"}],
                        "usage": {"prompt_tokens": 120, "completion_tokens": 9, "total_tokens": 129}})
        else:
            self.send_error(404)

    def _send(self, obj: dict) -> None:
        raw = json.dumps(obj).encode()
        self.send_response(200)
        self.send_header("content-type", "application/json")
        self.send_header("content-length", str(len(raw)))
        self.end_headers()
        self.wfile.write(raw)


class StandIn(ThreadingHTTPServer):
    """The server; ``requests`` lists (path, JSON body) of every POST it served."""

    daemon_threads = True

    def __init__(self) -> None:
        super().__init__(("127.0.0.1", 0), _Handler)
        self.requests: list[tuple[str, dict]] = []

    @property
    def base(self) -> str:
        """Return ``http://127.0.0.1:PORT``."""
        return f"http://127.0.0.1:{self.server_address[1]}"


@contextmanager
def standin_server() -> Iterator[StandIn]:
    """Yield a running stand-in server; shut it down afterwards."""
    srv = StandIn()
    thread = threading.Thread(target=srv.serve_forever, daemon=True)
    thread.start()
    try:
        yield srv
    finally:
        srv.shutdown()
        srv.server_close()
