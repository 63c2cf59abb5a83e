"""Rule-based exception handling (DESIGN.md §8; used by ``explore_pog``, ``oracle`` and the
offline backend's repairs).

* inaccessible (a closed container c): Open(c), retry the failed action, Close(c);
* blocked / collision / unstable (an offending object o = ``exception.objects[0]``): if the hand
  holds h, park it first (Place(h, parking)); Pick(o, its parent), Place(o, parking); pick h
  back from the parking place; retry the failed action — the shape of the paper's Fig. 5 example.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from epog_cli.planning.interfaces import RepairContext, RepairProposal, Usage
from epog_cli.planning.primitives import Action, MotionException


def rule_repair(exc: MotionException, ctx: RepairContext) -> RepairProposal:
    """Return the rule set's corrective actions for ``exc``; a proposal with ``failure`` set
    (``no_object``, ``unknown_object``) when the rules cannot apply."""
    if not exc.objects:
        return RepairProposal((), raw="", failure="no_object")
    o, failed = exc.objects[0], exc.action
    if exc.type == "inaccessible":
        retry = (Action("Open", o), failed, Action("Close", o))
        return RepairProposal(retry, raw=_text(retry))
    parents = {k.id: k.parent for k in ctx.known}
    if parents.get(o) is None or o == ctx.holding:
        return RepairProposal((), raw="", failure="unknown_object")
    acts: list[Action] = []
    h = ctx.holding
    if h is not None:
        acts.append(Action("Place", h, ctx.parking))
    acts += [Action("Pick", o, parents[o]), Action("Place", o, ctx.parking)]
    if h is not None:
        acts.append(Action("Pick", h, ctx.parking))
    acts.append(failed)
    return RepairProposal(tuple(acts), raw=_text(acts))


def _text(acts) -> str:
    return "[" + ", ".join(str(a) for a in acts) + "]"


@dataclass
class RuleRepairer:
    """A :class:`~epog_cli.planning.interfaces.RepairPlanner` answering with :func:`rule_repair`."""

    usage: Usage = field(default_factory=Usage)

    def repair(self, exception: MotionException, context: RepairContext) -> RepairProposal:
        """Return :func:`rule_repair`'s proposal (no model call is counted)."""
        return rule_repair(exception, context)
