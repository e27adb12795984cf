"""py_trees behaviours over the skill functions — the same implementation, non-blocking.

Lifecycle (py_trees' contract, kept strictly):

- ``__init__`` only records configuration, so a tree can be drawn offline;
- ``setup(perception=...)`` takes the perception runtime and loads the models
  this leaf needs (raises on a broken install);
- ``initialise()`` submits the skill to a worker thread;
- ``update()`` only polls: RUNNING while the work is in flight, then SUCCESS
  with outputs written to the blackboard, or FAILURE with the structured
  :class:`SkillFailure` written to ``failure``;
- ``terminate(INVALID)`` (an interrupt) cancels the work at its next stage.

Blackboard keys live in a per-tree namespace (``/<namespace>/...``) so two
trees never share state by accident:

======================  =====  ===========================================
key                     who    value
======================  =====  ===========================================
``frame``               read   :class:`Frame` — the camera frame to use
``query``               read   str — what to find (when a leaf has none)
``target``              write  :class:`FoundObject` — FindObject's choice
``find_result``         write  :class:`FindResult` — FindObject, GroundQuery
``verification``        write  :class:`Verification` — VerifyObject
``localization``        write  :class:`Localization` — LocalizePose
``grasp``               write  :class:`Grasp` — ProposeGrasp
``failure``             write  :class:`SkillFailure` — the last failing leaf
======================  =====  ===========================================
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import replace
from typing import Any

import py_trees
from py_trees.common import Access, Status

from ..config import override_config
from ..failures import BackendError, FailureCode, SkillFailure, VlaskillsError
from ..runtime import Perception
from ..skills.find_object import find_object
from ..skills.ground_query import ground_query
from ..skills.localize_pose import Localization, base_transform, localize_pose
from ..skills.propose_grasp import propose_grasp
from ..skills.verify_object import object_description, verify_object
from ..timing import RunContext
from ..types import Frame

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
    """Runs ``work(perception, inputs, timings)`` off the tick thread and polls it.

    Subclasses declare ``reads``/``writes`` (blackboard keys) and implement
    :meth:`work`, returning the outputs to write, or a SkillFailure.
    """

    reads: tuple[str, ...] = ("frame",)
    writes: tuple[str, ...] = ()
    optional_reads: tuple[str, ...] = ()

    def __init__(self, name: str, namespace: str, overrides: Sequence[str] = ()) -> None:
        super().__init__(name)
        self.namespace = namespace
        self.overrides = tuple(overrides)  # config `key=value`s for this leaf only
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
        self._future = _POOL.submit(self._run, self.perception, inputs, RunContext(self._cancel))
        if self._wake is not None:
            wake = self._wake
            self._future.add_done_callback(lambda _: wake.set())
        self.feedback_message = "running"

    def _run(self, perception: Perception, inputs: dict[str, Any], timings: RunContext) -> Any:
        try:
            return self.work(perception, inputs, timings)
        except VlaskillsError as exc:  # cancellation, missing models, bad input
            return exc.to_failure()

    def work(
        self, perception: Perception, inputs: dict[str, Any], timings: RunContext
    ) -> dict[str, Any] | SkillFailure:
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


class FindObject(SkillBehaviour):
    """Find ``query`` (or the blackboard's ``query``); writes ``target`` and ``find_result``."""

    optional_reads = ("query",)
    writes = ("target", "find_result")

    def __init__(
        self, name: str, namespace: str, query: str = "", overrides: Sequence[str] = ()
    ) -> None:
        super().__init__(name, namespace, overrides)
        self.query = query

    def load(self, perception: Perception) -> None:
        perception.detector.load()
        perception.segmenter.load()
        perception.text_matcher.load()

    def skill(self) -> Callable[..., Any]:
        return find_object

    def work(
        self, perception: Perception, inputs: dict[str, Any], timings: RunContext
    ) -> dict[str, Any] | SkillFailure:
        query = self.query or inputs["query"] or ""
        result = self.skill()(perception, inputs["frame"], query, timings=timings)
        if isinstance(result, SkillFailure):
            return result
        return {"target": result.target, "find_result": result}

    def describe(self, outputs: dict[str, Any]) -> str:
        target = outputs["target"]
        return f"found {target.label} {target.score:.2f}"


class GroundQuery(FindObject):
    """FindObject through GroundQuery explicitly (attributes, relations, selectors)."""

    def skill(self) -> Callable[..., Any]:
        return ground_query


class VerifyObject(SkillBehaviour):
    """Verify ``target`` against ``description``; writes ``verification``.

    Without a ``description`` the leaf verifies what the query says the object
    is — its colours and attributes, and its noun by re-detection ("the red mug
    on the left" → "red mug"); finding resolved the selector and the relation.
    A target that a relaxed find picked under another label fails here.
    """

    reads = ("frame", "target")
    optional_reads = ("query",)
    writes = ("verification",)

    def __init__(
        self, name: str, namespace: str, description: str = "", overrides: Sequence[str] = ()
    ) -> None:
        super().__init__(name, namespace, overrides)
        self.description = description

    def load(self, perception: Perception) -> None:
        perception.verifier.load()
        perception.detector.load()  # the noun is checked by re-detection
        perception.text_matcher.load()

    def work(
        self, perception: Perception, inputs: dict[str, Any], timings: RunContext
    ) -> dict[str, Any] | SkillFailure:
        description = self.description or object_description(
            inputs["query"] or inputs["target"].query
        )
        with timings.stage("verify"):
            verdict = verify_object(perception, inputs["frame"], inputs["target"], description)
        return verdict if isinstance(verdict, SkillFailure) else {"verification": verdict}

    def describe(self, outputs: dict[str, Any]) -> str:
        v = outputs["verification"]
        return f"verified '{v.description}' (margin {v.margin:.2f})"


class LocalizePose(SkillBehaviour):
    """6D pose of ``target``; writes ``localization``."""

    reads = ("frame", "target")
    writes = ("localization",)

    def load(self, perception: Perception) -> None:
        pass  # pure geometry

    def work(
        self, perception: Perception, inputs: dict[str, Any], timings: RunContext
    ) -> dict[str, Any] | SkillFailure:
        frame: Frame = inputs["frame"]
        if frame.depth is None:
            return SkillFailure(
                FailureCode.NO_DEPTH,
                "localizing needs a depth image",
                hints=("pass a depth image registered to the colour image",),
            )
        with timings.stage("pose"):
            located = localize_pose(perception, frame, inputs["target"])
        return located if isinstance(located, SkillFailure) else {"localization": located}

    def describe(self, outputs: dict[str, Any]) -> str:
        p = outputs["localization"].pose.position
        return f"at [{p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}] m"


class ProposeGrasp(SkillBehaviour):
    """A parallel-gripper grasp for ``localization``; writes ``grasp``."""

    reads = ("frame", "localization")
    writes = ("grasp",)

    def __init__(
        self, name: str, namespace: str, max_opening: float = 0.0, overrides: Sequence[str] = ()
    ) -> None:
        super().__init__(name, namespace, overrides)
        self.max_opening = max_opening

    def load(self, perception: Perception) -> None:
        pass

    def work(
        self, perception: Perception, inputs: dict[str, Any], timings: RunContext
    ) -> dict[str, Any] | SkillFailure:
        located: Localization = inputs["localization"]
        config = perception.config.grasp
        if self.max_opening > 0:
            config = replace(config, max_opening=self.max_opening)
        base = base_transform(perception.config.frames, inputs["frame"].frame_id)
        with timings.stage("grasp"):
            grasp = propose_grasp(located.pose, config, base)
        return grasp if isinstance(grasp, SkillFailure) else {"grasp": grasp}

    def describe(self, outputs: dict[str, Any]) -> str:
        g = outputs["grasp"]
        return f"{g.strategy} grasp, open {g.width * 100:.1f} cm"
