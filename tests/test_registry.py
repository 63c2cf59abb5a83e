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


def test_a_declared_trait_answers_without_importing_and_unknown_names_still_fail():
    import sys

    reg = Registry("method", "method")
    reg.register("lazy", "epog_cli_no_such_module:Thing", heavy=True)
    assert reg.trait("lazy", "heavy") is True  # answered from the declaration: nothing imported
    assert "epog_cli_no_such_module" not in sys.modules
    reg.register("plain", "json:dumps")
    assert reg.trait("plain", "heavy", "none declared") == "none declared"  # loads json.dumps, has no such attribute
    with pytest.raises(UserError, match="did you mean 'lazy'"):
        reg.trait("lazzy", "heavy")


def test_every_builtin_method_declares_what_its_class_says():
    """The declared ``needs_generative_model`` of each built-in method equals its class's own, so
    a sweep leaving methods out without importing them leaves out exactly the right ones."""
    from epog_cli.methods import METHODS

    for name in METHODS.builtin_names():
        declared = METHODS._traits[name]["needs_generative_model"]
        assert declared is getattr(METHODS.get(name), "needs_generative_model", False), name


def test_a_refused_duplicate_leaves_the_first_registration_and_its_traits():
    reg = Registry("method", "method")
    reg.register("epog", "json:dumps", needs_generative_model=False)
    with pytest.raises(ValueError, match="already registered"):
        reg.register("epog", "json:loads", needs_generative_model=True)
    assert reg.trait("epog", "needs_generative_model") is False
    import json

    assert reg.get("epog") is json.dumps
