"""Bootstrap intervals and the paired sign-flip test: known values, exhaustive enumerations that do
not share the code under test, and the table's use of them (`epog report --ci`)."""

from __future__ import annotations

import itertools
import math
import sys
from pathlib import Path
from statistics import fmean

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from epog_cli.bench.intervals import (bootstrap_interval, mean_of_strata, percentile, pooled_mean,  # noqa: E402
                                      sign_flip_test)
from epog_cli.bench.metrics import Episode, compute_spreads, compute_table  # noqa: E402


def test_percentile_matches_numpys_linear_method_on_known_values():
    assert percentile([1, 2, 3, 4], 25) == 1.75
    assert percentile([4, 1, 3, 2], 50) == 2.5
    assert percentile([1, 2, 3, 4], 0) == 1 and percentile([1, 2, 3, 4], 100) == 4
    assert percentile([10], 97.5) == 10
    assert percentile([0, 10], 2.5) == pytest.approx(0.25)
    with pytest.raises(ValueError):
        percentile([], 50)


@pytest.mark.parametrize("diffs, p", [
    ([1, 2, 3, 4, 5], 2 / 32),        # only all-plus and all-minus reach |sum| = 15
    ([3, 1, 2, 1], 2 / 16),           # flipping any sign drops |sum| below 7
    ([1, -1], 1.0),                   # observed mean 0: every assignment is as extreme
    ([0, 0, 0], 1.0),                 # no non-zero difference
    ([2, 0, 2, 2], 2 / 8),            # zeros dropped: three equal differences
    ([5, 1, 1, -1], 8 / 16),          # 5 + (sum of three +/-1) >= 6 in 4 ways, and the mirror
])
def test_sign_flip_test_known_values(diffs, p):
    assert sign_flip_test(diffs) == pytest.approx(p)


def _brute_p(d):
    obs = abs(sum(d))
    n = len(d)
    hits = sum(1 for signs in itertools.product([1, -1], repeat=n) if abs(sum(s * x for s, x in zip(signs, d))) >= obs - 1e-9)
    return hits / 2 ** n


def test_monte_carlo_branch_agrees_with_the_exact_enumeration():
    d = [0.5, 1.0, -0.25, 0.75, 1.5, 0.1, -0.6, 0.9, 1.2, 0.3, 0.8, -0.4, 0.2, 1.1, 0.7, -0.9, 0.6]  # 17 values
    exact = _brute_p(d)
    assert sign_flip_test(d, exact_max=20) == pytest.approx(exact)
    assert abs(sign_flip_test(d, exact_max=16, draws=40000) - exact) < 0.01


def test_bootstrap_interval_against_the_exhaustive_bootstrap_distribution():
    clusters = [[0.0], [10.0], [20.0, 40.0], [60.0], [100.0]]
    # every equally likely resample of five clusters out of five (3125), pooled mean of its values;
    # the exact quantiles of that distribution (inverse CDF)
    stats = sorted(fmean([v for c in draw for v in c]) for draw in itertools.product(clusters, repeat=5))

    def quantile(q):
        return stats[math.ceil(q * len(stats)) - 1]

    lo, hi = quantile(0.025), quantile(0.975)
    got = bootstrap_interval([clusters], resamples=40000, seed=1)
    assert got is not None
    assert got[0] == pytest.approx(lo, abs=4.0) and got[1] == pytest.approx(hi, abs=4.0)
    assert got[0] <= pooled_mean([clusters]) <= got[1]


def test_bootstrap_interval_edge_cases():
    assert bootstrap_interval([[[7.0, 7.0], [7.0]]]) == (7.0, 7.0)
    assert bootstrap_interval([[[], []]]) is None
    assert bootstrap_interval([]) is None
    # stratified: two tasks, mean of task means, each stratum constant
    assert bootstrap_interval([[[1.0]], [[3.0], [3.0]]], statistic=mean_of_strata) == (2.0, 2.0)
    with pytest.raises(ValueError):
        bootstrap_interval([[[1.0]]], level=1.5)


