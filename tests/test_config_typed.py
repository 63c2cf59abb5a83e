"""Configs become the schema's objects once (``config.run_conf``: ``OmegaConf.to_object``), with
Enum choices checked at composition, and no code restates a schema default as an ``or`` fallback."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from epog_cli.config import Launcher, RunConf, load_config, run_conf, to_container
from epog_cli.errors import UserError
from epog_cli.executor.config import ExecutorConfig
from epog_cli.methods.config import Repair, Search

PACKAGE = Path(__file__).resolve().parents[1] / "epog_cli"

#: A config read (a name holding a config, then keys, ``.get(...)`` or attributes) followed by
#: ``or <literal>``: a default restated outside the schema.
CONFIG_NAMES = r"(?:cfg|config|conf|method_cfg|llm_cfg|llm_conf|llm_config|sweep_config|settings)"
FALLBACK = re.compile(CONFIG_NAMES + r"(?:\[[^\]\n]+\]|\.get\([^)\n]*\)|\.[A-Za-z_]+)+\)*\s+or\s+"
                      r"(?:\"[^\"\n]*\"|'[^'\n]*'|-?\d[\d.]*|True|False|\{\}|\[\]|\(\))(?!\s*(?:in|not)\b)")


def test_no_config_read_falls_back_on_a_literal():
    found = [f"{p.relative_to(PACKAGE)}:{i}: {line.strip()}" for p in sorted(PACKAGE.rglob("*.py"))
             for i, line in enumerate(p.read_text().splitlines(), 1) if FALLBACK.search(line)]
    assert found == [], "defaults belong to the schema (epog_cli/config.py and its groups):\n" + "\n".join(found)


def test_the_fallback_pattern_finds_what_it_is_for():
    for line in ('repair = str(cfg["method"].get("repair") or "auto")', "int(llm.get('x') or 3) + int(cfg.get('w') or 0)",
                 'str(cfg.get("out") or "results/ablate")', "conf.method.repair_asks or 3"):
        assert FALLBACK.search(line), line
    assert not FALLBACK.search('cfg["method"]["repair"]') and not FALLBACK.search("a or 'b'")


def test_a_composed_config_becomes_typed_objects_once():
    plain = to_container(load_config("run", ["method=epog_dfs", "method.repair=rules", "seed=4"]))
    assert plain["method"]["search"] == "dfs" and type(plain["method"]["search"]) is str  # cells hash plain text
    conf = run_conf(plain)
    assert isinstance(conf, RunConf) and isinstance(conf.executor, ExecutorConfig)
    assert conf.method.search is Search.dfs and conf.method.repair is Repair.rules and conf.seed == 4
    assert run_conf(plain) is conf  # the same plain config converts once
    assert run_conf({**plain, "workers": 3, "launcher": "dask"}) == conf  # run-time keys are not the run's
    with pytest.raises(UserError, match="repair"):
        run_conf({**plain, "method": {**plain["method"], "repair": "magic"}})


@pytest.mark.parametrize("override, names", [("method.search=astar", "exact, dfs, brute"),
                                             ("method.repair=magic", "auto, llm, llm_checked, search, rules"),
                                             ("launcher=ray", "local, dask, slurm")])
def test_an_unknown_choice_is_refused_at_composition_naming_the_choices(override, names):
    with pytest.raises(UserError, match=re.escape(names)):
        load_config("ablate" if override.startswith("launcher") else "run", [override])
    assert [m.value for m in Launcher] == ["local", "dask", "slurm"]
