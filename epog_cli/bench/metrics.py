"""The ablation table's numbers (DESIGN.md §9, paper Table II), from plain episode rows.

Pure logic: standard library only. Per task and method:

* %SR = successful episodes / episodes · 100;
* the reference method (EPoG): absolute EN and TD averaged over its successful episodes;
* every other method: per scene (x − x_ref) / x_ref · 100 over the scenes (and seeds) where both it
  and the reference succeeded, averaged (a pair whose reference value is 0 has no relative value);
* Total: %SR over all episodes; EN and TD over all scenes (``total="scenes"``, DESIGN.md §9), or
  the mean of the task columns (``total="tasks"``, which is how the paper's Total column works out).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from statistics import fmean
from typing import Iterable, Mapping, Sequence

from epog_cli.vocabulary import PAPER_METHODS, TASKS

REFERENCE = "epog"
TOTAL = "total"
TASK_ORDER = TASKS
TASK_TITLES = {"breakfast": "Breakfast Prep.", "bedroom_work": "Bedroom Work",
               "movie_snack": "Movie and Snack Prep.", "tea_relax": "Tea Making & Relax.",
               "bath": "Bath Prep.", TOTAL: "Total"}
METHOD_ORDER = PAPER_METHODS
METHOD_TITLES = {"llm": "LLM", "explore_llm": "Exp. + LLM", "explore_pog": "Exp. + PoG",
                 "epog": "EPoG (ours)", "epog_prior": "EPoG, ProcTHOR prior", "epog_uninformed": "EPoG, uninformed",
                 "epog_rules": "EPoG, rule repairs", "oracle": "Oracle"}


@dataclass(frozen=True)
class Episode:
    """The fields of a record the table needs."""

    scene: str
    task: str
    method: str
    seed: int
    success: bool
    explored_nodes: int
    travel_distance_m: float

    @property
    def key(self) -> tuple[str, str, int]:
        """Return the pairing key (task, scene, seed) shared by the methods' episodes of one cell."""
        return (self.task, self.scene, self.seed)


@dataclass(frozen=True)
class Stat:
    """One table cell group (method × task column): %SR, EN, TD (absolute when ``relative`` is
    False, else % relative to the reference), with the counts behind them. ``None``: no data."""

    sr: float | None
    en: float | None
    td: float | None
    relative: bool
    episodes: int
    successes: int
    pairs: int


@dataclass(frozen=True)
class Table:
    """The ablation table: ``stats[(method, column)]`` for every method row and task column
    (the last column is ``"total"``)."""

    reference: str
    methods: tuple[str, ...]
    columns: tuple[str, ...]
    stats: Mapping[tuple[str, str], Stat]
    total_mode: str = "scenes"


def method_rank(method: str) -> tuple[int, str]:
    """Return the sort key of a method row: the paper's order first, then others by name."""
    return (METHOD_ORDER.index(method), "") if method in METHOD_ORDER else (len(METHOD_ORDER), method)


def task_rank(task: str) -> tuple[int, str]:
    """Return the sort key of a task column: the paper's order first, then others by name."""
    return (TASK_ORDER.index(task), "") if task in TASK_ORDER else (len(TASK_ORDER), task)


def duplicates(episodes: Iterable[Episode]) -> list[tuple[str, str, str, int]]:
    """Return the (method, task, scene, seed) keys that occur more than once, sorted."""
    seen: set[tuple[str, str, str, int]] = set()
    dup: set[tuple[str, str, str, int]] = set()
    for e in episodes:
        k = (e.method, e.task, e.scene, e.seed)
        (dup if k in seen else seen).add(k)
    return sorted(dup)


def _mean(xs: Sequence[float]) -> float | None:
    return fmean(xs) if xs else None


def _relative(x: float, ref: float) -> float | None:
    return (x - ref) / ref * 100.0 if ref != 0 else None


def _sr(eps: Sequence[Episode]) -> float | None:
    return 100.0 * sum(e.success for e in eps) / len(eps) if eps else None


def reference_stat(eps: Sequence[Episode]) -> Stat:
    """Return the reference method's stat: %SR and absolute EN/TD over its successful episodes."""
    ok = [e for e in eps if e.success]
    return Stat(_sr(eps), _mean([e.explored_nodes for e in ok]), _mean([e.travel_distance_m for e in ok]),
                False, len(eps), len(ok), len(ok))


