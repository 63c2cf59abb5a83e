"""Planning methods (DESIGN.md §8), one module each, registered by name; plug-in methods come
from installed packages through the ``epog.methods`` entry-point group (docs/plugins.md).

Entries are ``"module:attr"`` strings so a method's dependencies load only when it runs.
"""

from __future__ import annotations

from epog_cli.registry import Registry

METHODS: Registry = Registry("method", "method", entry_point_group="epog.methods")
METHODS.register("epog", "epog_cli.methods.epog:EpogMethod")
METHODS.register("epog_dfs", "epog_cli.methods.epog:EpogMethod")
METHODS.register("epog_prior", "epog_cli.methods.epog:EpogMethod")
METHODS.register("epog_uninformed", "epog_cli.methods.epog:EpogMethod")
METHODS.register("explore_pog", "epog_cli.methods.explore_pog:ExplorePogMethod")
METHODS.register("oracle", "epog_cli.methods.oracle:OracleMethod")
METHODS.register("llm", "epog_cli.methods.llm_planner:LLMPlannerMethod")
METHODS.register("explore_llm", "epog_cli.methods.llm_planner:ExploreLLMPlannerMethod")
