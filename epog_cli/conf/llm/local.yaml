# An instruct GGUF model in-process (llama-cpp-python via a litellm custom provider).
# Default: the SmolLM2-135M-Instruct file of `make install-local`; any other: llm.model_path=FILE.gguf.
backend: local
model: null
max_tokens: 256
