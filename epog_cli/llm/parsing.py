"""Strict parsing and grounding of model answers (pure: standard library only).

Two answer shapes:

* a choice among offered places, as JSON ``{"room": "<id>"}`` / ``{"receptacle": "<id>"}``,
  grounded by exact id, then exact category among the offered options, then a conservative
  fuzzy match over the offered options only;
* an action list in the grammar ``[Pick(x, y), Place(x, y), Open(x), Close(x)]`` (plus
  ``Walk(x)`` where allowed) over node ids that exist in the context.

Nothing is ever evaluated. Whatever does not parse ends as a classified failure with the raw text
kept (truncated), so hostile text can never produce an action outside the grammar or an id that
is not in the context.
"""

from __future__ import annotations

import difflib
import json
import re
from dataclasses import dataclass
from typing import Sequence

from epog_cli.planning.interfaces import PlaceOption
from epog_cli.planning.primitives import ACTION_KINDS, Action, parse_action

# Failure vocabulary (recorded; keep the strings stable).
EMPTY = "empty"
NOT_JSON = "not_json"
TRUNCATED = "truncated"
MISSING_FIELD = "missing_field"
NOT_IN_OPTIONS = "not_in_options"
EXCLUDED = "excluded"
NO_OPTIONS = "no_options"
NO_ACTION_LIST = "no_action_list"
NO_ACTIONS = "no_actions"
MALFORMED_ACTION = "malformed_action"
UNKNOWN_ACTION = "unknown_action"
UNKNOWN_ID = "unknown_id"
TOO_LONG = "too_long"
CALL_FAILED = "call_failed"
FAILURES: tuple[str, ...] = (EMPTY, NOT_JSON, TRUNCATED, MISSING_FIELD, NOT_IN_OPTIONS, EXCLUDED, NO_OPTIONS,
                             NO_ACTION_LIST, NO_ACTIONS, MALFORMED_ACTION, UNKNOWN_ACTION, UNKNOWN_ID,
                             TOO_LONG, CALL_FAILED)

MAX_ANSWER_CHARS = 16_000   # longer answers are rejected unread
MAX_RAW_KEPT = 4_000        # raw text kept in records
MAX_ACTIONS = 16            # a longer corrective plan is rejected
FUZZY_CUTOFF = 0.85
REPAIR_ACTIONS: frozenset[str] = frozenset({"Pick", "Place", "Open", "Close"})
NEXT_ACTIONS: frozenset[str] = frozenset(ACTION_KINDS)

_FENCE_RE = re.compile(r"^```[A-Za-z]*\s*|\s*```$")
_SUMMARY_RE = re.compile(r"summari[sz]e the action sequence", re.IGNORECASE)
_CALL_RE = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\s*\((.*)\)$", re.DOTALL)
_TOKEN_SPLIT_RE = re.compile(r"[^A-Za-z0-9_|.\-]+")


@dataclass(frozen=True)
class ChoiceParse:
    """A grounded choice: ``node`` is an offered id, or ``None`` with a ``failure``."""

    node: str | None
    failure: str | None = None
    how: str = ""


@dataclass(frozen=True)
class ActionsParse:
    """A parsed action list: grammar-valid actions over known ids, or ``()`` with a ``failure``."""

    actions: tuple[Action, ...]
    failure: str | None = None
    detail: str = ""


def keep_raw(text: str) -> str:
    """Return ``text`` cut to :data:`MAX_RAW_KEPT` characters (for records)."""
    text = text if isinstance(text, str) else repr(text)
    return text if len(text) <= MAX_RAW_KEPT else text[:MAX_RAW_KEPT] + "...[cut]"


def _strip_fences(text: str) -> str:
    return _FENCE_RE.sub("", text.strip()).strip()


def _balanced_span(text: str, start: int, open_ch: str, close_ch: str) -> int | None:
    """Return the index just past the bracket closing the one at ``start`` (JSON-string aware)."""
    depth, in_str, esc = 0, False, False
    for i in range(start, len(text)):
        c = text[i]
        if in_str:
            if esc:
                esc = False
            elif c == "\\":
                esc = True
            elif c == '"':
                in_str = False
            continue
        if c == '"' and open_ch == "{":
            in_str = True
        elif c == open_ch:
            depth += 1
        elif c == close_ch:
            depth -= 1
            if depth == 0:
                return i + 1
    return None


def extract_json_object(text: str) -> tuple[dict | None, str | None]:
    """Return (the first JSON object in ``text``, None) or (None, failure class)."""
    body = _strip_fences(text)
    try:
        doc = json.loads(body)
        if isinstance(doc, dict):
            return doc, None
    except (ValueError, RecursionError):
        pass
    start = body.find("{")
    if start < 0:
        return None, NOT_JSON
    end = _balanced_span(body, start, "{", "}")
    if end is None:
        return None, TRUNCATED
    try:
        doc = json.loads(body[start:end])
    except (ValueError, RecursionError):
        return None, NOT_JSON
    return (doc, None) if isinstance(doc, dict) else (None, NOT_JSON)


