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
