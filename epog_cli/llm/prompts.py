"""Versioned prompt templates (``llm/prompts/<name>_v<N>.txt``) and their rendering (pure).

A template has a ``### system`` and a ``### user`` section and ``$name`` placeholders
(:class:`string.Template`, so JSON braces need no escaping). Identity is carried by node ids;
every id and category is checked against the safe-label alphabet before it reaches a prompt.
The version (the file's stem, e.g. ``repair_v2``) is part of the response-cache key.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from string import Template
from typing import Sequence

from epog_cli.planning.interfaces import KnownNode, PlaceOption, RepairContext
from epog_cli.planning.primitives import MotionException
from epog_cli.scene.labels import is_safe_category, is_safe_id

ROOM_PROMPT = "room_v2"
RECEPTACLE_PROMPT = "receptacle_v2"
REPAIR_PROMPT = "repair_v2"
NEXT_ACTION_PROMPT = "next_action_v1"
REPAIR_JSON_PROMPT = "repair_json_v2"            # for schema-constrained backends (llm=local)
NEXT_ACTION_JSON_PROMPT = "next_action_json_v1"
MAX_SCHEMA_IDS = 200
MAX_FEEDBACK_LINES = 20
MAX_LINE_CHARS = 300
_OMIT = "\x00"  # a placeholder rendered as this drops its whole line


@dataclass(frozen=True)
class PromptTemplate:
    """A loaded template: its name (= version) and the two sections."""

    name: str
    system: str
    user: str


@dataclass(frozen=True)
class Prompt:
    """A rendered prompt: chat messages, the template version and the answer's JSON schema."""

    messages: tuple[dict[str, str], ...]
    version: str
    schema: dict | None = None


@dataclass(frozen=True)
class NextActionContext:
    """What the LLM-only baselines are told: goal relations ``(child, relation, parent)``, the
    known nodes, the robot's place and hand, and feedback lines from earlier attempts."""

    goal: tuple[tuple[str, str, str], ...]
    known: tuple[KnownNode, ...]
    robot_place: str
    holding: str | None = None
    feedback: tuple[str, ...] = ()


@lru_cache(maxsize=None)
def load_template(name: str) -> PromptTemplate:
    """Return the template ``llm/prompts/<name>.txt`` split into its sections."""
    text = resources.files("epog_cli.llm").joinpath("prompts", f"{name}.txt").read_text(encoding="utf-8")
    if not text.startswith("### system\n") or "\n### user\n" not in text:
        raise ValueError(f"prompt template {name}: needs '### system' then '### user' sections")
    system, user = text[len("### system\n"):].split("\n### user\n", 1)
    return PromptTemplate(name, system.strip(), user.strip())


def _id(text: str | None) -> str:
    if not is_safe_id(text):
        raise ValueError(f"unsafe node id cannot enter a prompt: {str(text)[:80]!r}")
    return text  # type: ignore[return-value]


def _cat(text: str) -> str:
    if not is_safe_category(text):
        raise ValueError(f"unsafe category cannot enter a prompt: {str(text)[:80]!r}")
    return text


def with_article(category: str) -> str:
    """Return ``category`` with its indefinite article: ``an Apple``, ``a Fork`` (by the first
    letter: a vowel takes ``an``)."""
    return f"{'an' if category[:1].upper() in 'AEIOU' else 'a'} {category}"


def _line(text: str) -> str:
    """Return one feedback/history line made single-line and bounded."""
    flat = " ".join(str(text).split())
    return flat if len(flat) <= MAX_LINE_CHARS else flat[:MAX_LINE_CHARS] + "..."


def _messages(template: PromptTemplate, **values: str) -> tuple[dict[str, str], ...]:
    system = Template(template.system).substitute(values)
    user = Template(template.user).substitute(values)
    user = "\n".join(line for line in user.split("\n") if line.strip() != _OMIT)
    return ({"role": "system", "content": system}, {"role": "user", "content": user})


def _options(options: Sequence[PlaceOption]) -> str:
    return "\n".join(f"- {_id(o.id)}: {_cat(o.category)}" for o in options)


def _excluded_line(excluded: Sequence[str], what: str) -> str:
    ids = sorted(_id(e) for e in excluded)
    return f"Already searched without finding it (do not choose these): {', '.join(ids)}" if ids else _OMIT


def choice_schema(key: str, options: Sequence[PlaceOption]) -> dict:
    """Return the JSON schema of ``{"<key>": one of the option ids}``."""
    return {"type": "object", "properties": {key: {"type": "string", "enum": [o.id for o in options]}},
            "required": [key], "additionalProperties": False}