def _norm(label: str) -> str:
    return re.sub(r"[\s_\-]+", "", label).lower()


def _digits(text: str) -> str:
    return "".join(c for c in text if c.isdigit())


def _fuzzy_option(cand: str, allowed: Sequence[PlaceOption]) -> str | None:
    """Return the option id a near-miss ``cand`` means, or ``None``.

    Conservative: categories match by similarity (first offered option of that category); ids
    only when the candidate carries exactly the same digits (a typo in letters, never in the
    numbers that tell two rooms apart).
    """
    cats: dict[str, str] = {}
    for o in allowed:
        cats.setdefault(_norm(o.category), o.id)
    close = difflib.get_close_matches(_norm(cand), list(cats), n=1, cutoff=FUZZY_CUTOFF)
    if close:
        return cats[close[0]]
    same_digits = [o.id for o in allowed if _digits(o.id) == _digits(cand)]
    close = difflib.get_close_matches(cand, same_digits, n=1, cutoff=FUZZY_CUTOFF)
    return close[0] if close else None


def ground_choice(candidate: str, options: Sequence[PlaceOption],
                  excluded: frozenset[str] = frozenset()) -> ChoiceParse:
    """Return ``candidate`` grounded to one of ``options``: exact id, then category, then fuzzy.

    Options listed in ``excluded`` are never returned (naming one is the ``excluded`` failure).
    """
    cand = candidate.strip().strip("\"'`.").strip()
    allowed = [o for o in options if o.id not in excluded]
    if not allowed:
        return ChoiceParse(None, NO_OPTIONS)
    if not cand:
        return ChoiceParse(None, EMPTY)
    if cand in excluded:
        return ChoiceParse(None, EXCLUDED, "id")
    for o in allowed:
        if o.id == cand:
            return ChoiceParse(o.id, None, "id")
    for o in allowed:
        if _norm(o.category) == _norm(cand):
            return ChoiceParse(o.id, None, "category")
    if any(_norm(o.category) == _norm(cand) for o in options if o.id in excluded):
        return ChoiceParse(None, EXCLUDED, "category")
    if len(cand) <= 120:
        fuzzy = _fuzzy_option(cand, allowed)
        if fuzzy is not None:
            return ChoiceParse(fuzzy, None, "fuzzy")
    return ChoiceParse(None, NOT_IN_OPTIONS)


def _mentioned_option(text: str, options: Sequence[PlaceOption], excluded: frozenset[str]) -> ChoiceParse:
    """Ground free text that mentions exactly one allowed option (by id, else by category)."""
    tokens = set(t.strip(".") for t in _TOKEN_SPLIT_RE.split(text) if t)
    allowed = [o for o in options if o.id not in excluded]
    ids = [o.id for o in allowed if o.id in tokens]
    if len(ids) == 1:
        return ChoiceParse(ids[0], None, "mention-id")
    if not ids:
        norm_tokens = {_norm(t) for t in tokens}
        cats = {_norm(o.category) for o in allowed if _norm(o.category) in norm_tokens}
        if len(cats) == 1:
            cat = cats.pop()
            return ChoiceParse(next(o.id for o in allowed if _norm(o.category) == cat), None, "mention-category")
    return ChoiceParse(None, NOT_JSON)


def parse_choice(text: str, key: str, options: Sequence[PlaceOption],
                 excluded: frozenset[str] = frozenset(), *, truncated: bool = False) -> ChoiceParse:
    """Return the answer ``text`` to a ``{"<key>": "<id>"}`` question grounded to ``options``.

    ``truncated`` says the model stopped at its token limit (an unparsable answer is then
    classified ``truncated``).
    """
    if not isinstance(text, str) or not text.strip():
        return ChoiceParse(None, EMPTY)
    if len(text) > MAX_ANSWER_CHARS:
        return ChoiceParse(None, TOO_LONG)
    if not [o for o in options if o.id not in excluded]:
        return ChoiceParse(None, NO_OPTIONS)
    doc, failure = extract_json_object(text)
    if doc is not None:
        value = doc.get(key)
        if value is None and len(doc) == 1:
            value = next(iter(doc.values()))
        if not isinstance(value, str):
            return ChoiceParse(None, MISSING_FIELD)
        return ground_choice(value, options, excluded)
    if failure == TRUNCATED or truncated:
        return ChoiceParse(None, TRUNCATED)
    body = _strip_fences(text)
    if len(body) <= 80 and "\n" not in body:
        got = ground_choice(body, options, excluded)
        if got.node is not None or got.failure == EXCLUDED:
            return got
    return _mentioned_option(body, options, excluded)


