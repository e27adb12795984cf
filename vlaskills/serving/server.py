"""The skill server every face runs skills through: one runtime, one inference at a time.

:class:`SkillServer` owns what serving needs beyond the skill table: the
loaded runtime (:meth:`load` every role, :meth:`unload`, :meth:`set_config`),
a bounded cache of runtimes derived for per-call overrides (the allow-list of
:mod:`vlaskills.overrides`; a runtime's TF buffer, the ROS node's, survives
unload and derive), the inference queue that serialises inference (backends are
not assumed thread-safe, and two inferences on a small CPU only slow each other:
:class:`~vlaskills.serving.queue.InferenceQueue`, first come first served across
every client, bounded by ``serving.queue_length``: a full queue answers
BACKEND_UNAVAILABLE at once, a cancelled call leaves it without running), and the
run context. The CLI commands, the MCP service, the ROS actions, continuous
mode and bag replay all call :meth:`run`, so a skill answers the same way at
every face. Pure Python: tests drive it without rclpy or an MCP client.
"""

from __future__ import annotations

import dataclasses
import threading
from collections import OrderedDict
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

from ..backends import Role
from ..config import Config, FramesConfig, override_config
from ..failures import SkillFailure, VlaskillsError
from ..overrides import check_call_overrides
from ..perception.boxes import select
from ..runtime import Perception
from ..skills.registry import Outcome
from ..timing import RunContext
from ..types import Detections, Frame
from ._execute import execute, failure_of
from .heap import return_free_heap
from .queue import InferenceQueue

if TYPE_CHECKING:  # py_trees loads only when a tree runs (a one-shot find never does)
    from ..tree.runner import TreeOutcome
    from ..tree.spec import TreeSpec

__all__ = ["DEFAULT_CACHE_SIZE", "SkillServer"]

DEFAULT_CACHE_SIZE = 16  # distinct override sets whose derived runtimes are kept


