"""``compose_pairs`` splices the sweep's plain config its caller already resolved (``epog ablate``
resolves the sweep once): the pairs are the same as when it resolves the sweep itself."""

from __future__ import annotations

from epog_cli.bench.compose import compose_pairs
from epog_cli.config import load_config, to_container

PAIRS = [("epog", "bath"), ("oracle", "breakfast"), ("epog_dfs", "bath")]


def test_the_callers_resolved_sweep_is_spliced_as_it_is():
    overrides = ["llm=offline", "executor.reach_m=1.4"]
    base = load_config("ablate", overrides)
    resolved = to_container(base)
    got = compose_pairs(PAIRS, overrides, base, resolved)
    assert got == compose_pairs(PAIRS, overrides)
    for pair in PAIRS:
        assert got[pair]["executor"] is resolved["executor"]  # not resolved a second time
        assert got[pair]["method"] is not resolved["method"] and got[pair]["method"]["name"] == pair[0]
    assert resolved == to_container(base)  # the caller's dict is not changed


def test_a_resolved_sweep_without_its_composition_is_not_used():
    got = compose_pairs(PAIRS, ["llm=offline"], None, {"stale": True})
    assert all("stale" not in cfg for cfg in got.values())
    assert got == compose_pairs(PAIRS, ["llm=offline"])
