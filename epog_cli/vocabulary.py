"""The benchmark's fixed vocabulary, defined once: tasks, room types, methods, exception types,
record failure reasons (DESIGN.md §5, §7, §8, §9; the record schema's version is in
:mod:`epog_cli.versions`).

Every module that needs one of these names imports it from here; scripts that read records rely
on the strings, so they never change meaning. Pure data: no imports beyond the standard library.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Literal, get_args

#: The paper's five tasks (Table I), in the table's column order.
TASKS: tuple[str, ...] = ("breakfast", "bedroom_work", "movie_snack", "tea_relax", "bath")

#: The four room types of the paper's houses (the released protocol's filter names each once).
ROOM_TYPES: tuple[str, ...] = ("Kitchen", "LivingRoom", "Bedroom", "Bathroom")

#: The built-in methods (DESIGN.md §8); plug-ins add more through the methods registry.
METHODS: tuple[str, ...] = ("epog", "epog_dfs", "epog_prior", "epog_uninformed", "epog_rules", "llm",
                             "explore_llm", "explore_pog", "oracle")

#: Bound rows: EPoG with its location predictor fixed (method → the ``llm=`` backend it uses),
#: ProcTHOR's own statistics (upper bound) and nearest-first (lower bound).
PREDICTOR_BOUNDS = MappingProxyType({"epog_prior": "offline", "epog_uninformed": "uninformed"})

#: The paper's ablation (Table II) rows in the table's order, with EPoG's two bound rows after it,
#: plus the oracle: what ``ablation=paper`` runs and the order reports list methods in.
PAPER_METHODS: tuple[str, ...] = ("llm", "explore_llm", "explore_pog", "epog", "epog_prior", "epog_uninformed",
                                  "oracle")

#: How explored nodes (EN) are counted (``metrics.explored``; docs/protocol-variants.md): the
#: nodes the robot observed, or, as the authors' release counts them, every node of each room it
#: stood in, the contents of closed containers included.
ExploredCount = Literal["observed", "room"]
EXPLORED_COUNTS: tuple[str, ...] = get_args(ExploredCount)

#: How Exp. + PoG tours the house before planning (``method.tour``): every room and container,
#: or, as the release's exploration (EFS), until every task category is known, closing what it
#: opened.
Tour = Literal["full", "until_found"]
TOURS: tuple[str, ...] = get_args(Tour)

#: The category of the floor areas the executor adds for parking moved objects.
PARKING_CATEGORY = "ParkingArea"

#: The four motion exceptions (paper Fig. 4), as records name them (a type for checkers, and
#: its values).
ExceptionType = Literal["inaccessible", "blocked", "collision", "unstable"]
EXCEPTION_TYPES: tuple[str, ...] = get_args(ExceptionType)

#: ``failure_reason`` of a record (``None`` when the episode succeeded): a type, and each value →
#: what it means (a test holds the two to the same names).
FailureReason = Literal["object_not_found", "unresolved_exception", "repair_budget", "replan_budget", "attempt_limit",
                        "step_limit", "no_plan", "goal_not_reached", "invalid_action", "llm_error", "timeout",
                        "interrupted"]
FAILURE_REASONS = MappingProxyType({
    "object_not_found": "a task category has no usable instance in the house: none at all, none that can "
                        "be picked up, walked to or reached by the arm from any side of its place, or none "
                        "with room for its goal objects (furniture: known at once; small objects: after "
                        "covering the house); the record's missing_categories names them, its "
                        "invalid_actions the executor's sentence for an instance out of reach",
    "unresolved_exception": "a motion exception that the local planner could not repair",
    "repair_budget": "the episode's repair budget ran out",
    "replan_budget": "the global planner's replan budget ran out",
    "attempt_limit": "the LLM planner used up its failed attempts (20 in the paper)",
    "step_limit": "the episode's action budget ran out",
    "no_plan": "the ordering search found no valid order",
    "goal_not_reached": "the method stopped but the goal relations do not hold",
    "invalid_action": "the planner kept issuing actions the executor rejects as invalid",
    "llm_error": "the model could not be reached or answered unusably past the retries (not a result)",
    "timeout": "the episode's wall-clock bound ran out (not a result)",
    "interrupted": "the sweep was interrupted while the episode ran (not a result)",
})

#: Reasons that say nothing about the planner: a resumed sweep runs these cells again and
#: ``ablate`` exits non-zero when cells end this way (DESIGN.md §9).
NOT_RESULTS: frozenset[str] = frozenset({"llm_error", "timeout", "interrupted"})