def _eps(method, results, task="breakfast", seeds=(0,)):
    return [Episode(f"S{i}", task, method, s, ok, en, td) for i, (ok, en, td) in enumerate(results) for s in seeds]


def test_table_spreads_mark_a_real_difference_and_not_a_null_one():
    ref = _eps("epog", [(True, 10, 10.0 + i) for i in range(10)])
    # explore_pog: always 50 % more travel, same SR; oracle: identical to the reference; llm fails everywhere
    exp = _eps("explore_pog", [(True, 15, 1.5 * (10.0 + i)) for i in range(10)])
    ora = _eps("oracle", [(True, 10, 10.0 + i) for i in range(10)])
    llm = _eps("llm", [(False, 0, 0.0)] * 10)
    eps = ref + exp + ora + llm
    table = compute_table(eps)
    sp = compute_spreads(eps, table)
    s = sp[("explore_pog", "breakfast")]
    assert s.td == pytest.approx((50.0, 50.0)) and s.p_td == pytest.approx(2 / 2 ** 10)
    assert s.p_sr == 1.0
    assert sp[("oracle", "total")].p_td == 1.0
    assert sp[("llm", "breakfast")].p_sr == pytest.approx(2 / 2 ** 10) and sp[("llm", "breakfast")].sr == (0.0, 0.0)
    r = sp[("epog", "breakfast")]
    assert r.p_sr is None and r.sr == (100.0, 100.0)
    assert r.td[0] <= table.stats[("epog", "breakfast")].td <= r.td[1]


def test_seeds_of_a_scene_are_resampled_together():
    # scene S0 fails on both seeds, S1 succeeds on both: the SR interval spans 0..100 (resampling
    # episodes independently would rarely reach either end)
    eps = _eps("epog", [(False, 0, 0.0), (True, 5, 5.0)], seeds=(0, 1))
    sp = compute_spreads(eps, compute_table(eps))[("epog", "total")]
    assert sp.sr == (0.0, 100.0)
    assert fmean([100.0 * e.success for e in eps]) == 50.0


def test_report_ci_prints_intervals_and_csv_columns(tmp_path, capsys):
    from test_report import _write_example

    from epog_cli.commands.report import render_report

    d = _write_example(tmp_path / "sweep")
    md = render_report(d, "markdown", ci=True)
    plain = render_report(d, "markdown")
    assert "100.0 [100.0, 100.0]" in md and "95% bootstrap interval" in md
    assert "[" not in plain.split("\n\n")[0]
    csv = render_report(d, "csv", ci=True).splitlines()
    assert csv[0].endswith(",sr_lo,sr_hi,en_lo,en_hi,td_lo,td_hi,p_sr,p_en,p_td")
    assert all(len(line.split(",")) == len(csv[0].split(",")) for line in csv)


def test_the_ci_legend_and_csv_come_from_the_spreads_themselves():
    """The legend names the level and resample count the intervals were computed with, and the CSV's
    interval columns are the spreads' own numbers (not parsed back out of rendered text)."""
    from epog_cli.bench.metrics import Episode, compute_spreads, compute_table
    from epog_cli.bench.report import CI_COLUMNS, ci_legend, render_text

    eps = [Episode(s, "bath", m, seed, seed % 2 == 0 or m == "epog", 10 + seed, 5.0 + seed + (m == "llm"))
           for s in ("A", "B", "C") for m in ("epog", "llm") for seed in range(3)]
    table = compute_table(eps)
    spreads = compute_spreads(eps, table, level=0.9, resamples=300)
    assert "90% bootstrap interval" in ci_legend(spreads) and "300 resamples" in ci_legend(spreads)
    rows = render_text(table, "csv", spreads=spreads).splitlines()
    head = rows[0].split(",")
    assert head[-len(CI_COLUMNS):] == list(CI_COLUMNS)
    first = dict(zip(head, rows[1].split(",")))
    sp = spreads[(first["method"], first["column"])]
    assert float(first["sr_lo"]) == round(sp.sr[0], 4) and float(first["sr_hi"]) == round(sp.sr[1], 4)
    assert ci_legend(None) == ""
