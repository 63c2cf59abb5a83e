"""The one client every model call goes through: cache, retries, timeouts, usage, redaction.

* Temperature 0 by default; each attempt is bounded by ``timeout_s``.
* Retries (at most ``max_retries``, spaced ``backoff_s * 2**i`` s) only for rate limits (429),
  server errors (5xx), connection failures and timeouts; a 400/401/404 fails at once. The model
  is never swapped for another.
* A rejected key (401/403) or a missing one is a :class:`~epog_cli.errors.UserError`; other
  provider failures raise :class:`LLMCallError` with a message scrubbed of secrets. The planner
  adapters let it through, so the episode ends with ``llm_error`` (not a result) instead of
  carrying on with a default guess.
* Both bounds are wall clock, whatever the server does (a server that drips one byte every
  0.5 s defeats an HTTP client's idle-read timeout, which is all ``timeout=`` means to litellm's
  httpx transports): an attempt runs in a daemon thread that is abandoned, its answer dropped,
  once ``timeout_s`` has passed (:func:`call_within`; its connection closes when the server
  stops or goes idle for ``timeout_s``); a backend that runs in this process (``in_process``:
  ``llm=local``, whose generation stops itself at the deadline) is called directly.
* The client's clock starts when it is made: once ``episode_timeout_s`` has passed, no attempt
  starts and :class:`EpisodeTimeout` (reason ``timeout``) is raised; each attempt's own bound
  is cut to the time left, so the episode's bound stops a call in progress.
* Every answer is stored in the response cache (when configured), capped at
  ``MAX_ANSWER_CHARS + 1`` characters and marked with whether the caller's ``accept`` check
  passed (it parsed). A live backend is served only answers that parsed (the others are kept for
  diagnosis and asked again by the next episode); within one client (one episode) with a cache, a
  prompt asked again gets the same answer, served as cached; ``llm=replay`` is served every stored answer, so
  a replayed sweep reproduces its parse failures too. A cached answer keeps the tokens and cost of the call that
  produced it; :attr:`Usage.cached_calls` and :attr:`LLMClient.records` tell cached calls apart.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import asdict, dataclass, replace
from typing import Any, Callable, Sequence

from epog_cli.errors import UserError
from epog_cli.llm.backends import Backend, RawResponse, Request, make_backend
from epog_cli.llm.cache import CachedAnswer, CacheKeyFields, ResponseCache, cache_key, clean_text, messages_tuple
from epog_cli.llm.parsing import MAX_ANSWER_CHARS
from epog_cli.llm.redact import scrub
from epog_cli.llm.settings import LLMSettings
from epog_cli.planning.interfaces import Usage

log = logging.getLogger("epog.llm")
MAX_BACKOFF_S = 30.0
_RETRYABLE_STATUS = frozenset({408, 429})  # and every 5xx

Accept = Callable[["Completion"], bool]


@dataclass(frozen=True)
class Completion:
    """One answered call: the text, its usage, how long it took and whether the cache served it.

    ``truncated``: the model stopped at ``max_tokens``; ``attempts``: attempts made (0 if cached).
    """

    text: str
    tokens_in: int
    tokens_out: int
    cost_usd: float
    latency_s: float
    cached: bool
    truncated: bool = False
    attempts: int = 1


@dataclass(frozen=True)
class CallRecord:
    """One call as the episode record keeps it (no prompt, no key)."""

    purpose: str
    prompt_version: str
    cached: bool
    attempts: int
    tokens_in: int
    tokens_out: int
    cost_usd: float
    latency_s: float
    error: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """Return a JSON-ready dict of the record."""
        return asdict(self)


class LLMCallError(RuntimeError):
    """A call that got no answer after its allowed attempts (message scrubbed of secrets).

    ``reason`` is the record's failure reason for an episode it ends (``llm_error``)."""

    reason = "llm_error"

    def __init__(self, purpose: str, attempts: int, message: str, retryable: bool) -> None:
        self.purpose, self.attempts, self.retryable, self.message = purpose, attempts, retryable, message
        super().__init__(f"llm call for {purpose} failed after {attempts} attempt(s): {message}")

    def __reduce__(self):
        """Return how to rebuild the error in another process."""
        return (type(self), (self.purpose, self.attempts, self.message, self.retryable))


class EpisodeTimeout(LLMCallError):
    """The episode's wall-clock bound (``llm.episode_timeout_s``) ran out (reason ``timeout``)."""

    reason = "timeout"


class AttemptTimeout(TimeoutError):
    """An attempt got no whole answer within its wall-clock bound (retryable, like any timeout)."""


def call_within(call: Callable[[Request], RawResponse], request: Request, bound_s: float) -> RawResponse:
    """Return ``call(request)`` run in a daemon thread, or raise what it raised; AttemptTimeout
    once ``bound_s`` seconds have passed without its end (the thread is left to finish on its
    own, its answer dropped; being a daemon it never holds up the process's exit)."""
    box: list = []
    done = threading.Event()

    def attempt() -> None:
        try:
            box.append((True, call(request)))
        except BaseException as e:  # handed to the caller as it is
            box.append((False, e))
        finally:
            done.set()

    threading.Thread(target=attempt, name="epog-llm-attempt", daemon=True).start()
    if not done.wait(bound_s):
        raise AttemptTimeout(f"no whole answer within {bound_s:.3g} s (wall clock)")
    ok, value = box[0]
    if ok:
        return value
    raise value


