"""The sweep's circuit breaker (DESIGN.md §11): stop after repeated transport failures.

Pure logic. A cell whose record says the model could not be reached (``llm_error``) or the
episode's bound ran out (``timeout``) counts as a transport failure; any other outcome resets
the count. After ``threshold`` failures in a row the breaker is open and the sweep stops, so a
dead server costs a few episodes, not a whole sweep.
"""

from __future__ import annotations

from dataclasses import dataclass

TRANSPORT_FAILURES = frozenset({"llm_error", "timeout"})


@dataclass
class CircuitBreaker:
    """Counts consecutive transport failures; ``threshold`` 0 never opens."""

    threshold: int
    consecutive: int = 0
    last_error: str = ""

    def observe(self, failure_reason: str | None, error: str | None = None) -> bool:
        """Count one finished cell; return whether the breaker is now open."""
        if failure_reason in TRANSPORT_FAILURES:
            self.consecutive += 1
            self.last_error = error or failure_reason or ""
        else:
            self.consecutive = 0
        return self.open

    @property
    def open(self) -> bool:
        """Return whether ``threshold`` transport failures came in a row."""
        return self.threshold > 0 and self.consecutive >= self.threshold
