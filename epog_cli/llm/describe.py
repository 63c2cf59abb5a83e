"""Which model answers: one line that ``epog run`` and ``epog ablate`` print before any episode,
so a user sees what the numbers will be of (provider and model, the file's digest, or the
endpoint)."""

from __future__ import annotations

from epog_cli.llm.backends import BACKENDS, is_self_hosted, make_backend
from epog_cli.llm.settings import LLMSettings


def describe_model(settings: LLMSettings) -> str:
    """Return the line naming the model that will answer, after checking it can (UserError when
    the key, the model file or the cache is missing — the same check the first call makes)."""
    backend = make_backend(settings)
    backend.check()
    name = settings.backend
    if name == "local":
        from epog_cli.llm.local import describe  # noqa: PLC0415 - only for llm=local

        return describe(settings)
    if name == "replay":
        return (f"replay of {backend.provider}/{backend.model} from the response cache {settings.cache_path} "
                "(no model is called; a missing answer is an error)")
    plugin = BACKENDS.extension(name)
    if plugin is not None:
        return f"{name}: {backend.provider}/{backend.model} served by {plugin.label}"
    if not getattr(backend, "generative", False):
        return f"{name}: no generative model (location guesses without an LLM; see DESIGN.md §11)"
    where = f" at {settings.api_base}" if settings.api_base else ""
    if is_self_hosted(backend.provider, settings.api_base):
        return f"litellm {settings.model}{where} (self-hosted: no key needed, cost recorded as 0)"
    key = settings.api_key_env if settings.api_key_env else "the provider's usual environment variable"
    return f"litellm {settings.model}{where} (provider {backend.provider}; key from {key})"
