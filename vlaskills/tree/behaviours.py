"""py_trees behaviours over the skill table — the same implementation, non-blocking.

Each leaf runs one :data:`~vlaskills.skills.registry.SKILLS` entry through
:func:`vlaskills.serving.execute`, exactly as the CLI, MCP and ROS faces do; it
only builds the skill's arguments from its own fields and the blackboard, and
writes the outcome back. Lifecycle (py_trees' contract, kept strictly):

- ``__init__`` only records configuration, so a tree can be drawn offline;
- ``setup(perception=...)`` takes the perception runtime and loads the models
  this leaf needs (raises on a broken install);
- ``initialise()`` submits the skill to a worker thread;
- ``update()`` only polls: RUNNING while the work is in flight, then SUCCESS
  with outputs written to the blackboard, or FAILURE with the structured
  :class:`SkillFailure` written to ``failure``;
- ``terminate(INVALID)`` (an interrupt) cancels the work at its next stage.

A leaf with no ``query`` of its own reads the blackboard's. verify_object,
localize_pose and propose_grasp without a ``query`` of their own act on the
blackboard's ``target`` when there is one (the skill gets it in an
``ObjectContext``), so a tree's steps agree on the object its find chose (a
relaxed retry's included); without a target they find the query themselves.

Blackboard keys live in a per-tree namespace (``/<namespace>/...``) so two
trees never share state by accident:

======================  =====  ===========================================
key                     who    value
======================  =====  ===========================================
``frame``               read   :class:`Frame` — the camera frame to use
``query``               read   str — what to find (when a leaf has none)
``target``              both   :class:`FoundObject` — FindObject's choice,
                               read by the leaves after it
``find_result``         write  :class:`FindResult` — FindObject, GroundQuery
``verification``        write  :class:`Verification` — VerifyObject
``localization``        write  :class:`Localization` — LocalizePose
``grasp``               write  :class:`GraspPlan` — ProposeGrasp (target,
                               pose, grasp, base-frame twins: the
                               propose_grasp skill's result)
``failure``             write  :class:`SkillFailure` — the last failing leaf
======================  =====  ===========================================
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import replace
from typing import Any, ClassVar

import py_trees
from py_trees.common import Access, Status

from ..config import override_config
from ..failures import BackendError, SkillFailure
from ..runtime import Perception
from ..serving import execute
from ..skills.registry import GraspPlan, ObjectContext, Outcome, VerifiedObject
from ..skills.results import FindResult, FoundObject
from ..skills.verify_object import object_description
from ..timing import RunContext

__all__ = [
    "FindObject",
    "GroundQuery",
    "LocalizePose",
    "ProposeGrasp",
    "SkillBehaviour",
    "VerifyObject",
]

# one small pool for every tree: inference is CPU bound, more threads only contend
_POOL = ThreadPoolExecutor(max_workers=2, thread_name_prefix="vlaskills-skill")


class SkillBehaviour(py_trees.behaviour.Behaviour):
    """Runs the skill table's ``skill`` off the tick thread and polls it.

    Subclasses name their ``skill``, declare ``reads``/``optional_reads``/``writes``
    (blackboard keys) and say how the blackboard makes the skill's arguments
    (:meth:`arguments`) and which keys its result fills (:meth:`outputs`).
    ``fields`` are the leaf's own arguments (a YAML spec's keys besides ``name``
    and ``overrides``: the skill's argument dataclass fields).
    """

    skill: ClassVar[str] = ""
    reads: tuple[str, ...] = ("frame",)
    writes: tuple[str, ...] = ()
    optional_reads: tuple[str, ...] = ()

    def __init__(
        self, name: str, namespace: str, overrides: Sequence[str] = (), **fields: Any
    ) -> None:
        super().__init__(name)
        self.namespace = namespace
        self.overrides = tuple(overrides)  # config `key=value`s for this leaf only
        self.fields = fields
        self.board = self.attach_blackboard_client(name=name, namespace=namespace)
        for key in self.reads:
            self.board.register_key(key=key, access=Access.READ)
        for key in self.optional_reads:
            self.board.register_key(key=key, access=Access.READ)
        for key in (*self.writes, "failure"):
            self.board.register_key(key=key, access=Access.WRITE)
        self.perception: Perception | None = None
        self._future: Future[Any] | None = None
        self._cancel = threading.Event()
        self._wake: threading.Event | None = None
        self.feedback_message = "not started"

    def setup(self, **kwargs: Any) -> None:
        perception = kwargs.get("perception")
        if not isinstance(perception, Perception):
            raise BackendError(f"{self.name}: setup() needs perception=<vlaskills.Perception>")
        if self.overrides:
            perception = perception.derive(override_config(perception.config, self.overrides))
        self.perception = perception
        self._wake = kwargs.get("wake")  # the runner's "work finished" event
        self.load(perception)
        self.feedback_message = "ready"

    def load(self, perception: Perception) -> None:
        """Load the backends this leaf uses (models) before the first tick."""
        perception.detector.load()

    def initialise(self) -> None:
        if self.perception is None:
            raise BackendError(f"{self.name}: tick before setup()")
        self._cancel = threading.Event()
        inputs = {key: getattr(self.board, key) for key in self.reads}
        for key in self.optional_reads:
            inputs[key] = self.board.get(key) if self.board.exists(key) else None
        self._future = _POOL.submit(self._run, self.perception, inputs, self._cancel)
        if self._wake is not None:
            wake = self._wake
            self._future.add_done_callback(lambda _: wake.set())
        self.feedback_message = "running"

    def _run(
        self, perception: Perception, inputs: dict[str, Any], cancel: threading.Event
    ) -> dict[str, Any] | SkillFailure:
        """The worker's part: the skill through the serving layer (every error a failure)."""
        target = self.given(inputs)
        context = RunContext(cancel) if target is None else ObjectContext(target, cancel)
        outcome = execute(self.skill, perception, inputs["frame"], self.arguments(inputs), context)
        return outcome if isinstance(outcome, SkillFailure) else self.outputs(outcome)

    def query(self, inputs: dict[str, Any]) -> str:
        """The leaf's own query, else the blackboard's ("" when neither: the skill says so)."""
        return str(self.fields.get("query") or inputs.get("query") or "")

    def given(self, inputs: dict[str, Any]) -> FoundObject | None:
        """The object the skill acts on instead of finding one (None: it finds its query)."""
        return None

    def arguments(self, inputs: dict[str, Any]) -> dict[str, Any]:
        """The skill's arguments: the leaf's fields, its query from the blackboard."""
        return {**self.fields, "query": self.query(inputs)}

    def outputs(self, outcome: Outcome) -> dict[str, Any]:
        raise NotImplementedError

    def update(self) -> Status:
        future = self._future
        if future is None:
            self.feedback_message = "not initialised"
            return Status.INVALID
        if not future.done():
            self.feedback_message = "running"
            return Status.RUNNING
        error = future.exception()
        outcome = (
            BackendError(f"{self.name}: {type(error).__name__}: {error}").to_failure()
            if error is not None
            else future.result()
        )
        if isinstance(outcome, SkillFailure):
            # the root reports this leaf's failure, so say which leaf it was
            self.board.failure = replace(outcome, evidence={**outcome.evidence, "leaf": self.name})
            self.feedback_message = f"{outcome.code}: {outcome.message}"
            return Status.FAILURE
        for key, value in outcome.items():
            setattr(self.board, key, value)
        self.feedback_message = self.describe(outcome)
        return Status.SUCCESS

    def describe(self, outputs: dict[str, Any]) -> str:
        return "done"

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID and self._future is not None and not self._future.done():
            self._cancel.set()  # the skill stops at its next stage boundary
            self.feedback_message = "cancelled"
        self._future = None if new_status == Status.INVALID else self._future


