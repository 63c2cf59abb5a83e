# Exploration + LLM: explore the whole house first, then the LLM plans.
name: explore_llm
max_failed_attempts: 20
max_steps: 300
