"""Every YAML under conf/ is composed here, through the same load_config() the CLI uses."""

import pytest

from epog_cli.config import CONF_DIR, group_options, load_config, to_container
from epog_cli.errors import UserError

GROUPS = ["scene", "task", "method", "llm", "executor"]


@pytest.mark.parametrize("group", GROUPS)
def test_every_group_option_composes(group):
    options = group_options(group)
    assert options, f"conf/{group}/ is empty"
    for opt in options:
        cfg = to_container(load_config("run", [f"{group}={opt}"]))
        assert set(cfg) >= {"scene", "task", "method", "llm", "executor", "seed"}


def test_every_ablation_composes():
    for opt in group_options("ablation"):
        cfg = to_container(load_config("ablate", [f"ablation={opt}"]))
        assert cfg["ablation"]["name"] == opt
        assert cfg["out"] == f"results/ablate/{opt}-offline"


def test_task_relations_are_strings_not_yaml_booleans():
    for opt in group_options("task"):
        cfg = to_container(load_config("run", [f"task={opt}"]))
        assert cfg["task"]["name"] == opt
        assert all(g["relation"] in ("on", "in") for g in cfg["task"]["goals"]), opt


def test_the_conf_link_points_at_the_package_configs():
    top = CONF_DIR.parents[1] / "conf"
    assert top.resolve() == CONF_DIR


@pytest.mark.parametrize("override, needle", [
    (["method=epgo"], "did you mean method=epog"),
    (["llm=litelm"], "did you mean llm=litellm"),
    (["seed=abc"], "seed"),
    (["nokey=1"], "nokey"),
    (["scene.id"], "scene.id"),
])
def test_bad_override_is_one_clear_user_error(override, needle):
    with pytest.raises(UserError) as e:
        load_config("run", override)
    assert needle in str(e.value)
    assert "\n" not in str(e.value)


def test_overrides_reach_the_config():
    cfg = load_config("run", ["seed=7", "method=epog_dfs", "llm.temperature=0.5"])
    assert cfg.seed == 7 and cfg.method.search == "dfs" and cfg.llm.temperature == 0.5


# ------------------------------------------------ one schema per group, defaults in it only
def test_any_executor_field_is_overridable_and_reaches_the_world_config():
    from dataclasses import fields

    from epog_cli.executor.config import ExecutorConfig

    cfg = to_container(load_config("run", ["executor.lift_steps=30", "executor.parking_sizes_m=[0.8,0.5]"]))
    assert set(cfg["executor"]) == {f.name for f in fields(ExecutorConfig)}
    built = ExecutorConfig.from_mapping(cfg["executor"])
    assert built.lift_steps == 30 and built.parking_sizes_m == (0.8, 0.5)
    assert built.reach_m == ExecutorConfig().reach_m
    assert ExecutorConfig.from_mapping(to_container(load_config("run"))["executor"]) == ExecutorConfig()
    with pytest.raises(UserError, match="lift_steps"):
        load_config("run", ["executor.lift_steps=many"])


def test_every_planner_budget_is_settable_and_reaches_the_planner():
    from epog_cli.methods.common import epog_config

    cfg = to_container(load_config("run", ["method.max_invalid=5", "method.max_replans=7"]))
    planner = epog_config(cfg["method"])
    assert planner.max_invalid == 5 and planner.max_replans == 7


def test_defaults_live_in_the_schema_only():
    """A method file sets only what its method changes; the schema holds every default."""
    import yaml

    from epog_cli.config import ExecutorConfig, MethodConf

    method_defaults = MethodConf()
    for opt in group_options("method"):
        data = yaml.safe_load((CONF_DIR / "method" / f"{opt}.yaml").read_text())
        restated = {k for k, v in data.items() if k != "name" and getattr(method_defaults, k) == v}
        assert not restated, f"conf/method/{opt}.yaml restates schema defaults {sorted(restated)}"
    assert not yaml.safe_load((CONF_DIR / "executor" / "default.yaml").read_text())
    assert to_container(load_config("run"))["executor"]["reach_m"] == ExecutorConfig().reach_m


def test_the_plugin_budget_defaults_are_the_schemas():
    """``api.Budget`` (what a plug-in gets when a key is missing) holds the schema's budget
    defaults, field for field, and a composed ``method`` group gives the same budget."""
    from dataclasses import fields

    from epog_cli.config import MethodConf
    from epog_cli.methods.base import Budget

    schema = MethodConf()
    for f in fields(Budget):
        assert getattr(Budget(), f.name) == getattr(schema, f.name), f"Budget.{f.name} differs from MethodConf"
    assert Budget.from_method_cfg({}) == Budget()
    assert Budget.from_method_cfg(to_container(load_config("run"))["method"]) == Budget()
    assert Budget.from_method_cfg({"max_steps": 7}).max_steps == 7


def test_production_planner_defaults():
    """What `epog run` runs: no Close after use, 300 steps, 3 invalid actions tolerated."""
    cfg = to_container(load_config("run"))["method"]
    assert (cfg["close_after"], cfg["max_steps"], cfg["max_invalid"]) == (False, 300, 3)
    assert to_container(load_config("run", ["method=explore_pog"]))["method"]["max_steps"] == 400
