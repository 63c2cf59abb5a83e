"""The planner-facing adapters: prompt → client → parse → ground, and their offline versions.

* :class:`LLMLocationPredictor` and :class:`LLMRepairPlanner` implement the protocols of
  :mod:`epog_cli.planning.interfaces` with a generative model.
* :class:`OfflineLocationPredictor` (ProcTHOR placement statistics) and :class:`RuleRepairPlanner`
  (the rule set of :mod:`epog_cli.planning.rules`) serve ``llm=offline``;
  :class:`UninformedLocationPredictor` (nearest unexplored first) serves ``llm=uninformed``.
* :class:`LLMActionPlanner` serves the LLM-only baselines (``offline`` cannot).
* :func:`make_agents` is the runner's factory.
"""

from __future__ import annotations

from typing import Callable, Sequence, TypeVar

from epog_cli.llm.backends import needs_generative_model
from epog_cli.llm.client import Completion, LLMClient
from epog_cli.llm.local import PROVIDER as LOCAL_PROVIDER
from epog_cli.llm.parsing import NEXT_ACTIONS, NO_OPTIONS, REPAIR_ACTIONS, keep_raw, parse_action_list, parse_choice
from epog_cli.llm.priors import rank_nearest, rank_receptacles, rank_rooms
from epog_cli.llm.prompts import (NextActionContext, Prompt, render_next_action_prompt, render_receptacle_prompt,
                                  render_repair_prompt, render_room_prompt)
from epog_cli.llm.settings import LLMSettings, is_generative
from epog_cli.planning.interfaces import (LocationPredictor, PlaceOption, Prediction, RepairContext,
                                          RepairPlanner, RepairProposal, Usage)
from epog_cli.planning.primitives import MotionException
from epog_cli.registry import Registry

T = TypeVar("T")


def _ask(client: LLMClient, prompt: Prompt, purpose: str, parse: Callable[[Completion], T],
         usable: Callable[[T], bool]) -> tuple[Completion, T]:
    """Return the completion of one prompt and its parse, parsed once: ``usable(parsed)`` tells
    the cache whether a fresh answer parsed (a cached one is parsed here). A call that got no
    answer raises LLMCallError: the episode ends with ``llm_error`` (never a default guess under
    the model's name)."""
    fresh: list[tuple[Completion, T]] = []

    def accept(done: Completion) -> bool:
        fresh.append((done, parse(done)))
        return usable(fresh[-1][1])

    done = client.complete(list(prompt.messages), schema=prompt.schema, purpose=purpose,
                           prompt_version=prompt.version, accept=accept)
    if fresh and fresh[-1][0] is done:
        return done, fresh[-1][1]
    return done, parse(done)


def _reject(usage: Usage, purpose: str, failure: str, raw: str) -> None:
    """Note an answer that could not be used: its failure class and its raw text (capped)."""
    usage.failures.append(f"{purpose}:{failure}")
    usage.rejected.append({"purpose": purpose, "failure": failure, "raw": keep_raw(raw)})


class LLMLocationPredictor:
    """Answers paper §IV-A's two prompts with a model; usage accumulates in ``client.usage``."""

    def __init__(self, client: LLMClient) -> None:
        self.client = client
        self.usage = client.usage

    def _choose(self, prompt: Prompt, key: str, options: Sequence[PlaceOption], excluded: frozenset[str]) -> Prediction:
        if not [o for o in options if o.id not in excluded]:
            return self._failed(key, "", NO_OPTIONS)
        done, got = _ask(self.client, prompt, key,
                         lambda d: parse_choice(d.text, key, options, excluded, truncated=d.truncated),
                         lambda g: g.node is not None)
        if got.node is None:
            return self._failed(key, done.text, got.failure or NO_OPTIONS)
        return Prediction(got.node, keep_raw(done.text), None)

    def _failed(self, purpose: str, raw: str, failure: str) -> Prediction:
        self.usage.failures.append(f"{purpose}:{failure}")
        return Prediction(None, keep_raw(raw), failure)

    def predict_room(self, category: str, rooms: Sequence[PlaceOption], excluded: frozenset[str]) -> Prediction:
        """Return the model's room for ``category`` grounded to one of ``rooms`` (not excluded)."""
        return self._choose(render_room_prompt(category, rooms, excluded), "room", rooms, excluded)

    def predict_receptacle(self, category: str, room: PlaceOption, receptacles: Sequence[PlaceOption],
                           excluded: frozenset[str]) -> Prediction:
        """Return the model's receptacle in ``room`` for ``category`` grounded to ``receptacles``."""
        return self._choose(render_receptacle_prompt(category, room, receptacles, excluded), "receptacle",
                            receptacles, excluded)


def context_ids(exception: MotionException, context: RepairContext) -> frozenset[str]:
    """Return the node ids a repair may mention: known nodes, parking, robot place, hand, exception."""
    ids = {n.id for n in context.known} | {n.parent for n in context.known if n.parent}
    ids |= {context.parking, context.robot_place, exception.action.obj, *exception.objects}
    if context.holding:
        ids.add(context.holding)
    if exception.action.target:
        ids.add(exception.action.target)
    return frozenset(ids)


