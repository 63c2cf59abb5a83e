"""Rule-based exception handling (DESIGN.md §8; used by ``explore_pog``, ``oracle`` and the
offline backend's repairs).

* inaccessible (a closed container c): Open(c), retry the failed action, Close(c);
* blocked / collision / unstable (an offending object o = ``exception.objects[0]``) that can be
  picked up: if the hand holds h, park it first (Place(h, parking)); Pick(o, its parent),
  Place(o, parking); pick h back from the parking place; retry the failed action — the shape of
  the paper's Fig. 5 example;
* the same with an o that cannot be picked up (a Microwave, a CoffeeMachine, a Television, a lamp;
  by its category, as the importer decides) is never answered with Pick(o). The executor has
  already tried every approach pose and every free spot, so what is left is another instance: a
  failed Place on a piece of furniture goes to another known piece of the same category (in the
  same room first, then by id). Otherwise the rules give up (``failure="not_pickupable"``), so
  the episode ends with the true reason instead of an invalid action.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from epog_cli.planning.interfaces import KnownNode, RepairContext, RepairProposal, Usage
from epog_cli.planning.primitives import Action, MotionException
from epog_cli.scene.assets import category_pickupable

PARKING = "ParkingArea"


def rule_repair(exc: MotionException, ctx: RepairContext) -> RepairProposal:
    """Return the rule set's corrective actions for ``exc``; a proposal with ``failure`` set
    (``no_object``, ``unknown_object``, ``not_pickupable``) when the rules cannot apply."""
    if not exc.objects:
        return RepairProposal((), raw="", failure="no_object")
    o, failed = exc.objects[0], exc.action
    if exc.type == "inaccessible":
        retry = (Action("Open", o), failed, Action("Close", o))
        return RepairProposal(retry, raw=_text(retry))
    known = {k.id: k for k in ctx.known}
    if o not in known or known[o].parent is None or o == ctx.holding:
        return RepairProposal((), raw="", failure="unknown_object")
    if category_pickupable(known[o].category) is False:
        return _another_instance(failed, known)
    acts: list[Action] = []
    h = ctx.holding
    if h is not None:
        acts.append(Action("Place", h, ctx.parking))
    acts += [Action("Pick", o, known[o].parent), Action("Place", o, ctx.parking)]
    if h is not None:
        acts.append(Action("Pick", h, ctx.parking))
    acts.append(failed)
    return RepairProposal(tuple(acts), raw=_text(acts))


def _another_instance(failed: Action, known: dict[str, KnownNode]) -> RepairProposal:
    """Return Place(x, another known node of the target's category) for a failed Place on a piece
    of furniture (a category that cannot be picked up), else a ``not_pickupable`` failure."""
    y = known.get(failed.target or "")
    if failed.kind != "Place" or y is None or category_pickupable(y.category) is not False:
        return RepairProposal((), raw="", failure="not_pickupable")
    others = [k for k in known.values() if k.category == y.category and k.id != y.id
              and k.category != PARKING and k.open is not False]
    if not others:
        return RepairProposal((), raw="", failure="not_pickupable")
    best = min(others, key=lambda k: (k.parent != y.parent, k.id))  # the same room first
    acts = (Action("Place", failed.obj, best.id),)
    return RepairProposal(acts, raw=_text(acts))


def _text(acts) -> str:
    return "[" + ", ".join(str(a) for a in acts) + "]"


@dataclass
class RuleRepairer:
    """A :class:`~epog_cli.planning.interfaces.RepairPlanner` answering with :func:`rule_repair`."""

    usage: Usage = field(default_factory=Usage)
    name: str = "rules"

    def repair(self, exception: MotionException, context: RepairContext) -> RepairProposal:
        """Return :func:`rule_repair`'s proposal (no model call is counted)."""
        return rule_repair(exception, context)
