"""The LLM layer (DESIGN.md §11): backends, prompts, strict parsing, the response cache.

Entry points: :func:`epog_cli.llm.predictor.make_agents` (EPoG's location predictor and repair
planner), :func:`epog_cli.llm.predictor.make_action_planner` (the LLM-only baselines) and
:class:`epog_cli.llm.client.LLMClient`. litellm is imported lazily, only when a model is called.
"""