def status_of(exc: BaseException) -> int | None:
    """Return the HTTP-like status code an exception carries, if any."""
    code = getattr(exc, "status_code", None)
    return code if isinstance(code, int) else None


def is_retryable(exc: BaseException) -> bool:
    """Return whether ``exc`` is worth retrying: rate limit, 5xx, connection failure, timeout."""
    if isinstance(exc, (TimeoutError, ConnectionError)):
        return True
    name = type(exc).__name__
    if name in {"RateLimitError", "InternalServerError", "ServiceUnavailableError", "BadGatewayError",
                "APIConnectionError", "Timeout", "APITimeoutError"}:
        return True
    code = status_of(exc)
    return code in _RETRYABLE_STATUS or (code is not None and 500 <= code < 600)


def _short(message: str, limit: int = 1000) -> str:
    """Return a provider message without a trailing traceback or bug-report text, bounded."""
    for marker in ("\nTraceback (most recent call last)", "\n\nThis looks like a bug in LiteLLM"):
        message = message.split(marker, 1)[0]
    return message if len(message) <= limit else message[:limit] + "..."


def _is_auth_error(exc: BaseException) -> bool:
    return type(exc).__name__ in {"AuthenticationError", "PermissionDeniedError"} or status_of(exc) in (401, 403)


