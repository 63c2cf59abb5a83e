"""Test doubles for the LLM layer: a scripted backend standing in for a provider."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from epog_cli.llm.backends import RawResponse, Request


@dataclass
class ScriptedBackend:
    """Answers each attempt with the next scripted item: a string (the answer), a RawResponse,
    or an exception instance (raised). The last item repeats. Records every request."""

    script: list[Any]
    provider: str = "openai"
    model: str = "gpt-4o-mini"
    name: str = "scripted"
    generative: bool = True
    cache_only: bool = False
    requests: list[Request] = field(default_factory=list)

    def check(self) -> None:
        """Return None: nothing to check."""

    def call(self, request: Request) -> RawResponse:
        """Return (or raise) the next scripted item."""
        self.requests.append(request)
        item = self.script[min(len(self.requests) - 1, len(self.script) - 1)]
        if isinstance(item, BaseException):
            raise item
        if isinstance(item, RawResponse):
            return item
        return RawResponse(text=str(item), tokens_in=11, tokens_out=7, cost_usd=0.0001, finish_reason="stop")
