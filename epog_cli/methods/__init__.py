"""Planning methods (DESIGN.md §8), one module each, registered by name.

Entries are ``"module:attr"`` strings so a method's dependencies load only when it runs.
"""

from __future__ import annotations

from epog_cli.registry import Registry

METHODS: Registry = Registry("method", "method")
METHODS.register("epog", "epog_cli.methods.epog:EpogMethod")
METHODS.register("epog_dfs", "epog_cli.methods.epog:EpogMethod")
METHODS.register("explore_pog", "epog_cli.methods.explore_pog:ExplorePogMethod")
METHODS.register("oracle", "epog_cli.methods.oracle:OracleMethod")
METHODS.register("llm", "epog_cli.methods.llm_planner:LLMPlannerMethod")
METHODS.register("explore_llm", "epog_cli.methods.llm_planner:ExploreLLMPlannerMethod")