def relative_values(eps: Sequence[Episode], ref: Mapping[tuple[str, str, int], Episode]) -> tuple[list[float], list[float]]:
    """Return the per-scene relative EN and TD (%) of ``eps`` against successful reference episodes
    ``ref`` (by pairing key), over the scenes where both succeeded."""
    en: list[float] = []
    td: list[float] = []
    for e in eps:
        r = ref.get(e.key)
        if not e.success or r is None:
            continue
        for out, x, y in ((en, e.explored_nodes, r.explored_nodes), (td, e.travel_distance_m, r.travel_distance_m)):
            v = _relative(float(x), float(y))
            if v is not None:
                out.append(v)
    return en, td


def relative_stat(eps: Sequence[Episode], ref: Mapping[tuple[str, str, int], Episode]) -> Stat:
    """Return a non-reference method's stat: %SR and mean relative EN/TD against ``ref``."""
    en, td = relative_values(eps, ref)
    pairs = sum(1 for e in eps if e.success and e.key in ref)
    return Stat(_sr(eps), _mean(en), _mean(td), True, len(eps), sum(e.success for e in eps), pairs)


def _stat(eps: Sequence[Episode], method: str, reference: str, ref_ok: Mapping) -> Stat:
    return reference_stat(eps) if method == reference else relative_stat(eps, ref_ok)


def _task_mean_total(per_task: Sequence[Stat], all_eps: Sequence[Episode], relative: bool) -> Stat:
    sr = _sr(all_eps)
    en = _mean([s.en for s in per_task if s.en is not None])
    td = _mean([s.td for s in per_task if s.td is not None])
    return Stat(sr, en, td, relative, len(all_eps), sum(e.success for e in all_eps), sum(s.pairs for s in per_task))


def compute_table(episodes: Iterable[Episode], reference: str = REFERENCE, total: str = "scenes") -> Table:
    """Return the ablation :class:`Table` of ``episodes`` (see the module docstring).

    Rows: the methods present (paper order first); columns: the tasks present (paper order first)
    and ``"total"``. ValueError on duplicate episodes or an unknown ``total`` mode.
    """
    if total not in ("scenes", "tasks"):
        raise ValueError(f"total must be 'scenes' or 'tasks', got {total!r}")
    eps = sorted(episodes, key=lambda e: (method_rank(e.method), task_rank(e.task), e.scene, e.seed))
    dup = duplicates(eps)
    if dup:
        raise ValueError(f"{len(dup)} episodes occur more than once, e.g. {dup[0]}")
    methods = tuple(sorted({e.method for e in eps}, key=method_rank))
    tasks = tuple(sorted({e.task for e in eps}, key=task_rank))
    ref_ok = {e.key: e for e in eps if e.method == reference and e.success}
    stats: dict[tuple[str, str], Stat] = {}
    for m in methods:
        mine = [e for e in eps if e.method == m]
        per_task = []
        for t in tasks:
            s = _stat([e for e in mine if e.task == t], m, reference, ref_ok)
            stats[(m, t)] = s
            per_task.append(s)
        if total == "scenes":
            stats[(m, TOTAL)] = _stat(mine, m, reference, ref_ok)
        else:
            stats[(m, TOTAL)] = _task_mean_total(per_task, mine, m != reference)
    return Table(reference, methods, tasks + (TOTAL,), stats, total)


# ------------------------------------------------------------------------ intervals and tests
@dataclass(frozen=True, kw_only=True)
class Spread:
    """A table cell group's bootstrap intervals over scenes (``(lo, hi)`` or ``None``) at ``level``
    from ``resamples`` resamples and, for a non-reference method, the paired sign-flip p-values of
    its difference to the reference over the same scenes (%SR: per-scene success rate difference;
    EN/TD: per-scene relative value ≠ 0)."""

    sr: tuple[float, float] | None
    en: tuple[float, float] | None
    td: tuple[float, float] | None
    level: float
    resamples: int
    p_sr: float | None = None
    p_en: float | None = None
    p_td: float | None = None