def wants_structured(client: LLMClient) -> bool:
    """Return whether action lists are asked for as schema-constrained JSON: for the in-process
    model (also when replaying its recordings), whose small size needs the constraint."""
    return client.backend.provider == LOCAL_PROVIDER


class LLMRepairPlanner:
    """The local planner's model (paper Fig. 5): exception → corrective actions over known ids.

    ``structured`` (default: :func:`wants_structured`) asks for JSON constrained to the grammar.
    ``check_first`` (``method.repair=llm_checked``): the local planner tries each answer in the
    robot's model world before executing it (``planning.local``); without it (``method.repair=llm``)
    answers are executed as given, as the paper's LLMPlanner does. Either way a failure is the next
    ask's feedback (``takes_feedback``).
    """

    takes_feedback = True

    def __init__(self, client: LLMClient, structured: bool | None = None, check_first: bool = False) -> None:
        self.client = client
        self.usage = client.usage
        self.structured = wants_structured(client) if structured is None else structured
        self.check_first = check_first
        self.name = "llm_checked" if check_first else "llm"

    def repair(self, exception: MotionException, context: RepairContext) -> RepairProposal:
        """Return the model's corrective actions, or no actions with a classified failure."""
        ids = context_ids(exception, context)
        prompt = render_repair_prompt(exception, context, structured_ids=sorted(ids) if self.structured else None)
        done, got = _ask(self.client, prompt, "repair",
                         lambda d: parse_action_list(d.text, ids, kinds=REPAIR_ACTIONS, truncated=d.truncated),
                         lambda g: not g.failure)
        if got.failure:
            _reject(self.usage, "repair", got.failure, done.text)
        return RepairProposal(got.actions, keep_raw(done.text), got.failure)


class LLMActionPlanner:
    """The LLM-only baselines' planner: scene text and feedback → next actions (Walk allowed)."""

    def __init__(self, client: LLMClient, structured: bool | None = None) -> None:
        self.client = client
        self.usage = client.usage
        self.structured = wants_structured(client) if structured is None else structured

    def next_actions(self, ctx: NextActionContext) -> RepairProposal:
        """Return the model's next actions over ids in ``ctx``, or none with a classified failure."""
        known = {n.id for n in ctx.known} | {n.parent for n in ctx.known if n.parent} | {ctx.robot_place}
        if ctx.holding:
            known.add(ctx.holding)
        prompt = render_next_action_prompt(ctx, structured_ids=sorted(known) if self.structured else None)
        done, got = _ask(self.client, prompt, "next_action",
                         lambda d: parse_action_list(d.text, frozenset(known), kinds=NEXT_ACTIONS,
                                                     truncated=d.truncated),
                         lambda g: not g.failure)
        if got.failure:
            _reject(self.usage, "next_action", got.failure, done.text)
        return RepairProposal(got.actions, keep_raw(done.text), got.failure)


class OfflineLocationPredictor:
    """Locations from ProcTHOR's placement statistics (no generative model, no calls)."""

    def __init__(self, usage: Usage | None = None) -> None:
        self.usage = usage if usage is not None else Usage()

    @staticmethod
    def _best(ranked: list) -> Prediction:
        if not ranked:
            return Prediction(None, "", NO_OPTIONS)
        best = ranked[0]
        return Prediction(best.option.id, f"offline prior: {best.reason}", None)

    def predict_room(self, category: str, rooms: Sequence[PlaceOption], excluded: frozenset[str]) -> Prediction:
        """Return the room ProcTHOR most often places ``category`` in (ties: offered order)."""
        return self._best(rank_rooms(category, rooms, excluded))

    def predict_receptacle(self, category: str, room: PlaceOption, receptacles: Sequence[PlaceOption],
                           excluded: frozenset[str]) -> Prediction:
        """Return the receptacle type with the highest rate of ``category`` in ProcTHOR."""
        return self._best(rank_receptacles(category, receptacles, excluded))


class UninformedLocationPredictor:
    """``llm=uninformed``: the nearest unexplored room, then the nearest receptacle in it, from
    where the robot stands (no calls, no statistics) — the lower bound a commonsense prior must beat.

    :meth:`situate` gives it the robot's position and the travel distances; unsituated it keeps
    the order the options are offered in.
    """

    def __init__(self, usage: Usage | None = None) -> None:
        self.usage = usage if usage is not None else Usage()
        self._here: Callable[[], str] | None = None
        self._dist: Callable[[str, str], float] | None = None

    def situate(self, here: Callable[[], str], dist: Callable[[str, str], float]) -> None:
        """Tell the predictor where the robot is (``here()``) and how far places are (``dist``)."""
        self._here, self._dist = here, dist

    def _rank(self, options: Sequence[PlaceOption], excluded: frozenset[str]) -> Prediction:
        here = self._here() if self._here is not None else None
        ranked = rank_nearest(options, excluded, here, self._dist)
        if not ranked:
            return Prediction(None, "", NO_OPTIONS)
        return Prediction(ranked[0].option.id, f"uninformed: {ranked[0].reason}", None)

    def predict_room(self, category: str, rooms: Sequence[PlaceOption], excluded: frozenset[str]) -> Prediction:
        """Return the nearest room not yet excluded for ``category`` (whatever the category)."""
        return self._rank(rooms, excluded)

    def predict_receptacle(self, category: str, room: PlaceOption, receptacles: Sequence[PlaceOption],
                           excluded: frozenset[str]) -> Prediction:
        """Return the receptacle of ``room`` nearest to the robot, not yet excluded."""
        return self._rank(receptacles, excluded)


