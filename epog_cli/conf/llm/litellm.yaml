# Any litellm provider string: llm.model=openai/gpt-4o-mini, anthropic/..., ollama/..., hosted_vllm/...
# Keys come from the provider's environment variable (e.g. OPENAI_API_KEY), never from configs.
backend: litellm
model: openai/gpt-4o-mini
api_base: null
