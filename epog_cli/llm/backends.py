"""LLM backends: what one attempt of a call does, per ``llm=<name>``.

``offline`` (no generative model), ``local`` (SmolLM2 in-process, see :mod:`epog_cli.llm.local`),
``litellm`` (any provider string) and ``replay`` (answers only from the response cache, see
:mod:`epog_cli.llm.replay`). A
backend knows its cache identity (provider, model), checks its environment before the first call
(missing key, model not installed) and performs one attempt; retries, caching and usage belong
to :class:`epog_cli.llm.client.LLMClient`.
"""

from __future__ import annotations

import ipaddress
import logging
import os
from dataclasses import dataclass, field, replace
from typing import Any, Protocol
from urllib.parse import urlsplit

from epog_cli.errors import UserError
from epog_cli.llm.settings import LLMSettings
from epog_cli.registry import Registry

log = logging.getLogger("epog.llm")

# Environment variables litellm lists as "missing" that are not secrets (a default or api_base
# covers them), so their absence is not an error here.
_NOT_SECRET_SUFFIXES = ("_API_BASE", "_BASE_URL", "_ENDPOINT", "_REGION", "_REGION_NAME", "_API_VERSION",
                        "_PROJECT", "_LOCATION")


@dataclass(frozen=True)
class Request:
    """One attempt's request (never carries the API key)."""

    messages: tuple[dict[str, str], ...]
    temperature: float
    max_tokens: int
    timeout_s: float
    schema: dict | None = None


@dataclass(frozen=True)
class RawResponse:
    """What one attempt returned: text, token counts, cost (0 when unknown), finish reason."""

    text: str
    tokens_in: int = 0
    tokens_out: int = 0
    cost_usd: float = 0.0
    finish_reason: str | None = None


class Backend(Protocol):
    """One ``llm=<name>`` backend."""

    name: str
    generative: bool
    cache_only: bool
    provider: str
    model: str

    def check(self) -> None:
        """Raise UserError if the backend cannot work here (missing key, model not installed)."""
        ...

    def call(self, request: Request) -> RawResponse:
        """Return the answer of one attempt (exceptions propagate, unretried)."""
        ...


def import_litellm() -> Any:
    """Return the litellm module, imported without network access and quietly."""
    os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
    import litellm  # noqa: PLC0415 - heavy (2 s), imported only when a model is called

    litellm.suppress_debug_info = True
    return litellm


def needs_generative_model(what: str = "method llm") -> UserError:
    """Return the error for asking the offline backend to generate text."""
    return UserError("llm=offline", f"{what} needs a generative model",
                     "use llm=local or llm=litellm llm.model=<provider/model>")


class OfflineBackend:
    """No generative model: the offline predictor and rule repairs serve EPoG (see predictor.py)."""

    name, generative, cache_only = "offline", False, False

    def __init__(self, settings: LLMSettings) -> None:
        self.settings = settings
        self.provider, self.model = "offline", "procthor-priors"

    def check(self) -> None:
        """Return None: the offline backend needs nothing."""

    def call(self, request: Request) -> RawResponse:
        """Raise UserError: there is no model to ask."""
        raise needs_generative_model()


class UninformedBackend(OfflineBackend):
    """No generative model: nearest-first locations (the lower bound), repairs as offline."""

    name = "uninformed"

    def __init__(self, settings: LLMSettings) -> None:
        super().__init__(settings)
        self.provider, self.model = "uninformed", "nearest-first"


def model_identity(model: str) -> tuple[str, str]:
    """Return (provider, model name) of a litellm model string, as the cache keys them."""
    if not model:
        raise UserError("llm.model", "no model given",
                        "set llm.model=<provider/model>, e.g. llm.model=openai/gpt-4o-mini or ollama/llama3")
    if "/" in model:
        provider, name = model.split("/", 1)
        # ``local/...`` (the config's spelling) and ``epog-local/...`` both name the in-process model
        return ("epog-local" if provider == "local" else provider), name
    litellm = import_litellm()
    try:
        _, provider, _, _ = litellm.get_llm_provider(model=model)
    except Exception:  # litellm raises its BadRequestError for unknown bare names
        raise UserError(f"llm.model={model}", "litellm cannot tell which provider serves this model",
                        "write it as provider/model, e.g. openai/gpt-4o-mini") from None
    return str(provider), model


#: Providers that serve models you run yourself (a server on your machine or cluster): no key,
#: no price. ``openai/NAME`` with an ``api_base`` on this machine or a private network (llama.cpp's
#: server, LM Studio, a vLLM behind the OpenAI route) counts too: see :func:`is_self_hosted`.
SELF_HOSTED_PROVIDERS = frozenset({"ollama", "ollama_chat", "hosted_vllm", "llamafile", "lm_studio", "epog-local"})
#: The placeholder key sent to a self-hosted OpenAI-compatible server when none is set (the OpenAI
#: client refuses to send a request without one; such servers ignore it). Not a secret.
NO_KEY = "no-key"


