"""``epog ablate`` composes the sweep once with Hydra and derives every (method, task) pair's
config from it: the result must be what Hydra composes for that pair itself."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from epog_cli.bench.compose import _derive, _no_group_interpolation, compose_pairs
from epog_cli.commands.ablate import compose_ablate
from epog_cli.config import group_options, load_config
from epog_cli.errors import UserError

EVERY_PAIR = [(m, t) for m in group_options("method") for t in group_options("task")]

#: Overrides of the groups a pair varies: plain, added (+), forced (++), lists, nested dicts.
GROUP_OVERRIDES = ["method.repair=rules", "+method.params.k=1", "++method.max_steps=7", "method.close_after=true",
                   "task.scene_count=3", "task.rooms=[Kitchen,Bathroom]", "+task.placement.Mug=Kitchen",
                   "++method.params.deep={a:[1,2],b:null}"]


def _hydra(overrides: list[str], m: str, t: str):
    """Hydra's own composition of one pair (or the UserError it raises)."""
    try:
        return compose_ablate([*overrides, f"method={m}", f"task={t}"])
    except UserError as e:
        return e


@pytest.mark.parametrize("overrides", [["llm=offline"], ["llm=offline", "executor.reach_m=1.4", *GROUP_OVERRIDES]],
                         ids=["no-group-overrides", "group-overrides"])
def test_every_shipped_pair_equals_hydras_own_composition(overrides):
    assert len(EVERY_PAIR) >= 40  # 8 methods x 5 tasks
    assert _derive(EVERY_PAIR, overrides, load_config("ablate", overrides)) is not None  # not the fallback
    got = compose_pairs(EVERY_PAIR, overrides)
    assert list(got) == EVERY_PAIR
    for m, t in EVERY_PAIR:
        assert got[(m, t)] == _hydra(overrides, m, t), (m, t)


@pytest.mark.parametrize("overrides", [["llm=offline", "+method.params.x=${llm.backend}"],
                                       ["llm=offline", "out=/tmp/${task.name}"], ["llm=offline", "hydra.job.name=x"]],
                         ids=["interpolation-in-group", "interpolation-of-group", "hydra-override"])
def test_what_is_not_derived_is_composed_by_hydra(overrides):
    pairs = [("epog", "bath"), ("epog_dfs", "breakfast"), ("oracle", "tea_relax")]
    assert _derive(pairs, overrides, load_config("ablate", overrides)) is None
    got = compose_pairs(pairs, overrides)
    for m, t in pairs:
        assert got[(m, t)] == _hydra(overrides, m, t), (m, t)


def test_an_override_that_fails_for_one_option_fails_as_in_hydra():
    # epog has no max_expansions (None), so + may add it; epog_dfs sets one, and Hydra refuses
    overrides = ["llm=offline", "+method.max_expansions=5"]
    assert isinstance(_hydra(overrides, "epog", "bath"), dict)
    want = _hydra(overrides, "epog_dfs", "bath")
    assert isinstance(want, UserError) and "max_expansions" in str(want)
    with pytest.raises(UserError) as got:
        compose_pairs([("epog", "bath"), ("epog_dfs", "bath")], overrides)
    assert str(got.value) == str(want)


def test_plugin_methods_are_stamped_as_hydra_stamps_them(tmp_path, monkeypatch):
    from plugin_env import install_example, reset_plugins

    site = tmp_path / "site"
    site.mkdir()
    monkeypatch.syspath_prepend(str(site))
    reset_plugins("epog_greedy")
    try:
        install_example(site)
        # a plug-in option is no YAML file of the group: every pair is composed by Hydra
        pairs = [("epog", "bath"), ("greedy", "bath"), ("greedy", "tea_relax")]
        assert _derive(pairs, ["llm=offline"], load_config("ablate", ["llm=offline"])) is None
        got = compose_pairs(pairs, ["llm=offline"])
        assert got[("greedy", "bath")]["method"]["plugin"]["package"] == "epog-greedy"
        assert all(got[p] == _hydra(["llm=offline"], *p) for p in pairs)
        # a shipped option renamed to the plug-in's name: derived, and stamped with its identity
        overrides = ["llm=offline", "method.name=greedy"]
        got = compose_pairs([("oracle", "bath"), ("epog", "bath")], overrides)
        assert got[("oracle", "bath")]["method"]["plugin"]["package"] == "epog-greedy"
        assert got[("oracle", "bath")] == _hydra(overrides, "oracle", "bath")
        assert got[("epog", "bath")] == _hydra(overrides, "epog", "bath")
    finally:
        monkeypatch.undo()
        reset_plugins("epog_greedy")


def test_a_bad_task_fails_with_hydras_message():
    pairs = [("epog", "breakfast"), ("epog", "no_such_task")]
    with pytest.raises(UserError) as got:
        compose_pairs(pairs, ["llm=offline"])
    assert "no_such_task" in str(got.value) and "unknown task" in str(got.value)


def test_interpolations_that_name_a_group_stop_the_splice():
    assert _no_group_interpolation({"out": "results/${ablation.name}-${llm.backend}", "method": {"name": "epog"}})
    assert not _no_group_interpolation({"out": "results/${method.name}"})
    assert not _no_group_interpolation({"method": {"label": "${llm.backend}"}})
    assert not _no_group_interpolation({"x": ["${.y}"]})
