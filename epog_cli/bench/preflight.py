"""Pre-flight checks (DESIGN.md §10): before a sweep or an episode writes anything, find the
set-up mistakes that would make every cell fail — an output folder that cannot be written, a
missing key, a model server that does not answer or does not serve the model, an unreadable
response cache, a Dask scheduler that does not answer — and raise one UserError naming the thing
and the fix. The checks write nothing (the write probe removes its file); the only network they
touch is the configured ``llm.api_base`` and ``dask_address``.

``urllib.request`` (which loads OpenSSL, ~8 MiB of a process) and ``sqlite3`` are imported by the
checks that use them: an offline sweep runs neither.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import tempfile
import urllib.parse
from pathlib import Path
from typing import Any, Mapping, Sequence

from epog_cli.errors import UserError

PROBE_TIMEOUT_S = 5.0
MIN_FREE_BYTES = 1 << 20
#: Answers to ``GET /models`` of a server that works but does not list its models.
NO_MODEL_LIST = frozenset({404, 405, 501})


def _existing_ancestor(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def check_writable(path: str | Path, what: str) -> None:
    """Raise UserError unless ``path`` (a folder, existing or not) could be created and written:
    nothing in the way is a file, a probe file can be written there (then removed) and the disk
    has room."""
    p = Path(path)
    fix = "choose a folder you can write, e.g. --out results/mine"
    if p.exists() and not p.is_dir():
        raise UserError(f"{what} {p}", "is a file, not a folder", fix)
    base = _existing_ancestor(p.absolute())
    if not base.is_dir():
        raise UserError(f"{what} {p}", f"cannot be created: {base} is a file", fix)
    try:
        fd, probe = tempfile.mkstemp(prefix=".epog-probe-", dir=base)
    except OSError as e:
        raise UserError(f"{what} {p}", f"cannot be written ({e.strerror or e})", fix) from None
    try:
        os.write(fd, b"\0" * 4096)
        os.fsync(fd)
    except OSError as e:
        raise UserError(f"{what} {p}", f"cannot be written ({e.strerror or e})", "free some disk space or " + fix) from None
    finally:
        os.close(fd)
        os.unlink(probe)
    free = shutil.disk_usage(base).free
    if free < MIN_FREE_BYTES:
        raise UserError(f"{what} {p}", f"the disk holding it has only {free} bytes free", "free some disk space")


def check_cache(cache_path: str | None, must_exist: bool) -> None:
    """Raise UserError when the response cache at ``cache_path`` cannot be read (or, for
    ``llm=replay``, is missing), or cannot be created where it is missing."""
    if not cache_path:
        return
    path = Path(cache_path)
    if not path.exists():
        if must_exist:
            return  # the backend's own check names this
        check_writable(path.parent, "llm.cache")
        return
    if not path.is_file():
        raise UserError(f"llm.cache={path}", "is not a file", "point llm.cache at a response-cache file")
    import sqlite3  # noqa: PLC0415 - only a sweep with a response cache checks one

    try:
        conn = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=10.0)
        try:
            tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
            if tables and "responses" not in tables:
                raise sqlite3.DatabaseError("it holds no responses table")
        finally:
            conn.close()
    except sqlite3.DatabaseError as e:
        raise UserError(f"llm.cache={path}", f"is not a readable response cache ({e})",
                        "point llm.cache at another file, or delete this one") from None


def _api_key(settings: Any) -> str | None:
    names = [settings.api_key_env] if settings.api_key_env else []
    provider = str(settings.model).split("/", 1)[0].upper().replace("-", "_")
    names += [f"{provider}_API_KEY", "OPENAI_API_KEY"]
    return next((os.environ[n] for n in names if n and os.environ.get(n)), None)


def served_models(api_base: str, key: str | None, timeout_s: float = PROBE_TIMEOUT_S) -> list[str]:
    """Return the model ids an OpenAI-compatible server at ``api_base`` lists (``GET /models``;
    none when it has no such endpoint); UserError when it does not answer, fails (5xx) or
    rejects the key."""
    import urllib.error  # noqa: PLC0415 - only a sweep with a model server probes one
    import urllib.request  # noqa: PLC0415

    url = api_base.rstrip("/") + "/models"
    what = f"llm.api_base={api_base}"
    if urllib.parse.urlparse(url).scheme not in ("http", "https"):
        raise UserError(what, "is not an http(s) URL", "e.g. llm.api_base=http://127.0.0.1:8000/v1")
    req = urllib.request.Request(url, headers={"Authorization": f"Bearer {key}"} if key else {})
    try:
        with urllib.request.urlopen(req, timeout=timeout_s) as resp:  # noqa: S310 - the user's own server
            body = resp.read(1 << 20)
    except urllib.error.HTTPError as e:
        if e.code in (401, 403):
            raise UserError(what, f"rejected the API key (HTTP {e.code})", "check the key in the environment") from None
        if e.code in NO_MODEL_LIST:
            return []  # it answers, but lists no models: the model cannot be checked here
        raise UserError(what, f"is failing (GET {url} answered HTTP {e.code})",
                        "fix or restart the model server, then run again") from None
    except (urllib.error.URLError, OSError) as e:
        reason = getattr(e, "reason", e)
        raise UserError(what, f"does not answer ({reason})", "start the model server, or fix llm.api_base") from None
    try:
        data = json.loads(body)
        return [str(m["id"]) for m in data.get("data", []) if isinstance(m, Mapping) and "id" in m]
    except (ValueError, TypeError, AttributeError):
        raise UserError(what, f"answered GET {url} with something that is not a model list",
                        "check that llm.api_base points at an OpenAI-compatible server") from None


def check_endpoint(settings: Any, backend: Any) -> None:
    """Raise UserError when ``llm.api_base`` does not answer or does not serve the model."""
    if not settings.api_base:
        return  # a hosted provider: the key was checked; its endpoint is not probed
    models = served_models(settings.api_base, _api_key(settings))
    name = getattr(backend, "model_name", None) or backend.model
    if models and name not in models and settings.model not in models:
        shown = ", ".join(models[:8]) + (" ..." if len(models) > 8 else "")
        raise UserError(f"llm.model={settings.model}", f"is not served at {settings.api_base} (it serves: {shown})",
                        f"use one of them, e.g. llm.model={settings.model.split('/', 1)[0]}/{models[0]}")


def check_no_empty_key(settings: Any, backend: Any) -> None:
    """Raise UserError when the variable that should hold the key is set but empty (litellm
    counts an empty variable as a key, and the first call would fail instead)."""
    if getattr(backend, "self_hosted", False) and not settings.api_key_env:
        return
    provider = str(getattr(backend, "provider", "")).upper().replace("-", "_")
    names = [settings.api_key_env] if settings.api_key_env else [f"{provider}_API_KEY"]
    for name in names:
        if name in os.environ and not os.environ[name].strip():
            raise UserError(f"llm.model={settings.model}", f"environment variable {name} is set but empty",
                            f"export {name}=<your key> in the shell that runs epog")


def check_llm(llm_conf: Mapping[str, Any] | None) -> None:
    """Raise UserError when the configured model cannot be used: unknown backend or model,
    missing key or model file, a server that does not answer or serve it, a bad cache."""
    from epog_cli.llm.backends import make_backend
    from epog_cli.llm.settings import settings_from

    settings = settings_from(dict(llm_conf or {}))
    backend = make_backend(settings)
    check_no_empty_key(settings, backend)
    backend.check()
    if not getattr(backend, "generative", False):
        return  # offline, uninformed: no model, no cache
    check_cache(settings.cache_path, must_exist=bool(getattr(backend, "cache_only", False)))
    if getattr(backend, "generative", False) and not getattr(backend, "cache_only", False):
        check_endpoint(settings, backend)


def check_dask(address: str | None) -> None:
    """Raise UserError when the Dask scheduler at ``address`` (``tcp://host:port``) does not answer."""
    if not address:
        return
    parsed = urllib.parse.urlparse(address if "://" in address else f"tcp://{address}")
    if not parsed.hostname or not parsed.port:
        raise UserError(f"dask_address={address}", "is not host:port", "e.g. dask_address=tcp://10.0.0.5:8786")
    try:
        socket.create_connection((parsed.hostname, parsed.port), timeout=PROBE_TIMEOUT_S).close()
    except OSError as e:
        raise UserError(f"dask_address={address}", f"does not answer ({e.strerror or e})",
                        "start the scheduler (`dask scheduler`), or leave dask_address unset for a local cluster") from None


def check_variants(cfg: Mapping[str, Any]) -> None:
    """Raise UserError when a protocol variant (docs/protocol-variants.md) names no variant:
    ``metrics.explored`` (observed | room) or ``method.tour`` (full | until_found)."""
    from epog_cli.vocabulary import EXPLORED_COUNTS, TOURS

    for group, key, options in (("metrics", "explored", EXPLORED_COUNTS), ("method", "tour", TOURS)):
        value = cfg[group][key]
        if value not in options:
            raise UserError(f"{group}.{key}={value}", "is not a variant",
                            f"use one of: {', '.join(options)} (docs/protocol-variants.md)")


def check_no_links(out_dir: str | Path, writes: Sequence[str | Path] = ()) -> None:
    """Raise UserError naming a symbolic link inside the results folder ``out_dir`` (an entry of
    it or of its sweep folders, or a part of one of the files in ``writes``): epog never writes
    through one (:func:`epog_cli.bench.sweep_dir.link_inside`)."""
    from epog_cli.bench.sweep_dir import link_inside

    link = link_inside(out_dir, writes)
    if link is not None:
        raise UserError(str(link), f"is a symbolic link inside --out {out_dir}; epog never writes, locks or "
                        "deletes through one", "remove the link, or choose another --out")


def _cache_file(cfg: Mapping[str, Any]) -> list[str]:
    cache = cfg["llm"]["cache"]
    return [str(cache)] if cache else []


def preflight_sweep(cfg: Mapping[str, Any], out_dir: str | Path) -> None:
    """Raise UserError for the first set-up mistake of a sweep (see the module docstring)."""
    check_writable(out_dir, "--out")
    check_variants(cfg)
    check_no_links(out_dir, _cache_file(cfg))
    check_llm(cfg.get("llm"))
    if str(cfg.get("launcher", "local")) == "dask":
        check_dask(cfg.get("dask_address"))


def preflight_run(cfg: Mapping[str, Any], out_dir: str | Path, writes: Sequence[str | Path] = ()) -> None:
    """Raise UserError for the first set-up mistake of ``epog run`` (output folder, links inside it
    on the way to the files it ``writes``, model)."""
    check_writable(out_dir, "--out")
    check_variants(cfg)
    check_no_links(out_dir, [*writes, *_cache_file(cfg)])
    check_llm(cfg.get("llm"))
