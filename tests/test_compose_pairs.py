"""``epog ablate`` composes one config per method and one per task, then splices: the result must
be what Hydra composes for every (method, task) pair itself."""

from __future__ import annotations

from epog_cli.commands.ablate import _no_group_interpolation, compose_ablate, compose_pairs


def test_spliced_configs_equal_each_pairs_own_composition():
    overrides = ["llm=offline", "method.repair=rules", "executor.reach_m=1.4", "task.scene_count=3"]
    pairs = [(m, t) for m in ("epog", "oracle", "explore_pog") for t in ("breakfast", "bath", "tea_relax")]
    got = compose_pairs(pairs, overrides)
    assert list(got) == pairs
    for m, t in pairs:
        assert got[(m, t)] == compose_ablate([*overrides, f"method={m}", f"task={t}"]), (m, t)


def test_interpolations_that_name_a_group_stop_the_splice():
    assert _no_group_interpolation({"out": "results/${ablation.name}-${llm.backend}", "method": {"name": "epog"}})
    assert not _no_group_interpolation({"out": "results/${method.name}"})
    assert not _no_group_interpolation({"method": {"label": "${llm.backend}"}})
    assert not _no_group_interpolation({"x": ["${.y}"]})
