"""``llm=replay``: answers only from the response cache, keyed as the run that recorded them; a
miss is an error (the client reports it), never a call to a model.

Its own module because it knows both kinds of model identity: a provider's model string
(:func:`epog_cli.llm.backends.model_identity`) and a local model file's content
(:func:`epog_cli.llm.local.resolve_model`) — ``backends`` stays below ``local``.
"""

from __future__ import annotations

import os

from epog_cli.errors import UserError
from epog_cli.llm.backends import RawResponse, Request, model_identity
from epog_cli.llm.local import PROVIDER, resolve_model
from epog_cli.llm.settings import LLMSettings


class ReplayBackend:
    """Answers only from the response cache (same keys as the run that recorded them)."""

    name, generative, cache_only = "replay", True, True

    def __init__(self, settings: LLMSettings) -> None:
        self.settings = settings
        if settings.model_path or settings.model.startswith(("local/", "epog-local/")):
            # a local model is known by its file's content: a moved copy replays, a changed one never
            self.provider, self.model = PROVIDER, resolve_model(settings.model_path).identity
        else:
            self.provider, self.model = model_identity(settings.model)

    def check(self) -> None:
        """Raise UserError unless a cache file to replay from exists."""
        path = self.settings.cache_path
        if not path or not os.path.isfile(path):
            raise UserError(f"llm.cache={path}", "llm=replay needs an existing response cache",
                            "record one first with llm=litellm (same llm.model and settings), "
                            "then point llm.cache at it")

    def call(self, request: Request) -> RawResponse:
        """Raise: a replay never calls a model (the client reports the miss)."""
        raise UserError("llm=replay", "no recorded answer", "record it with llm=litellm first")