def is_self_hosted(provider: str, api_base: str | None) -> bool:
    """Return whether the model is served by a server the user runs: a self-hosted provider, or
    an ``api_base`` whose host is this machine (``localhost``, loopback) or a private address."""
    if provider in SELF_HOSTED_PROVIDERS:
        return True
    if not api_base:
        return False
    host = urlsplit(api_base if "//" in api_base else f"//{api_base}").hostname or ""
    if host == "localhost" or host.endswith(".localhost"):
        return True
    try:
        ip = ipaddress.ip_address(host)
    except ValueError:
        return False
    return ip.is_loopback or ip.is_private


def _missing_secret_vars(settings: LLMSettings) -> list[str]:
    """Return the names of environment variables the provider needs for a key and lacks."""
    if settings.api_key_env:
        return [] if os.environ.get(settings.api_key_env) else [settings.api_key_env]
    litellm = import_litellm()
    try:
        res = litellm.validate_environment(model=settings.model, api_base=settings.api_base)
    except Exception:  # unknown provider: litellm will say so at call time
        return []
    return [k for k in res.get("missing_keys", []) if not k.endswith(_NOT_SECRET_SUFFIXES)]


def _response_format(schema: dict) -> dict:
    return {"type": "json_schema", "json_schema": {"name": "answer", "schema": schema, "strict": True}}


def raw_from_litellm(response: Any) -> RawResponse:
    """Return the text, usage and cost of a litellm ``ModelResponse``."""
    choice = response.choices[0]
    text = getattr(choice.message, "content", None) or ""
    usage = getattr(response, "usage", None)
    cost = (getattr(response, "_hidden_params", None) or {}).get("response_cost")
    return RawResponse(text=str(text), tokens_in=int(getattr(usage, "prompt_tokens", 0) or 0),
                       tokens_out=int(getattr(usage, "completion_tokens", 0) or 0),
                       cost_usd=float(cost) if isinstance(cost, (int, float)) else 0.0,
                       finish_reason=getattr(choice, "finish_reason", None))


@dataclass
class LiteLLMBackend:
    """Any litellm provider string; the key comes from the environment only.

    ``extra`` is forwarded to ``litellm.completion`` (tests pass litellm's ``mock_response``).
    """

    settings: LLMSettings
    extra: dict[str, Any] = field(default_factory=dict)
    name: str = "litellm"
    generative: bool = True
    cache_only: bool = False

    def __post_init__(self) -> None:
        self.provider, self.model_name = model_identity(self.settings.model)
        self.model = self.model_name
        self.self_hosted = is_self_hosted(self.provider, self.settings.api_base)
        self._schema_ok: bool | None = None

    def check(self) -> None:
        """Raise UserError naming the missing key variable (before any call); a self-hosted
        server needs no key unless ``api_key_env`` names one."""
        if self.self_hosted and not self.settings.api_key_env:
            return
        missing = _missing_secret_vars(self.settings)
        if missing:
            names = " and ".join(missing)
            raise UserError(f"llm.model={self.settings.model}", f"environment variable {names} is not set",
                            f"export {missing[0]}=<your key> in the shell that runs epog "
                            "(keys are read from the environment only, never from configs)")

    def prepare(self) -> None:
        """Import litellm now (2 s), before an attempt's wall-clock bound starts."""
        import_litellm()

    def _supports_schema(self) -> bool:
        if self._schema_ok is None:
            try:
                self._schema_ok = bool(import_litellm().supports_response_schema(
                    model=self.model_name, custom_llm_provider=self.provider))
            except Exception:
                self._schema_ok = False
        return self._schema_ok

    def completion_kwargs(self, request: Request) -> dict[str, Any]:
        """Return the keyword arguments of ``litellm.completion`` for ``request`` (without the key)."""
        kwargs: dict[str, Any] = dict(model=self.settings.model, messages=[dict(m) for m in request.messages],
                                      temperature=request.temperature, max_tokens=request.max_tokens,
                                      timeout=request.timeout_s, max_retries=0)
        if self.settings.api_base:
            kwargs["api_base"] = self.settings.api_base
        if request.schema is not None and self._supports_schema():
            kwargs["response_format"] = _response_format(request.schema)
        kwargs.update(self.extra)
        return kwargs

    def call(self, request: Request) -> RawResponse:
        """Return one attempt's answer from ``litellm.completion`` (cost 0 from a self-hosted
        server: nobody bills it, whatever price litellm knows for the model's name)."""
        kwargs = self.completion_kwargs(request)
        if self.settings.api_key_env:
            kwargs["api_key"] = os.environ.get(self.settings.api_key_env, "")
        elif self.self_hosted and self.provider == "openai" and not os.environ.get("OPENAI_API_KEY"):
            kwargs["api_key"] = NO_KEY
        raw = raw_from_litellm(import_litellm().completion(**kwargs))
        return replace(raw, cost_usd=0.0) if self.self_hosted else raw


BACKENDS: Registry = Registry("llm backend", "llm")
BACKENDS.register("offline", OfflineBackend)
BACKENDS.register("uninformed", UninformedBackend)
BACKENDS.register("litellm", LiteLLMBackend)
BACKENDS.register("replay", "epog_cli.llm.replay:ReplayBackend")
BACKENDS.register("local", "epog_cli.llm.local:LocalBackend")


def make_backend(settings: LLMSettings) -> Backend:
    """Return the backend ``settings.backend`` names (unknown name → UserError)."""
    return BACKENDS.get(settings.backend)(settings)