class LLMClient:
    """All calls to a model go through :meth:`complete`.

    ``backend`` defaults to the one ``settings.backend`` names; ``cache`` to a
    :class:`ResponseCache` at ``settings.cache_path`` (none when that is ``None``). ``sleep`` is
    the backoff wait (tests pass a recorder). The backend's environment is checked here, before
    any call, unless ``check`` is false.
    """

    def __init__(self, settings: LLMSettings, *, backend: Backend | None = None,
                 cache: ResponseCache | None = None, sleep: Callable[[float], None] = time.sleep,
                 check: bool = True) -> None:
        self.settings = settings
        self.backend = backend if backend is not None else make_backend(settings)
        if cache is None and settings.cache_path:
            cache = ResponseCache(settings.cache_path)
        self.cache = cache
        self.sleep = sleep
        bound = float(settings.episode_timeout_s)
        self.deadline = time.monotonic() + bound if bound > 0 else None
        self.usage = Usage()
        self._asked: dict[str, CachedAnswer] = {}  # this client's answers, parsed or not, by key
        self.records: list[CallRecord] = []
        self._secret_names = (settings.api_key_env,) if settings.api_key_env else ()
        if check:
            self.backend.check()

    def key_fields(self, messages: Sequence[dict[str, str]], schema: dict | None,
                   prompt_version: str) -> CacheKeyFields:
        """Return the cache-key fields of a call."""
        return CacheKeyFields(provider=self.backend.provider, model=self.backend.model,
                              api_base=self.settings.api_base or None, messages=messages_tuple(messages),
                              temperature=float(self.settings.temperature),
                              max_tokens=int(self.settings.max_tokens), schema=schema,
                              prompt_version=prompt_version)

    def complete(self, messages: Sequence[dict[str, str]], *, schema: dict | None = None, purpose: str,
                 prompt_version: str = "", accept: Accept | None = None) -> Completion:
        """Return the model's answer to ``messages`` (from the cache when recorded there).

        ``accept(completion)`` says whether the answer parsed; only accepted answers are served
        from the cache to a live backend (``None``: every answer counts as accepted).
        Raises UserError for configuration problems (replay miss, rejected key), EpisodeTimeout
        when the episode's bound ran out and LLMCallError when the provider fails after the
        allowed retries.
        """
        start = time.monotonic()
        key = cache_key(self.key_fields(messages, schema, prompt_version))
        cache_only = self.backend.cache_only
        hit = None
        if self.cache is not None:  # with a cache, a prompt asked again in this episode gets the same answer
            hit = self._asked.get(key) or self.cache.get(key, parsed_only=not cache_only)
        if hit is not None:
            done = Completion(hit.text, hit.tokens_in, hit.tokens_out, hit.cost_usd,
                              time.monotonic() - start, True, hit.finish_reason == "length", 0)
            return self._account(done, purpose, prompt_version)
        if cache_only:
            raise self._replay_miss(purpose, prompt_version, key)
        prepare = getattr(self.backend, "prepare", None)
        if prepare is not None:  # imports and the like, before the attempt's clock starts
            prepare()
        request = Request(messages=tuple(dict(m) for m in messages), temperature=float(self.settings.temperature),
                          max_tokens=int(self.settings.max_tokens), timeout_s=float(self.settings.timeout_s),
                          schema=schema)
        raw, attempts = self._call_with_retries(request, purpose, prompt_version, start)
        text = clean_text(scrub(raw.text, self._secret_names))
        done = Completion(text, raw.tokens_in, raw.tokens_out, raw.cost_usd, time.monotonic() - start, False,
                          raw.finish_reason == "length", attempts)
        parsed = True if accept is None else bool(accept(done))
        kept = CachedAnswer(text[:MAX_ANSWER_CHARS + 1], raw.tokens_in, raw.tokens_out, raw.cost_usd,
                            raw.finish_reason, parsed)
        self._asked[key] = kept
        if self.cache is not None:
            self.cache.put(key, kept, provider=self.backend.provider, model=self.backend.model, purpose=purpose,
                           prompt_version=prompt_version)
        return self._account(done, purpose, prompt_version)

    def _replay_miss(self, purpose: str, prompt_version: str, key: str) -> UserError:
        model = self.settings.model
        recorder = "llm=local" if self.backend.provider == "epog-local" else f"llm=litellm llm.model={model}"
        if self.settings.api_base:
            recorder += f" llm.api_base={self.settings.api_base}"
        return UserError(f"llm=replay llm.model={model}",
                         f"no recorded answer for the {purpose} prompt ({prompt_version}, key {key[:12]}) "
                         f"in {self.settings.cache_path}",
                         f"record it with {recorder} llm.cache={self.settings.cache_path} "
                         "(same temperature and max_tokens) first")

    def _time_left(self, purpose: str, attempts: int, start: float, prompt_version: str) -> float | None:
        """Return the seconds left of the episode's bound (``None``: unbounded); EpisodeTimeout
        when none are left."""
        if self.deadline is None:
            return None
        left = self.deadline - time.monotonic()
        if left <= 0:
            self._fail(purpose, prompt_version, attempts, start, "episode timeout")
            raise EpisodeTimeout(purpose, attempts, f"the episode's bound llm.episode_timeout_s="
                                 f"{self.settings.episode_timeout_s:g} ran out", False)
        return left

    def _call_with_retries(self, request: Request, purpose: str, prompt_version: str,
                           start: float) -> tuple[RawResponse, int]:
        attempts_allowed = 1 + max(0, int(self.settings.max_retries))
        for attempt in range(1, attempts_allowed + 1):
            left = self._time_left(purpose, attempt - 1, start, prompt_version)
            if left is not None and left < request.timeout_s:
                request = replace(request, timeout_s=max(0.05, left))
            try:
                if getattr(self.backend, "in_process", False):
                    return self.backend.call(request), attempt
                return call_within(self.backend.call, request, request.timeout_s), attempt
            except UserError:
                raise
            except Exception as exc:  # provider errors come in many classes; classified below
                message = _short(scrub(f"{type(exc).__name__}: {exc}", self._secret_names))
                auth, retry = _is_auth_error(exc), is_retryable(exc)
            # raised outside the except block, so the provider's exception (whose text may hold
            # a secret) is not even kept as __context__
            if auth:
                self._fail(purpose, prompt_version, attempt, start, "auth")
                raise UserError(f"llm.model={self.settings.model}",
                                f"the provider rejected the credentials ({message[:300]})",
                                "check the API key in the environment variable the provider reads"
                                + (f" ({self.settings.api_key_env})" if self.settings.api_key_env else ""))
            self._time_left(purpose, attempt, start, prompt_version)
            if not retry or attempt == attempts_allowed:
                self._fail(purpose, prompt_version, attempt, start, message[:300])
                raise LLMCallError(purpose, attempt, message, retry)
            wait = min(MAX_BACKOFF_S, float(self.settings.backoff_s) * 2 ** (attempt - 1))
            if self.deadline is not None:
                wait = min(wait, max(0.0, self.deadline - time.monotonic()))
            log.warning("llm %s attempt %d/%d failed (%s); retrying in %.1fs", purpose, attempt,
                        attempts_allowed, message[:200], wait)
            self.sleep(wait)
        raise AssertionError("unreachable")

    def _fail(self, purpose: str, prompt_version: str, attempts: int, start: float, error: str) -> None:
        self.records.append(CallRecord(purpose, prompt_version, False, attempts, 0, 0, 0.0,
                                       time.monotonic() - start, error))

    def _account(self, done: Completion, purpose: str, prompt_version: str) -> Completion:
        self.usage.calls += 1
        if done.cached:
            self.usage.cached_calls += 1
            self.usage.cached_cost_usd += done.cost_usd
        self.usage.tokens_in += done.tokens_in
        self.usage.tokens_out += done.tokens_out
        self.usage.cost_usd += done.cost_usd
        self.records.append(CallRecord(purpose, prompt_version, done.cached, done.attempts, done.tokens_in,
                                       done.tokens_out, done.cost_usd, done.latency_s))
        log.debug("llm %s (%s): %d tokens in, %d out, $%.6f, %.2fs%s", purpose, prompt_version, done.tokens_in,
                  done.tokens_out, done.cost_usd, done.latency_s, " (cached)" if done.cached else "")
        return done