def action_list_schema(ids: Sequence[str], kinds: Sequence[str]) -> dict:
    """Return the JSON schema of ``{"analysis": str, "actions": [action strings]}`` whose items
    match the action grammar over ``ids`` (a regex alternation over the first MAX_SCHEMA_IDS of
    them, sorted: a longer context keeps the rest out of constrained answers)."""
    alt = "(" + "|".join(re.escape(_id(i)) for i in sorted(ids)[:MAX_SCHEMA_IDS]) + ")"
    two = [k for k in kinds if k in ("Pick", "Place")]
    one = [k for k in kinds if k not in ("Pick", "Place")]
    forms = [f"({'|'.join(two)})\\({alt}, {alt}\\)"] if two else []
    forms += [f"({'|'.join(one)})\\({alt}\\)"] if one else []
    return {"type": "object", "additionalProperties": False, "required": ["analysis", "actions"],
            "properties": {"analysis": {"type": "string", "maxLength": 200},
                           "actions": {"type": "array", "minItems": 1, "maxItems": 8,
                                       "items": {"type": "string", "pattern": "^(" + "|".join(forms) + ")$"}}}}


def render_room_prompt(category: str, rooms: Sequence[PlaceOption], excluded: frozenset[str]) -> Prompt:
    """Return the room question (paper §IV-A prompt 1) over the rooms not in ``excluded``."""
    allowed = [r for r in rooms if r.id not in excluded]
    t = load_template(ROOM_PROMPT)
    msgs = _messages(t, category=_cat(category), a_category=with_article(_cat(category)), rooms=_options(rooms),
                     excluded_line=_excluded_line([r.id for r in rooms if r.id in excluded], "rooms"))
    return Prompt(msgs, t.name, choice_schema("room", allowed))


def render_receptacle_prompt(category: str, room: PlaceOption, receptacles: Sequence[PlaceOption],
                             excluded: frozenset[str]) -> Prompt:
    """Return the receptacle question (paper §IV-A prompt 2) for ``room``."""
    allowed = [r for r in receptacles if r.id not in excluded]
    t = load_template(RECEPTACLE_PROMPT)
    msgs = _messages(t, category=_cat(category), a_category=with_article(_cat(category)), room_id=_id(room.id),
                     room_category=_cat(room.category),
                     receptacles=_options(receptacles),
                     excluded_line=_excluded_line([r.id for r in receptacles if r.id in excluded], "receptacles"))
    return Prompt(msgs, t.name, choice_schema("receptacle", allowed))


def _known_lines(known: Sequence[KnownNode]) -> str:
    lines = []
    for n in known:
        where = f", {n.relation or 'on'} {_id(n.parent)}" if n.parent else ""
        state = "" if n.open is None else (" (open)" if n.open else " (closed)")
        lines.append(f"- {_id(n.id)}: {_cat(n.category)}{where}{state}")
    return "\n".join(lines) if lines else "- (none)"


def _hand(holding: str | None) -> str:
    return f"holding {_id(holding)}" if holding else "empty"


def render_repair_prompt(exception: MotionException, context: RepairContext, *,
                         structured_ids: Sequence[str] | None = None) -> Prompt:
    """Return the paper's Fig. 5 repair prompt for ``exception`` (free text ending in a list).

    With ``structured_ids`` the answer is asked for as JSON constrained by
    :func:`action_list_schema` over those ids (for backends that enforce a schema).
    """
    for i in exception.objects + (exception.action.obj, exception.action.target or exception.action.obj):
        _id(i)
    history = [_line(h) for h in context.history[-MAX_FEEDBACK_LINES:]]
    findings = [_line(f) for f in context.findings[-MAX_FEEDBACK_LINES:]]
    t = load_template(REPAIR_PROMPT if structured_ids is None else REPAIR_JSON_PROMPT)
    msgs = _messages(
        t, known=_known_lines(context.known), robot_place=_id(context.robot_place), hand=_hand(context.holding),
        history_line=("The last actions executed, oldest first: " + " | ".join(history)) if history else _OMIT,
        findings_line=("Your earlier answers to this exception did not clear it: " + " | ".join(findings))
        if findings else _OMIT,
        failure_action=str(exception.action), exception=exception.sentence(), parking=_id(context.parking))
    schema = None if structured_ids is None else action_list_schema(structured_ids, ("Pick", "Place", "Open", "Close"))
    return Prompt(msgs, t.name, schema)


def render_next_action_prompt(ctx: NextActionContext, *, structured_ids: Sequence[str] | None = None) -> Prompt:
    """Return the LLM-only baselines' next-actions prompt for ``ctx`` (JSON-constrained over
    ``structured_ids`` when given)."""
    goal = "\n".join(f"- {_id(c)} {rel if rel in ('on', 'in') else 'on'} {_id(p)}" for c, rel, p in ctx.goal)
    feedback = [_line(f) for f in ctx.feedback[-MAX_FEEDBACK_LINES:]]
    t = load_template(NEXT_ACTION_PROMPT if structured_ids is None else NEXT_ACTION_JSON_PROMPT)
    msgs = _messages(t, goal=goal or "- (nothing)", scene=_known_lines(ctx.known), robot_place=_id(ctx.robot_place),
                     hand=_hand(ctx.holding), feedback="\n".join(f"- {f}" for f in feedback) or "- (none yet)")
    schema = None if structured_ids is None else action_list_schema(
        structured_ids, ("Walk", "Pick", "Place", "Open", "Close"))
    return Prompt(msgs, t.name, schema)