class _OnTarget(SkillBehaviour):
    """A leaf that acts on the blackboard's ``target`` unless it names its own query."""

    optional_reads = ("query", "target")

    def given(self, inputs: dict[str, Any]) -> FoundObject | None:
        return None if self.fields.get("query") else inputs.get("target")

    def query(self, inputs: dict[str, Any]) -> str:
        target = self.given(inputs)
        return super().query(inputs) or ("" if target is None else target.query)


class FindObject(SkillBehaviour):
    """Find ``query`` (or the blackboard's ``query``); writes ``target`` and ``find_result``."""

    skill = "find_object"
    optional_reads = ("query",)
    writes = ("target", "find_result")

    def __init__(
        self, name: str, namespace: str, query: str = "", overrides: Sequence[str] = ()
    ) -> None:
        super().__init__(name, namespace, overrides, query=query)

    def load(self, perception: Perception) -> None:
        perception.detector.load()
        perception.segmenter.load()
        perception.text_matcher.load()

    def outputs(self, outcome: Outcome) -> dict[str, Any]:
        assert isinstance(outcome, FindResult)
        return {"target": outcome.target, "find_result": outcome}

    def describe(self, outputs: dict[str, Any]) -> str:
        target = outputs["target"]
        return f"found {target.label} {target.score:.2f}"


