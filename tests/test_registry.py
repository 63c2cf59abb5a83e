import pytest

from epog_cli.errors import UserError
from epog_cli.registry import Registry


def test_duplicate_rejected_and_unknown_suggests():
    reg = Registry("method", "method")
    reg.register("epog", "json:dumps")
    with pytest.raises(ValueError, match="already registered"):
        reg.register("epog", "json:loads")
    with pytest.raises(UserError) as e:
        reg.get("epgo")
    assert "did you mean 'epog'" in str(e.value)
    assert e.value.exit_code == 2


def test_lazy_entry_resolves_on_get():
    import json

    reg = Registry("backend", "llm")
    reg.register("dump", "json:dumps")

    @reg.register("mine")
    def mine():
        return 1

    assert reg.get("dump") is json.dumps
    assert reg.get("mine")() == 1
    assert reg.names() == ["dump", "mine"]


def test_method_registry_knows_the_paper_methods():
    from epog_cli.methods import METHODS

    assert {"epog", "epog_dfs", "llm", "explore_llm", "explore_pog", "oracle"} <= set(METHODS.names())
