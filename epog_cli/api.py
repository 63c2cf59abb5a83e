"""The epog plug-in API (docs/plugins.md): everything a plug-in imports, in one module.

A plug-in targets a version of this API (``epog_api = "1.0"`` on the class its entry point
names). :data:`API_VERSION` is ``MAJOR.MINOR``: a plug-in runs when its major version equals
ours and its minor is not newer; a change that breaks plug-ins bumps the major version, one
that only adds (a new field with a default, a new optional capability) bumps the minor.
1.1 added :func:`is_out_of_reach` (does a rejection say the object is out of the arm's reach?)
and ``EpisodeContext.reach`` (handed to methods that read the true scene).

**A method** (entry-point group ``epog.methods``) is a class with ``epog_api``,
``needs_generative_model`` (optional, default ``False``; ``needs_true_scene`` is refused: only
the built-in oracle reads the truth), ``config`` (optional defaults of the
``method`` config group; its own knobs under ``params``) and ``run(ctx: EpisodeContext) ->
Result``. It receives, in the :class:`EpisodeContext`:

* ``knowledge`` — the initial :class:`Scene`: house, rooms and receptacles, no objects;
* ``task`` — the :class:`Task`, goal relations over categories (:class:`GoalRelation`);
* ``env`` — an :class:`Environment` that executes :class:`Action` s and returns a
  :class:`StepResult` (an :class:`Observation`, a :class:`MotionException` or an invalid-action
  reason); it enforces the step budget and records what the method did. It has no goal check:
  the method decides from its own observations when it is done, and the benchmark asks the true
  world (:class:`GoalCheck`, the referee's capability) once, after ``run``;
* ``dist(a, b)`` — walking distance in metres between two places;
* ``predictor`` / ``repairer`` — the belief predictor and the local (repair) planner of the
  configured ``llm=`` (the model's, or the offline ones); ``llm`` — the :class:`LLMClient`
  (``None`` with ``llm=offline``); ``usage`` — their counters;
* ``budget`` — the episode's :class:`Budget`; ``method_cfg`` — the composed ``method`` group;
  ``seed``.

It returns a :class:`Result`: why it stopped short of the goal (``None`` if it thinks it is
done), its replans, repairs and predictions. Success, actions, exceptions, travel distance,
explored nodes and planner time are measured by the benchmark, not reported by the plug-in.

**An LLM backend** (``epog.llm_backends``) is a class built from :class:`LLMSettings` with the
:class:`Backend` attributes and methods (``check()``, ``call(Request) -> RawResponse``);
``llm=NAME`` selects it; retries, caching and usage stay the benchmark's.

**A belief predictor** (``epog.predictors``) is a class built as ``Predictor(llm, usage)``
implementing :class:`LocationPredictor`; ``llm.predictor=NAME`` selects it.
"""

from __future__ import annotations

from typing import Any, Mapping, Protocol, Sequence, runtime_checkable

from epog_cli.llm.backends import Backend, RawResponse, Request
from epog_cli.llm.settings import LLMSettings
from epog_cli.methods.base import Budget, EpisodeContext, Result
from epog_cli.planning.interfaces import (Environment, GoalCheck, KnownNode, LocationPredictor, PlaceOption,
                                          Prediction, RepairContext, RepairPlanner, RepairProposal, Usage)
from epog_cli.planning.loop import EpisodeOutcome
from epog_cli.planning.primitives import (ACTION_KINDS, Action, MotionException, Observation, SeenNode,
                                          StepResult, is_out_of_reach, parse_action)
from epog_cli.scene.model import Node, Scene
from epog_cli.scene.tasks import GoalRelation, Task
from epog_cli.vocabulary import EXCEPTION_TYPES, FAILURE_REASONS

#: The plug-in API this epog provides (MAJOR.MINOR).
API_VERSION = "1.1"


@runtime_checkable
class LLMClient(Protocol):
    """The client every model call goes through (cache, retries, timeouts, usage)."""

    usage: Usage

    def complete(self, messages: Sequence[Mapping[str, str]], *, schema: dict | None = None, purpose: str,
                 prompt_version: str = "") -> Any:
        """Return the answer (``.text``, ``.tokens_in``, ``.tokens_out``, ``.cached``...) to
        chat ``messages``; raises ``epog_cli.llm.client.LLMCallError`` past the retries."""
        ...


class MethodPlugin(Protocol):
    """What an ``epog.methods`` entry point names (a class; instantiated once per episode)."""

    epog_api: str
    needs_generative_model: bool

    def run(self, ctx: EpisodeContext) -> Result:
        """Play one episode through ``ctx.env``; return why it stopped and its own counters."""
        ...


class PredictorPlugin(Protocol):
    """What an ``epog.predictors`` entry point names: ``Predictor(llm, usage)`` is a
    :class:`LocationPredictor` (``llm`` is the :class:`LLMClient` or ``None`` offline)."""

    epog_api: str

    def __call__(self, llm: LLMClient | None, usage: Usage) -> LocationPredictor:
        """Return the predictor for one episode."""
        ...


class BackendPlugin(Protocol):
    """What an ``epog.llm_backends`` entry point names: ``Backend(settings)`` is a :class:`Backend`."""

    epog_api: str
    generative: bool
    cache_only: bool

    def __call__(self, settings: LLMSettings) -> Backend:
        """Return the backend for these settings."""
        ...


__all__ = [
    "API_VERSION", "ACTION_KINDS", "EXCEPTION_TYPES", "FAILURE_REASONS",
    "EpisodeContext", "Budget", "Result", "EpisodeOutcome",
    "Environment", "GoalCheck", "Action", "parse_action", "StepResult", "is_out_of_reach", "Observation", "SeenNode",
    "MotionException",
    "Scene", "Node", "Task", "GoalRelation",
    "LocationPredictor", "PlaceOption", "Prediction", "RepairPlanner", "RepairContext", "RepairProposal",
    "KnownNode", "Usage",
    "LLMClient", "LLMSettings", "Backend", "Request", "RawResponse",
    "MethodPlugin", "PredictorPlugin", "BackendPlugin",
]