class SkillServer:
    """Runs skills, trees and plain detection on one runtime, one at a time.

    ``cache_size`` bounds the runtimes kept for distinct override sets (least
    recently used dropped first); a derived runtime shares the loaded backends
    of the roles its overrides leave alone.
    """

    def __init__(self, perception: Perception, cache_size: int = DEFAULT_CACHE_SIZE) -> None:
        if cache_size < 1:
            raise ValueError(f"cache_size: expected >= 1, got {cache_size}")
        self.perception = perception
        self.cache_size = cache_size
        # re-entrant: a face may hold a slot around a call (the MCP latency book measures
        # inference alone) while run() enters again. ``with server.lock:`` (load, unload,
        # a config switch) waits its turn in the same line but is never refused
        # idle: glibc keeps the pages a call freed (images, crops, temporaries) mapped;
        # handing them back keeps a resting server ~50 MB smaller (serving/heap.py)
        self.queue = InferenceQueue(perception.config.serving.queue_length, return_free_heap)
        self.lock = self.queue
        self._cache_lock = threading.Lock()  # the derived runtimes, outside the queue
        self._derived: OrderedDict[tuple[str, ...], Perception] = OrderedDict()

    @classmethod
    def from_config(
        cls, path: str | None = None, overrides: Sequence[str] = (), **kwargs: Any
    ) -> SkillServer:
        """A server on the config at ``path`` (default config) with ``--set`` overrides."""
        return cls(Perception.from_config(path, overrides), **kwargs)

    @property
    def config(self) -> Config:
        return self.perception.config

    # --- the runtime -------------------------------------------------------------------
    def load(self) -> None:
        """Load every role's backend (models) now; BackendError names what is missing."""
        with self.lock:
            for role in Role:
                self.perception.backend(role).load()

    def unload(self) -> None:
        """Free the models: a fresh runtime with the same config (backends rebuilt lazily)."""
        with self.lock:
            p = self.perception
            self.perception = Perception(p.config, p.registry, p.models, transforms=p.transforms)
            self._derived.clear()

    def set_config(self, config: Config) -> None:
        """Switch to ``config``, keeping the loaded backends of unchanged roles."""
        with self.lock:
            self.perception = self.perception.derive(config)
            self._derived.clear()
            self.queue.capacity = config.serving.queue_length

    def runtime_for(
        self, overrides: Sequence[str] = (), frames: FramesConfig | None = None
    ) -> Perception:
        """The runtime for a call's overrides (only the per-call keys of
        :mod:`vlaskills.overrides`: a call never changes paths or frames) and, when given,
        the camera → base transform to use instead of the config's. Cached and cheap;
        ConfigError names a key that may not be set or a value that does not fit."""
        key = (*overrides, *(() if frames is None else (repr(frames),)))
        if not key:
            return self.perception
        with self._cache_lock:
            if key in self._derived:
                self._derived.move_to_end(key)
                return self._derived[key]
            check_call_overrides(overrides, "overrides")
            config = override_config(self.perception.config, overrides)
            if frames is not None:
                config = dataclasses.replace(config, frames=frames)
            runtime = self.perception.derive(config)
            self._derived[key] = runtime
            while len(self._derived) > self.cache_size:
                self._derived.popitem(last=False)
            return runtime

    # --- running -----------------------------------------------------------------------
    @staticmethod
    def context(
        cancel: threading.Event | None = None, on_stage: Callable[[str], None] | None = None
    ) -> RunContext:
        """A run's context: its timings, its cancel event, its progress callback."""
        return RunContext(cancel, on_stage)

    def run(
        self,
        skill: str,
        frame: Frame,
        args: Mapping[str, Any],
        overrides: Sequence[str] = (),
        context: RunContext | None = None,
        frames: FramesConfig | None = None,
    ) -> Outcome:
        """Run ``skill`` on ``frame``; every error comes back as a structured failure.

        Bad arguments or overrides: INVALID_INPUT; a backend that cannot run: its
        code (BACKEND_UNAVAILABLE / BACKEND_ERROR); a cancel: CANCELLED; a bug:
        BACKEND_ERROR (logged); a full queue: BACKEND_UNAVAILABLE at once (evidence
        ``queue``, a hint to retry later); cancelled while queued: CANCELLED, not run.
        """
        context = context or self.context()
        try:
            runtime = self.runtime_for(overrides, frames)
        except Exception as exc:  # the boundary: an override that fails is a failure
            return failure_of(exc, skill)
        try:
            with self.queue.slot(context.cancel):
                return execute(skill, runtime, frame, args, context)
        except VlaskillsError as exc:  # refused (queue full) or cancelled while queued
            return failure_of(exc, skill)

    def run_tree(
        self, spec: TreeSpec, frame: Frame, *, overrides: Sequence[str] = (), **options: Any
    ) -> TreeOutcome:
        """Tick tree ``spec`` on ``frame`` until it finishes (its leaves run the skills);
        ``options`` are :func:`vlaskills.tree.run_tree`'s (``query``, ``timeout_s``,
        ``cancel``).

        A failing leaf's failure is the outcome's; misuse (a bad override, a spec
        that cannot build) raises, as it does for the faces' own argument checks; so do
        a full queue (:class:`~vlaskills.serving.queue.QueueFull`) and a cancel while
        queued (Cancelled).
        """
        runtime = self.runtime_for(overrides)
        with self.queue.slot(options.get("cancel")):
            from ..tree.runner import run_tree

            return run_tree(spec, runtime, frame, **options)

    def detect(self, frame: Frame) -> Detections | SkillFailure:
        """Every detection above the score threshold, after NMS (continuous mode, no query);
        a full queue: BACKEND_UNAVAILABLE at once (the frame is skipped)."""
        try:
            with self.queue.slot():
                detection = self.perception.config.detection
                raw = self.perception.detect(frame)
        except VlaskillsError as exc:
            return exc.to_failure()
        return select(raw, detection.score_threshold, detection.nms_iou, detection.max_detections)