def _clusters(values: Iterable[tuple[tuple[str, str], float]]) -> list[list[list[float]]]:
    """Return values keyed by (task, scene) as strata (one per task, sorted) of clusters (scenes)."""
    by: dict[str, dict[str, list[float]]] = {}
    for (task, scene), v in values:
        by.setdefault(task, {}).setdefault(scene, []).append(v)
    return [[by[t][s] for s in sorted(by[t])] for t in sorted(by)]


def _scene_means(strata: Sequence[Sequence[Sequence[float]]]) -> list[float]:
    return [fmean(c) for st in strata for c in st if c]


def _paired_sr_diffs(mine: Sequence[Episode], ref_all: Mapping[tuple[str, str, int], Episode]) -> list[float]:
    """Return per scene (task, scene) the success-rate difference mine − reference over the seeds
    both ran."""
    by: dict[tuple[str, str], list[float]] = {}
    for e in mine:
        r = ref_all.get(e.key)
        if r is not None:
            by.setdefault((e.task, e.scene), []).append(float(e.success) - float(r.success))
    return [fmean(v) for _, v in sorted(by.items())]


def cell_spread(eps: Sequence[Episode], method: str, reference: str, ref_all: Mapping, ref_ok: Mapping,
                by_task_mean: bool = False, level: float = 0.95, resamples: int = 2000, seed: int = 0) -> Spread:
    """Return the :class:`Spread` of one method's episodes ``eps`` in one column. ``ref_all`` /
    ``ref_ok`` map pairing keys to the reference's episodes (all / successful); ``by_task_mean``
    makes EN/TD the mean of task means (the ``total="tasks"`` Total)."""
    from epog_cli.bench.intervals import bootstrap_interval, mean_of_strata, pooled_mean, sign_flip_test

    def ci(strata, stat=pooled_mean):
        return bootstrap_interval(strata, level, resamples, seed, stat)

    sr = _clusters(((e.task, e.scene), 100.0 * e.success) for e in eps)
    if method == reference:
        ok = [e for e in eps if e.success]
        en = _clusters(((e.task, e.scene), float(e.explored_nodes)) for e in ok)
        td = _clusters(((e.task, e.scene), float(e.travel_distance_m)) for e in ok)
    else:
        pairs = [(e, ref_ok[e.key]) for e in eps if e.success and e.key in ref_ok]
        en = _clusters(((e.task, e.scene), v) for e, r in pairs
                       if (v := _relative(float(e.explored_nodes), float(r.explored_nodes))) is not None)
        td = _clusters(((e.task, e.scene), v) for e, r in pairs
                       if (v := _relative(float(e.travel_distance_m), float(r.travel_distance_m))) is not None)
    stat = mean_of_strata if by_task_mean else pooled_mean
    out = Spread(sr=ci(sr), en=ci(en, stat), td=ci(td, stat), level=level, resamples=resamples)
    if method == reference:
        return out
    return replace(out, p_sr=sign_flip_test(_paired_sr_diffs(eps, ref_all), seed=seed),
                   p_en=sign_flip_test(_scene_means(en), seed=seed), p_td=sign_flip_test(_scene_means(td), seed=seed))


def compute_spreads(episodes: Iterable[Episode], table: Table, level: float = 0.95, resamples: int = 2000,
                    seed: int = 0) -> dict[tuple[str, str], Spread]:
    """Return the :class:`Spread` of every (method, column) of ``table`` computed from the same
    ``episodes`` (clusters = scenes, strata = tasks; see :mod:`epog_cli.bench.intervals`)."""
    eps = list(episodes)
    ref_all = {e.key: e for e in eps if e.method == table.reference}
    ref_ok = {k: e for k, e in ref_all.items() if e.success}
    out: dict[tuple[str, str], Spread] = {}
    for m in table.methods:
        mine = [e for e in eps if e.method == m]
        for c in table.columns:
            col = mine if c == TOTAL else [e for e in mine if e.task == c]
            out[(m, c)] = cell_spread(col, m, table.reference, ref_all, ref_ok,
                                      by_task_mean=(c == TOTAL and table.total_mode == "tasks"),
                                      level=level, resamples=resamples, seed=seed)
    return out
