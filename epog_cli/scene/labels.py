"""Safe labels: node ids and categories reach LLM prompts, so only a small alphabet is allowed."""

from __future__ import annotations

import re

# ProcTHOR ids look like ``Apple|2|3``, ``Dining_Table_221``, ``wall|4|2.06|0.00|2.06|6.16``.
ID_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_|.\-]{0,79}$")
CATEGORY_RE = re.compile(r"^[A-Za-z][A-Za-z0-9]{0,47}$")


def is_safe_id(text: object) -> bool:
    """Return whether ``text`` is a string usable as a node id."""
    return isinstance(text, str) and bool(ID_RE.match(text))


def is_safe_category(text: object) -> bool:
    """Return whether ``text`` is a string usable as a category (ProcTHOR objectType style)."""
    return isinstance(text, str) and bool(CATEGORY_RE.match(text))
