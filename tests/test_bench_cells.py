"""Cells: content-addressed ids, ablation specs and their expansion into cells."""

from __future__ import annotations

from dataclasses import replace

import pytest

from epog_cli.bench.cells import AblationSpec, Cell, cell_id, expand, fingerprint, llm_label, results_versions, strip_config
from epog_cli.commands.ablate import cell_settings, check_overrides
from epog_cli.errors import UserError

BASE = {"scene": {"id": "s"}, "task": {"name": "breakfast"}, "method": {"name": "epog", "search": "exact"},
        "llm": {"backend": "offline", "model": None}, "executor": {"reach_m": 1.5}, "seed": 0,
        "launcher": "local", "workers": 1, "out": "results/x", "ablation": {"name": "paper"}}


def _cell(**kw) -> Cell:
    settings = kw.pop("settings", BASE)
    c = Cell(scene="paper/breakfast_00", task="breakfast", method="epog", scene_sha256="ab" * 32)
    return replace(c, **kw).with_settings(settings)


def test_cell_id_is_stable_and_short():
    a, b = _cell(), _cell()
    assert cell_id(a) == cell_id(b) and len(cell_id(a)) == 16 and int(cell_id(a), 16) >= 0


@pytest.mark.parametrize("change", [{"seed": 1}, {"method": "oracle"}, {"scene": "paper/breakfast_01"},
                                    {"task": "bath"}, {"llm": "litellm:openai/gpt-4o-mini"},
                                    {"scene_sha256": "cd" * 32}])
def test_cell_id_changes_with_what_changes_the_result(change):
    assert cell_id(_cell(**change)) != cell_id(_cell())


def test_cell_id_follows_config_but_not_run_time_keys_or_secrets():
    base = _cell()
    dfs = _cell(settings={**BASE, "method": {"name": "epog", "search": "dfs"}})
    assert cell_id(dfs) != cell_id(base)
    runtime = _cell(settings={**BASE, "workers": 8, "launcher": "dask", "out": "elsewhere",
                              "ablation": {"name": "other"}})
    assert cell_id(runtime) == cell_id(base)
    secret = _cell(settings={**BASE, "llm": {**BASE["llm"], "api_key": "sk-SECRET"}})
    assert cell_id(secret) == cell_id(base) and "SECRET" not in secret.settings_json
    assert cell_id(base, code_config=BASE) == cell_id(base)


def test_strip_config_keeps_token_budgets_but_drops_secrets():
    cfg = strip_config({"llm": {"max_tokens": 5, "token": "t", "openai_api_key": "k", "api_key_env": "OPENAI_API_KEY"}})
    assert cfg == {"llm": {"max_tokens": 5, "api_key_env": "OPENAI_API_KEY"}}


def test_fingerprint_ignores_per_cell_keys_and_tracks_the_rest():
    assert fingerprint(BASE) == fingerprint({**BASE, "seed": 3, "scene": {"id": "t"}, "method": {"name": "llm"}})
    assert fingerprint(BASE) != fingerprint({**BASE, "executor": {"reach_m": 2.0}})
    ours = results_versions(BASE)
    assert fingerprint(BASE) == fingerprint(BASE, ours)
    assert fingerprint(BASE, {**ours, "executor": ours["executor"] + 1}) != fingerprint(BASE, ours)
    assert fingerprint(BASE, {**ours, "method": {"name": "epog", "version": 9}}) == fingerprint(BASE, ours)


def test_llm_label():
    assert llm_label({"backend": "offline", "model": None}) == "offline"
    assert llm_label({"backend": "litellm", "model": "openai/gpt-4o-mini"}) == "litellm:openai/gpt-4o-mini"


CATALOG = [{"id": "set/a", "task": "breakfast", "file": None}, {"id": "set/b", "task": "bath", "file": None},
           {"id": "set/c", "task": None, "file": None}]


def test_expand_uses_manifest_tasks_and_crosses_untasked_scenes():
    spec = AblationSpec("t", ("epog", "oracle"), "set", seeds=(0, 1))
    cells = expand(spec, catalog=lambda name: CATALOG)
    assert [(c.scene, c.task, c.method, c.seed) for c in cells[:4]] == [
        ("set/a", "breakfast", "epog", 0), ("set/a", "breakfast", "epog", 1),
        ("set/a", "breakfast", "oracle", 0), ("set/a", "breakfast", "oracle", 1)]
    assert len(cells) == 2 * 2 * 2  # set/c has no task and no tasks were asked for
    narrowed = expand(replace(spec, tasks=("bath", "tea_relax"), seeds=(0,)), catalog=lambda name: CATALOG)
    assert {(c.scene, c.task) for c in narrowed} == {("set/b", "bath"), ("set/c", "bath"), ("set/c", "tea_relax")}
    assert cells[0].overrides == ("scene.id=set/a", "task=breakfast", "method=epog", "seed=0")


def test_expand_refuses_unknown_scene_and_empty_selection():
    with pytest.raises(UserError, match="set/zzz"):
        expand(AblationSpec("t", ("epog",), "set", scenes=("set/zzz",)), catalog=lambda name: CATALOG)
    with pytest.raises(UserError, match="selects no cells"):
        expand(AblationSpec("t", ("epog",), "set", tasks=("movie_snack",), scenes=("set/a",)),
               catalog=lambda name: CATALOG)


def test_paper_ablation_expands_to_230_cells_with_scene_digests():
    spec = AblationSpec.from_mapping({"name": "paper", "methods": ["llm", "explore_llm", "explore_pog", "epog", "oracle"],
                                      "scene_set": "paper", "tasks": None, "scenes": None, "seeds": [0]})
    cells = expand(spec)
    assert len(cells) == 5 * 46 and len({cell_id(c) for c in cells}) == 230
    per_task = {t: sum(c.task == t for c in cells) // 5 for t in {c.task for c in cells}}
    assert per_task == {"breakfast": 10, "bedroom_work": 10, "movie_snack": 10, "tea_relax": 10, "bath": 6}
    assert all(c.scene_sha256 and len(c.scene_sha256) == 64 for c in cells)


@pytest.mark.parametrize("bad,match", [({"methods": "epog"}, "methods"), ({"seeds": [0, 0]}, "seed twice"),
                                       ({"seeds": ["a"]}, "integers"), ({"colour": 1}, "colour"),
                                       ({"scene_set": ""}, "scene_set")])
def test_ablation_spec_rejects_malformed(bad, match):
    data = {"name": "x", "methods": ["epog"], "scene_set": "paper", "seeds": [0], **bad}
    with pytest.raises(UserError, match=match):
        AblationSpec.from_mapping(data)


def test_ablate_refuses_per_cell_overrides_and_composes_once_per_method_task():
    for o in ("method=epog", "task=bath", "scene.id=paper/bath_00", "seed=3"):
        with pytest.raises(UserError, match="ablation"):
            check_overrides([o])
    check_overrides(["method.search=dfs", "ablation.methods=[epog]", "workers=2"])
    calls = []

    def compose(overrides):
        calls.append(tuple(overrides))
        return {**BASE, "method": {"name": overrides[-2].split("=")[1]}}

    cells = [Cell(f"s{i}", "breakfast", m, seed=i) for i in range(3) for m in ("epog", "oracle")]
    out = cell_settings(cells, ["x=1"], compose)
    assert len(calls) == 2 and calls[0] == ("x=1", "method=epog", "task=breakfast")
    assert out[1].settings()["method"] == {"name": "oracle"} and out[4].settings()["scene"] == {"id": "s2"}
    assert out[4].settings()["seed"] == 2 and "workers" not in out[4].settings()
