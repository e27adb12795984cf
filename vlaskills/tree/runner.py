"""Run a behaviour tree on one frame: tick until it finishes or times out.

The root's outcome carries the failing leaf's structured failure (with the
leaf's name in its evidence), not a bare FAILURE, so a planner can replan
from a tree exactly as from a single skill.
"""

from __future__ import annotations

import threading
import time
import uuid
from dataclasses import dataclass, field
from typing import Any

import py_trees
from py_trees.common import Access, Status

from ..failures import FailureCode, SkillFailure
from ..hints import Hint
from ..runtime import Perception
from ..types import Frame
from .spec import TreeSpec, build_tree

__all__ = ["OUTPUT_KEYS", "TreeOutcome", "run_tree"]

OUTPUT_KEYS = ("target", "find_result", "verification", "localization", "grasp")


@dataclass(frozen=True)
class TreeOutcome:
    tree: str
    status: str  # "SUCCESS" | "FAILURE"
    outputs: dict[str, Any] = field(default_factory=dict)  # blackboard outputs that were set
    failure: SkillFailure | None = None
    ticks: int = 0
    elapsed_ms: float = 0.0
    feedback: tuple[tuple[str, str], ...] = ()  # (behaviour, feedback_message), depth first


def run_tree(
    spec: TreeSpec | py_trees.behaviour.Behaviour,
    perception: Perception,
    frame: Frame,
    query: str = "",
    *,
    timeout_s: float = 60.0,
    tick_period_s: float = 0.05,
    namespace: str | None = None,
    cancel: threading.Event | None = None,
) -> TreeOutcome:
    """Tick ``spec`` (a spec, or a root built on ``namespace``) until SUCCESS/FAILURE or timeout.

    Setting ``cancel`` stops the tree (its running leaves cancel their work).
    Between ticks the runner sleeps until a leaf's work finishes (its done
    callback wakes the runner) or ``tick_period_s`` passes, so results are
    picked up at once without spinning.
    """
    if isinstance(spec, TreeSpec):
        namespace = namespace or f"tree_{uuid.uuid4().hex[:8]}"
        root, name = build_tree(spec, namespace), spec.name
    else:
        if namespace is None:
            raise ValueError("namespace: expected the namespace the given root was built on")
        root, name = spec, spec.name
    board = py_trees.blackboard.Client(name=f"runner:{name}", namespace=namespace)
    for key in ("frame", "query"):
        board.register_key(key=key, access=Access.WRITE)
    for key in (*OUTPUT_KEYS, "failure"):
        board.register_key(key=key, access=Access.READ)
    board.frame = frame
    board.query = query
    tree = py_trees.trees.BehaviourTree(root)
    start = time.perf_counter()
    ticks = 0
    try:
        wake = threading.Event()
        # no setup timeout: py_trees implements it with SIGALRM, which only the main thread
        # may use, and trees run in servers' worker threads; the loop enforces timeout_s
        tree.setup(timeout=py_trees.common.Duration.INFINITE, perception=perception, wake=wake)
        while True:
            tree.tick()
            ticks += 1
            if root.status in (Status.SUCCESS, Status.FAILURE):
                break
            if cancel is not None and cancel.is_set():
                root.stop(Status.INVALID)
                cancelled = SkillFailure(FailureCode.CANCELLED, f"tree '{name}' was cancelled")
                return _outcome(name, "FAILURE", board, root, ticks, start, cancelled)
            if time.perf_counter() - start > timeout_s:
                running = [b.name for b in root.iterate() if b.status == Status.RUNNING]
                root.stop(Status.INVALID)  # running leaves cancel their work
                timed_out = SkillFailure(
                    FailureCode.TIMEOUT,
                    f"tree '{name}' did not finish within {timeout_s:.1f} s",
                    {"running": running},
                    (
                        Hint.fix_input("allow a longer timeout", "timeout"),
                        Hint.retry_with({"segmenter.backend": "box"}, "use faster backends"),
                    ),
                )
                return _outcome(name, "FAILURE", board, root, ticks, start, timed_out)
            wake.wait(tick_period_s)
            wake.clear()
        status = "SUCCESS" if root.status == Status.SUCCESS else "FAILURE"
        failure: SkillFailure | None = None
        if status == "FAILURE":
            failure = (
                board.get("failure")
                if board.exists("failure")
                else SkillFailure(
                    FailureCode.BACKEND_ERROR, f"tree '{name}' failed without a skill failure"
                )
            )
        return _outcome(name, status, board, root, ticks, start, failure)
    finally:
        tree.shutdown()
        _forget(namespace, root, board)


def _outcome(
    name: str,
    status: str,
    board: py_trees.blackboard.Client,
    root: py_trees.behaviour.Behaviour,
    ticks: int,
    start: float,
    failure: SkillFailure | None,
) -> TreeOutcome:
    outputs = {key: board.get(key) for key in OUTPUT_KEYS if board.exists(key)}
    feedback = tuple((b.name, b.feedback_message) for b in root.iterate())
    elapsed = (time.perf_counter() - start) * 1000
    return TreeOutcome(name, status, outputs, failure, ticks, round(elapsed, 2), feedback)


def _forget(namespace: str, root: py_trees.behaviour.Behaviour, board: Any) -> None:
    """Drop this run's blackboard entries and clients: repeated runs must not accumulate."""
    for behaviour in root.iterate():
        for client in behaviour.blackboards:
            client.unregister(clear=True)
    board.unregister(clear=True)
    prefix = f"/{namespace}/"
    for key in [k for k in py_trees.blackboard.Blackboard.storage if k.startswith(prefix)]:
        py_trees.blackboard.Blackboard.unset(key)