def _split_top_level(body: str) -> list[str] | None:
    """Split ``a(x, y), b(z)`` at commas outside parentheses; ``None`` if parentheses are unbalanced
    or brackets are nested."""
    items, depth, cur = [], 0, []
    for c in body:
        if c in "[]{}":
            return None
        if c == "(":
            depth += 1
        elif c == ")":
            depth -= 1
            if depth < 0:
                return None
        if c == "," and depth == 0:
            items.append("".join(cur))
            cur = []
        else:
            cur.append(c)
    if depth != 0:
        return None
    items.append("".join(cur))
    return [i.strip() for i in items]


def _find_list(text: str) -> tuple[str | None, str | None]:
    """Return (the body of the answer's action list, None) or (None, failure class).

    The list after the last "summarize the action sequence" wins; otherwise the last top-level
    ``[...]`` in the text; a JSON object with an ``actions`` field is also accepted.
    """
    doc, _ = extract_json_object(text) if text.lstrip().startswith(("{", "```")) else (None, None)
    if doc is not None and "actions" in doc:
        acts = doc["actions"]
        if isinstance(acts, list) and all(isinstance(a, str) for a in acts):
            if any(re.search(r"[\[\]{}]", a) for a in acts):
                return None, MALFORMED_ACTION
            return ", ".join(a.strip() for a in acts), None
        if isinstance(acts, str):
            text = acts
        else:
            return None, MALFORMED_ACTION
    hits = list(_SUMMARY_RE.finditer(text))
    region = text[hits[-1].end():] if hits else text
    starts = [i for i, c in enumerate(region) if c == "["]
    if not starts:
        return None, (NO_ACTION_LIST if "]" not in region else MALFORMED_ACTION)
    start = starts[0] if hits else _last_top_level_open(region)
    if start is None:
        return None, MALFORMED_ACTION
    end = _balanced_span(region, start, "[", "]")
    if end is None:
        return None, TRUNCATED
    return region[start + 1:end - 1], None


def _last_top_level_open(text: str) -> int | None:
    """Return the index of the ``[`` opening the last top-level bracket group of ``text``."""
    depth, last = 0, None
    for i, c in enumerate(text):
        if c == "[":
            if depth == 0:
                last = i
            depth += 1
        elif c == "]" and depth > 0:
            depth -= 1
    if last is None:
        return None
    return last


def parse_action_item(item: str, known: frozenset[str], kinds: frozenset[str]) -> tuple[Action | None, str | None]:
    """Return (the action written in ``item``, None) or (None, failure class)."""
    item = item.strip().strip("`'\"").strip()
    m = _CALL_RE.match(item)
    if not m:
        return None, MALFORMED_ACTION
    name = m.group(1)
    canonical = next((k for k in ACTION_KINDS if k.lower() == name.lower()), None)
    if canonical is None or canonical not in kinds:
        return None, UNKNOWN_ACTION
    args = [a.strip().strip("`'\"").strip() for a in m.group(2).split(",")]
    try:
        action = parse_action(f"{canonical}({', '.join(args)})")
    except ValueError:
        return None, MALFORMED_ACTION
    ids = (action.obj,) if action.target is None else (action.obj, action.target)
    if any(i not in known for i in ids):
        return None, UNKNOWN_ID
    return action, None


def parse_action_list(text: str, known: frozenset[str], *, kinds: frozenset[str] = REPAIR_ACTIONS,
                      max_actions: int = MAX_ACTIONS, truncated: bool = False) -> ActionsParse:
    """Return the action list in ``text`` (grammar over ``kinds``, ids in ``known``).

    The whole list is rejected when any item is invalid (the failure names the first problem).
    """
    if not isinstance(text, str) or not text.strip():
        return ActionsParse((), EMPTY)
    if len(text) > MAX_ANSWER_CHARS:
        return ActionsParse((), TOO_LONG)
    body, failure = _find_list(text)
    if body is None:
        return ActionsParse((), TRUNCATED if truncated and failure != MALFORMED_ACTION else failure)
    items = _split_top_level(body)
    if items is None:
        return ActionsParse((), MALFORMED_ACTION, "nested or unbalanced brackets")
    items = [i for i in items if i]
    if not items:
        return ActionsParse((), NO_ACTIONS)
    if len(items) > max_actions:
        return ActionsParse((), TOO_LONG, f"{len(items)} actions > {max_actions}")
    actions = []
    for item in items:
        action, why = parse_action_item(item, known, kinds)
        if action is None:
            return ActionsParse((), why, keep_raw(item)[:200])
        actions.append(action)
    return ActionsParse(tuple(actions))
