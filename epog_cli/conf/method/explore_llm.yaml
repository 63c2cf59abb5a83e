# Exploration + LLM: explore the whole house first, then the LLM plans.
# The knobs keep the schema's default (epog_cli/config.py: MethodConf).
name: explore_llm
