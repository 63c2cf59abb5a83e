"""``epog ablate`` composes one config per method and one per task, then splices: the result must
be what Hydra composes for every (method, task) pair itself."""

from __future__ import annotations

import pytest

from epog_cli.bench.compose import _no_group_interpolation, compose_pairs
from epog_cli.commands.ablate import compose_ablate
from epog_cli.errors import UserError


def test_spliced_configs_equal_each_pairs_own_composition():
    overrides = ["llm=offline", "method.repair=rules", "executor.reach_m=1.4", "task.scene_count=3"]
    pairs = [(m, t) for m in ("epog", "oracle", "explore_pog") for t in ("breakfast", "bath", "tea_relax")]
    got = compose_pairs(pairs, overrides)
    assert list(got) == pairs
    for m, t in pairs:
        assert got[(m, t)] == compose_ablate([*overrides, f"method={m}", f"task={t}"]), (m, t)
    in_two_processes = compose_pairs(pairs, overrides, parallel=True)  # the tasks' compositions forked
    assert list(in_two_processes) == pairs and in_two_processes == got


def test_a_bad_task_fails_the_same_when_composed_in_a_second_process():
    pairs = [("epog", "breakfast"), ("epog", "no_such_task")]
    with pytest.raises(UserError) as serial:
        compose_pairs(pairs, ["llm=offline"])
    with pytest.raises(UserError) as parallel:
        compose_pairs(pairs, ["llm=offline"], parallel=True)
    assert str(parallel.value) == str(serial.value) and "no_such_task" in str(serial.value)


def test_interpolations_that_name_a_group_stop_the_splice():
    assert _no_group_interpolation({"out": "results/${ablation.name}-${llm.backend}", "method": {"name": "epog"}})
    assert not _no_group_interpolation({"out": "results/${method.name}"})
    assert not _no_group_interpolation({"method": {"label": "${llm.backend}"}})
    assert not _no_group_interpolation({"x": ["${.y}"]})
