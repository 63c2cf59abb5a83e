"""A process that writes 40 answers into a shared response cache (test_llm_client's processes):
a module of its own, so a spawned child imports the cache alone, not a test module and litellm."""

from __future__ import annotations

from epog_cli.llm.cache import CachedAnswer, ResponseCache


def write_answers(path: str, start: int) -> None:
    """Put answers ``k<start>`` .. ``k<start+39>`` into the cache at ``path``."""
    cache = ResponseCache(path)
    for i in range(start, start + 40):
        cache.put(f"k{i}", CachedAnswer(f"t{i}", 1, 1, 0.0), provider="p", model="m", purpose="room",
                  prompt_version="v")