class GroundQuery(FindObject):
    """FindObject through GroundQuery explicitly (attributes, relations, selectors)."""

    skill = "ground_query"


class VerifyObject(_OnTarget):
    """Verify ``target`` against ``description``; writes ``verification``.

    Without a ``description`` the leaf verifies what the query says the object
    is — its colours and attributes, and its noun by re-detection ("the red mug
    on the left" → "red mug"); finding resolved the selector and the relation.
    A target that a relaxed find picked under another label fails here.
    """

    skill = "verify_object"
    writes = ("verification",)

    def __init__(
        self,
        name: str,
        namespace: str,
        description: str = "",
        overrides: Sequence[str] = (),
        *,
        query: str = "",
        box: Sequence[float] = (),
    ) -> None:
        fields: dict[str, Any] = {"description": description, "query": query}
        if box:
            fields["box"] = tuple(float(v) for v in box)
        super().__init__(name, namespace, overrides, **fields)

    def load(self, perception: Perception) -> None:
        perception.verifier.load()
        perception.detector.load()  # the noun is checked by re-detection
        perception.text_matcher.load()

    def arguments(self, inputs: dict[str, Any]) -> dict[str, Any]:
        query = self.query(inputs)
        description = self.fields["description"] or (object_description(query) if query else "")
        return {**self.fields, "description": description, "query": query}

    def outputs(self, outcome: Outcome) -> dict[str, Any]:
        assert isinstance(outcome, VerifiedObject)
        return {"verification": outcome.verification}

    def describe(self, outputs: dict[str, Any]) -> str:
        v = outputs["verification"]
        return f"verified '{v.description}' (margin {v.margin:.2f})"


class LocalizePose(_OnTarget):
    """6D pose of ``target`` (or of ``query``, found); writes ``localization``."""

    skill = "localize_pose"
    writes = ("localization",)

    def __init__(
        self, name: str, namespace: str, overrides: Sequence[str] = (), *, query: str = ""
    ) -> None:
        super().__init__(name, namespace, overrides, query=query)

    def load(self, perception: Perception) -> None:
        pass  # pure geometry on the target; a leaf that finds loads its models on first use

    def outputs(self, outcome: Outcome) -> dict[str, Any]:
        return {"localization": outcome}

    def describe(self, outputs: dict[str, Any]) -> str:
        p = outputs["localization"].pose.position
        return f"at [{p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}] m"


class ProposeGrasp(_OnTarget):
    """A parallel-gripper grasp for ``target`` (or ``query``); writes ``grasp``, the
    propose_grasp skill's :class:`GraspPlan`."""

    skill = "propose_grasp"
    writes = ("grasp",)

    def __init__(
        self,
        name: str,
        namespace: str,
        max_opening: float = 0.0,
        overrides: Sequence[str] = (),
        *,
        query: str = "",
    ) -> None:
        super().__init__(name, namespace, overrides, query=query, max_opening=float(max_opening))

    def load(self, perception: Perception) -> None:
        pass

    def outputs(self, outcome: Outcome) -> dict[str, Any]:
        assert isinstance(outcome, GraspPlan)
        return {"grasp": outcome}

    def describe(self, outputs: dict[str, Any]) -> str:
        g = outputs["grasp"].grasp
        return f"{g.strategy} grasp, open {g.width * 100:.1f} cm"
