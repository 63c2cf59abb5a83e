"""The ``llm`` config group's schema: one dataclass, registered with Hydra by :mod:`epog_cli.config`
(``llm.<field>=...`` sets any of its fields). Plain data: no Hydra here; the runner maps it onto
:class:`~epog_cli.llm.settings.LLMSettings`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional


@dataclass
class LLMConf:
    """Which model answers the three decision points (DESIGN.md §11). Keys come from the
    environment only: ``api_key_env`` names the variable, never the key."""

    backend: str = "offline"           # offline | uninformed | local | litellm | replay
    model: Optional[str] = None        # litellm provider string, e.g. openai/gpt-4o-mini
    api_base: Optional[str] = None
    api_key_env: Optional[str] = None
    temperature: float = 0.0
    max_tokens: int = 512
    timeout_s: float = 60.0            # each attempt of a call
    episode_timeout_s: float = 1800.0  # all calls of one episode (0: unbounded); past it: `timeout`
    max_retries: int = 3               # after the first attempt; 429/5xx/timeouts only
    breaker_after: int = 3             # a sweep stops after this many cells in a row got no answer (0: never)
    cache: Optional[str] = "${out}/llm-cache.sqlite"  # beside the records, wherever --out puts them
    model_path: Optional[str] = None   # llm=local: any instruct GGUF file (None: the shipped SmolLM2)
    n_ctx: int = 8192                  # llm=local: context size in tokens
    # llm=local: CPU threads. One by default: llama.cpp's spinning worker threads slow down by an
    # order of magnitude when the cores are shared (measured: 0.9 s vs 13 s per SmolLM2 answer).
    n_threads: int = 1
    predictor: Optional[str] = None    # belief predictor: priors | llm | a plug-in (None: the backend's own)
    plugin: Optional[dict[str, str]] = None  # filled in: a plug-in backend's identity
    predictor_plugin: Optional[dict[str, str]] = None  # filled in: a plug-in predictor's identity
