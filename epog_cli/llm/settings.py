"""LLM configuration as a plain dataclass (the runner maps Hydra's ``llm`` group onto it).

Secrets are never part of the settings: ``api_key_env`` only *names* the environment variable
that holds the key.
"""

from __future__ import annotations

from dataclasses import dataclass

BACKEND_NAMES: tuple[str, ...] = ("offline", "uninformed", "local", "litellm", "replay")

#: Backends with no generative model: locations from a fixed rule (``offline``: ProcTHOR's placement
#: statistics, the upper bound of a commonsense prior; ``uninformed``: nearest unexplored first, the
#: lower bound), repairs by the world-checked search. They cannot serve the LLM-only baselines.
NON_GENERATIVE: tuple[str, ...] = ("offline", "uninformed")


def is_generative(backend: str | None) -> bool:
    """Return whether ``backend`` (an ``llm=`` name; ``None`` = the default, offline) has a model."""
    return (backend or "offline") not in NON_GENERATIVE


#: The location predictor of each non-generative backend (``llm.predictor`` names); a backend
#: with a model predicts with ``llm``.
OWN_PREDICTOR = {"offline": "priors", "uninformed": "uninformed"}


def predictor_name(fixed: str | None, chosen: str | None, backend: str) -> str:
    """Return the location predictor an episode uses (as ``bench.episode.run_episode`` makes it):
    ``chosen`` (``llm.predictor``) first, else the own predictor of ``fixed`` (``method.predictor``,
    a bound row's backend: offline or uninformed), else the backend's own (:data:`OWN_PREDICTOR`;
    ``llm`` for a backend with a model)."""
    if chosen:
        return chosen
    return OWN_PREDICTOR.get(fixed or backend, "llm")


@dataclass(frozen=True)
class LLMSettings:
    """How to reach a model.

    ``backend``: ``offline`` | ``uninformed`` | ``local`` | ``litellm`` | ``replay``; ``model``: a litellm provider
    string (``openai/gpt-4o-mini``, ``ollama/llama3``, ``hosted_vllm/<name>`` with ``api_base``);
    ``timeout_s`` bounds each attempt; ``episode_timeout_s`` bounds the time a client (one
    episode's) may keep asking, counted from its creation (0: unbounded); ``max_retries`` counts retries after the first attempt
    (only for rate limits, 5xx and timeouts), spaced ``backoff_s * 2**i`` seconds;
    ``cache_path``: the SQLite response cache (``None``: no cache; ``replay`` needs one);
    ``api_key_env``: the name of the environment variable holding the key (``None``: the
    provider's usual variable, e.g. ``OPENAI_API_KEY``); ``model_path``, ``n_ctx``, ``n_threads``:
    ``llm=local``'s GGUF file (``None``: the shipped SmolLM2), context size and CPU threads.
    """

    backend: str = "offline"
    model: str = ""
    api_base: str | None = None
    temperature: float = 0.0
    max_tokens: int = 512
    timeout_s: float = 60.0
    episode_timeout_s: float = 0.0
    max_retries: int = 3
    cache_path: str | None = None
    api_key_env: str | None = None
    backoff_s: float = 1.0
    model_path: str | None = None
    n_ctx: int = 8192
    n_threads: int = 1


def settings_from(conf: object) -> LLMSettings:
    """Return LLMSettings from a mapping or an object with the same field names (``cache`` is
    accepted for ``cache_path``; unknown fields are ignored; ``None`` keeps a field's default)."""
    get = conf.get if isinstance(conf, dict) else (lambda k, d=None: getattr(conf, k, d))
    values = {}
    for name in LLMSettings.__dataclass_fields__:
        value = get(name, None)
        if value is None and name == "cache_path":
            value = get("cache", None)
        if value is not None:
            values[name] = value
    return LLMSettings(**values)