class RuleRepairPlanner:
    """Repairs from the rule set of DESIGN §8 (:func:`epog_cli.planning.rules.rule_repair`)."""

    name = "rules"

    def __init__(self, usage: Usage | None = None) -> None:
        self.usage = usage if usage is not None else Usage()

    def repair(self, exception: MotionException, context: RepairContext) -> RepairProposal:
        """Return the rule set's corrective actions for ``exception``."""
        from epog_cli.planning.rules import rule_repair  # owned by the planning layer

        return rule_repair(exception, context)


REPAIRS = ("auto", "llm", "llm_checked", "search", "rules")


def make_agents(settings: LLMSettings, repair: str = "auto",
                **client_kwargs) -> tuple[LocationPredictor, RepairPlanner, Usage]:
    """Return (location predictor, repair planner, shared usage counters) for ``settings``.

    ``repair`` picks the local planner (``method.repair``): ``llm`` — the model, its answers executed
    as given (the paper's LLMPlanner); ``llm_checked`` — the model, each answer tried in the robot's
    model world first; ``search`` — the bounded search checked in the model world
    (:mod:`epog_cli.planning.repair_search`); ``rules`` — the Exp.+PoG rule set; ``auto`` — ``llm``
    with a generative model, else ``search``. How often each is asked per exception is the local
    planner's (``method.repair_asks``, :mod:`epog_cli.planning.local`).
    ``client_kwargs`` go to :class:`LLMClient` (``backend``, ``cache``, ``sleep``, ``check``).
    UserError for an unknown ``repair`` or ``repair=llm``/``llm_checked`` without a model.
    """
    from epog_cli.errors import UserError
    from epog_cli.planning.repair_search import SearchRepairer

    if repair not in REPAIRS:
        raise UserError(f"method.repair={repair}", "is not a local planner", f"use one of: {', '.join(REPAIRS)}")
    generative = is_generative(settings.backend) or "backend" in client_kwargs
    if repair in ("llm", "llm_checked") and not generative:
        raise UserError(f"method.repair={repair}", f"needs a generative model, and llm={settings.backend} has none",
                        "use method.repair=search (or llm=litellm llm.model=PROVIDER/MODEL)")
    if not generative:
        usage = Usage()
        predictor = UninformedLocationPredictor(usage) if settings.backend == "uninformed" \
            else OfflineLocationPredictor(usage)
        client = None
    else:
        client = LLMClient(settings, **client_kwargs)
        usage = client.usage
        predictor = LLMLocationPredictor(client)
    if repair == "rules":
        return predictor, RuleRepairPlanner(usage), usage
    if repair == "search" or client is None:
        return predictor, SearchRepairer(usage=usage), usage
    return predictor, LLMRepairPlanner(client, check_first=repair == "llm_checked"), usage


def make_action_planner(settings: LLMSettings, **client_kwargs) -> LLMActionPlanner:
    """Return the next-action planner of the LLM-only baselines; ``llm=offline`` → UserError."""
    if not is_generative(settings.backend):
        raise needs_generative_model("method llm")
    return LLMActionPlanner(LLMClient(settings, **client_kwargs))


#: Belief predictors for ``llm.predictor=NAME`` (default: the llm backend's own — the ProcTHOR
#: priors offline, the model's answers otherwise); installed plug-ins are offered beside them
#: (:mod:`epog_cli.plugins`). A plug-in's factory is called as ``factory(llm, usage)``.
PREDICTORS: Registry = Registry("predictor", "llm.predictor")
PREDICTORS.register("priors", OfflineLocationPredictor)
PREDICTORS.register("llm", LLMLocationPredictor)
PREDICTORS.register("uninformed", UninformedLocationPredictor)


def make_predictor(name: str, llm: LLMClient | None, usage: Usage) -> LocationPredictor:
    """Return the predictor ``llm.predictor=name`` selects; ``llm`` is the LLM client (``None``
    offline), ``usage`` the episode's counters. UserError for ``llm`` without a model."""
    from epog_cli.errors import UserError

    factory = PREDICTORS.get(name)
    if name in ("priors", "uninformed"):
        return factory(usage)
    if name == "llm":
        if llm is None:
            raise UserError("llm.predictor=llm", "needs a generative model, and llm=offline has none",
                            "use llm=local or llm=litellm llm.model=PROVIDER/MODEL, or llm.predictor=priors")
        return factory(llm)
    return factory(llm, usage)
