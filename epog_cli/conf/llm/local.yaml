# SmolLM2-135M-Instruct in-process (llama-cpp-python via a litellm custom provider). `make install-local`.
backend: local
model: local/smollm2-135m-instruct
max_tokens: 256
