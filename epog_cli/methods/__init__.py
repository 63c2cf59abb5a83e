"""Planning methods (DESIGN.md §8), one module each, registered by name; plug-in methods come
from installed packages through the ``epog.methods`` entry-point group (docs/plugins.md).

Entries are ``"module:attr"`` strings so a method's dependencies load only when it runs; each
declares ``needs_generative_model`` too, so a sweep can leave out the methods its backend cannot
serve without importing them (``METHODS.trait``).
"""

from __future__ import annotations

from epog_cli.registry import Registry

METHODS: Registry = Registry("method", "method")
METHODS.register("epog", "epog_cli.methods.epog:EpogMethod", needs_generative_model=False)
METHODS.register("epog_dfs", "epog_cli.methods.epog:EpogMethod", needs_generative_model=False)
METHODS.register("epog_prior", "epog_cli.methods.epog:EpogMethod", needs_generative_model=False)
METHODS.register("epog_uninformed", "epog_cli.methods.epog:EpogMethod", needs_generative_model=False)
METHODS.register("epog_rules", "epog_cli.methods.epog:EpogMethod", needs_generative_model=False)
METHODS.register("explore_pog", "epog_cli.methods.explore_pog:ExplorePogMethod", needs_generative_model=False)
METHODS.register("oracle", "epog_cli.methods.oracle:OracleMethod", needs_generative_model=False)
METHODS.register("llm", "epog_cli.methods.llm_planner:LLMPlannerMethod", needs_generative_model=True)
METHODS.register("explore_llm", "epog_cli.methods.llm_planner:ExploreLLMPlannerMethod", needs_generative_model=True)
