"""A sweep's configs, composed once per method and once per task instead of once per pair.

Hydra takes ~0.13 s a composition; :func:`compose_pairs` splices the per-method and per-task
compositions when that equals composing each pair (checked), optionally composing the tasks in a
forked process meanwhile.
"""

from __future__ import annotations

import copy
from typing import Any, Mapping, Sequence


def compose_pairs(pairs: Sequence[tuple[str, str]], overrides: Sequence[str],
                  parallel: bool = False) -> dict[tuple[str, str], dict]:
    """Return {(method, task): the composed ``ablate`` config with ``overrides``, ``method=M`` and
    ``task=T``} (plain, resolved), equal to composing each pair (Hydra takes ~0.13 s a composition).

    Composed are each method with the first task and each task with the first method; a pair is
    the first's config with the second's ``task`` group. That is the pair's own composition when a
    method changes nothing outside ``method``, a task nothing outside ``task``, and no value of the
    config interpolates either group (checked on the compositions; otherwise every pair is composed).
    ``parallel``: the tasks' compositions run in a forked process meanwhile (for a sweep that may
    use more than one core); if that process fails, they are composed here (same answers, same errors).
    """
    methods, tasks = list(dict.fromkeys(m for m, _ in pairs)), list(dict.fromkeys(t for _, t in pairs))
    m0, t0 = methods[0], tasks[0]
    helper = _start_task_compositions(overrides, m0, tasks[1:]) if parallel and tasks[1:] else None
    try:
        by_m = {m: _composed(overrides, m, t0) for m in methods}
    finally:
        from_helper = _task_compositions(helper)
    by_t = {t0: by_m[m0], **(from_helper or {t: _composed(overrides, m0, t) for t in tasks[1:]})}
    first = by_m[m0][0]
    spliceable = (all(_same_but(c, first, "method") for c, _ in by_m.values())
                  and all(_same_but(c, first, "task") for c, _ in by_t.values())
                  and all(ok for _, ok in [*by_m.values(), *by_t.values()]))
    out: dict[tuple[str, str], dict] = {}
    for m, t in pairs:
        if spliceable:
            out[(m, t)] = {**by_m[m][0], "task": copy.deepcopy(by_t[t][0]["task"])}
        else:
            out[(m, t)] = _composed(overrides, m, t)[0]
    return out


def _composed(overrides: Sequence[str], method: str, task: str) -> tuple[dict, bool]:
    """Return (the resolved plain ``ablate`` config with ``overrides``, ``method=`` and ``task=``,
    whether its unresolved form has no interpolation that names a group)."""
    from omegaconf import OmegaConf

    from epog_cli.config import ABLATE_CONFIG, load_config

    cfg = load_config(ABLATE_CONFIG, [*overrides, f"method={method}", f"task={task}"])
    return (OmegaConf.to_container(cfg, resolve=True),  # type: ignore[return-value]
            _no_group_interpolation(OmegaConf.to_container(cfg, resolve=False)))


def _start_task_compositions(overrides: Sequence[str], method: str, tasks: Sequence[str]):
    """Start a forked process that composes ``method`` with each of ``tasks``; return (process,
    pipe end) or ``None`` where processes cannot be forked."""
    import multiprocessing

    if "fork" not in multiprocessing.get_all_start_methods():
        return None
    ctx = multiprocessing.get_context("fork")
    receive, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_compose_tasks_into, args=(send, list(overrides), method, list(tasks)), daemon=True)
    proc.start()
    send.close()
    return proc, receive


def _compose_tasks_into(send, overrides: list[str], method: str, tasks: list[str]) -> None:
    """In the forked process: send {task: :func:`_composed`} (or ``None`` on any error)."""
    try:
        got: dict | None = {t: _composed(overrides, method, t) for t in tasks}
    except BaseException:  # the parent composes them itself and reports the error
        got = None
    send.send(got)
    send.close()


def _task_compositions(helper) -> dict | None:
    """Return what the forked process of :func:`_start_task_compositions` composed (``None``
    when there is none, or it failed)."""
    if helper is None:
        return None
    proc, receive = helper
    try:
        got = receive.recv()
    except (EOFError, OSError):
        got = None
    finally:
        receive.close()
        proc.join(5.0)
        if proc.is_alive():
            proc.kill()
            proc.join()
    return got


def _same_but(a: Mapping[str, Any], b: Mapping[str, Any], key: str) -> bool:
    """Return whether two configs are equal in every top-level key except ``key``."""
    return {k: v for k, v in a.items() if k != key} == {k: v for k, v in b.items() if k != key}


def _no_group_interpolation(raw: Any, inside: str | None = None) -> bool:
    """Return whether the unresolved config ``raw`` has no interpolation inside its ``method`` or
    ``task`` group and none elsewhere that names them (or is relative)."""
    if isinstance(raw, Mapping):
        return all(_no_group_interpolation(v, inside or (k if k in ("method", "task") else None))
                   for k, v in raw.items())
    if isinstance(raw, list):
        return all(_no_group_interpolation(v, inside) for v in raw)
    if isinstance(raw, str) and "${" in raw:
        return inside is None and "${." not in raw and not any(g in raw for g in ("method", "task"))
    return True
