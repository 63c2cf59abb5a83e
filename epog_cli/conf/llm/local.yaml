# An instruct GGUF model in-process (llama-cpp-python via a litellm custom provider).
# Default: the SmolLM2-135M-Instruct file of `make install-local`; any other: llm.model_path=FILE.gguf.
# max_tokens stays the schema's, as for every backend, so `llm=replay llm.model_path=FILE` replays
# a local recording without restating it.
backend: local
model: null
