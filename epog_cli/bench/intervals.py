"""Spread and significance for the ablation table (DESIGN.md §9): a 95% bootstrap interval over
scenes for every %SR, EN and TD cell, and a paired test over the same scenes for a difference
between two methods.

Pure logic: standard library only; every random draw comes from a ``random.Random`` seeded by the
caller, so a report is the same every time it is printed.

* :func:`percentile` — the linear-interpolation percentile (numpy's default, "type 7").
* :func:`bootstrap_interval` — a percentile bootstrap of a statistic of *clusters* (a scene's
  values over seeds stay together), resampled with replacement within each stratum (task), so the
  number of scenes per task is kept as the benchmark fixes it.
* :func:`sign_flip_test` — the paired randomisation test (Fisher): under H0 each per-scene
  difference is as likely to have either sign; the two-sided p-value is the share of sign
  assignments whose |mean| is at least the observed |mean|. Exact up to ``exact_max`` non-zero
  differences, else estimated from ``draws`` random assignments (with the +1 correction).
"""

from __future__ import annotations

import itertools
import math
import random
from statistics import fmean
from typing import Callable, Sequence

Cluster = Sequence[float]          # one scene's values (e.g. over seeds)
Stratum = Sequence[Cluster]        # the scenes of one task

ALPHA = 0.05
RESAMPLES = 2000


def percentile(xs: Sequence[float], q: float) -> float:
    """Return the ``q``-th percentile (0–100) of ``xs`` by linear interpolation between order
    statistics (numpy's default method). ValueError on an empty sequence or q outside [0, 100]."""
    if not xs:
        raise ValueError("percentile of no values")
    if not 0.0 <= q <= 100.0:
        raise ValueError(f"percentile q must be in [0, 100], got {q}")
    s = sorted(xs)
    h = (len(s) - 1) * q / 100.0
    lo = math.floor(h)
    hi = min(lo + 1, len(s) - 1)
    return s[lo] + (h - lo) * (s[hi] - s[lo])


def pooled_mean(strata: Sequence[Stratum]) -> float | None:
    """Return the mean of every value of every cluster (``None`` when there is none)."""
    vals = [v for st in strata for c in st for v in c]
    return fmean(vals) if vals else None


def mean_of_strata(strata: Sequence[Stratum]) -> float | None:
    """Return the mean over strata of each stratum's pooled mean (strata without values left out)."""
    means = [m for m in (pooled_mean([st]) for st in strata) if m is not None]
    return fmean(means) if means else None


def bootstrap_interval(strata: Sequence[Stratum], level: float = 0.95, resamples: int = RESAMPLES,
                       seed: int = 0,
                       statistic: Callable[[Sequence[Stratum]], float | None] = pooled_mean
                       ) -> tuple[float, float] | None:
    """Return the percentile bootstrap interval ``(lo, hi)`` at ``level`` of ``statistic`` over
    ``strata`` (each a list of clusters), resampling clusters with replacement within each stratum
    ``resamples`` times from ``random.Random(seed)``; ``None`` when the statistic has no value.
    Resamples whose statistic has no value (every drawn cluster empty) are left out."""
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    strata = [list(st) for st in strata if len(st)]
    if statistic(strata) is None:
        return None
    rng = random.Random(seed)
    stats = []
    for _ in range(resamples):
        draw = [[st[rng.randrange(len(st))] for _ in st] for st in strata]
        v = statistic(draw)
        if v is not None:
            stats.append(v)
    tail = (1.0 - level) / 2.0 * 100.0
    return percentile(stats, tail), percentile(stats, 100.0 - tail)


def sign_flip_test(diffs: Sequence[float], exact_max: int = 16, draws: int = 20000, seed: int = 0) -> float:
    """Return the two-sided p-value of the paired sign-flip test of mean(``diffs``) = 0 (see the
    module doc). Zero differences carry no sign and are dropped; no non-zero difference → 1.0."""
    d = [float(x) for x in diffs if x != 0]
    n = len(d)
    if n == 0:
        return 1.0
    observed = abs(sum(d)) - 1e-12 * (1.0 + sum(abs(x) for x in d))  # tolerance for float sums
    if n <= exact_max:
        hits = sum(1 for signs in itertools.product((1.0, -1.0), repeat=n)
                   if abs(sum(s * x for s, x in zip(signs, d))) >= observed)
        return hits / 2 ** n
    rng = random.Random(seed)
    hits = sum(1 for _ in range(draws) if abs(sum(x if rng.random() < 0.5 else -x for x in d)) >= observed)
    return (hits + 1) / (draws + 1)


def significant(p: float | None, alpha: float = ALPHA) -> bool:
    """Return whether a p-value says the difference is significant at ``alpha``."""
    return p is not None and p < alpha


__all__ = ["percentile", "pooled_mean", "mean_of_strata", "bootstrap_interval", "sign_flip_test",
           "significant", "ALPHA", "RESAMPLES"]
