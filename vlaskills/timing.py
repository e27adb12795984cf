"""Per-stage wall-clock timings, and the context one skill run carries.

:class:`Timings` only measures: milliseconds per named stage, reported in
results and by ``vlaskills bench``. :class:`RunContext` is what a face hands
to a skill run: its timings, a ``cancel`` event that stops the run at the next
stage boundary (:class:`~vlaskills.failures.Cancelled`), and an ``on_stage``
callback that reports progress (ROS action feedback). Every skill and backend
enters stages between its steps, so an action goal, an MCP call and an
interrupted behaviour all stop and report the same way.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager
from typing import Protocol

from .failures import Cancelled

__all__ = ["Cancelled", "RunContext", "Stages", "Timings"]


class Stages(Protocol):
    """Anything a backend or skill can time its steps with (Timings or RunContext)."""

    def stage(self, name: str) -> AbstractContextManager[None]: ...


class Timings:
    """Accumulates milliseconds per named stage (load, preprocess, model, ...)."""

    def __init__(self) -> None:
        self.ms: dict[str, float] = {}

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        start = time.perf_counter()
        try:
            yield
        finally:
            elapsed = (time.perf_counter() - start) * 1000.0
            self.ms[name] = self.ms.get(name, 0.0) + elapsed

    def record(self, name: str, ms: float) -> None:
        """Add ``ms`` to stage ``name`` (a composite backend merging its members' stages)."""
        self.ms[name] = self.ms.get(name, 0.0) + ms

    def rounded(self) -> dict[str, float]:
        return {name: round(value, 2) for name, value in self.ms.items()}


class RunContext:
    """One skill run: its timings, its cancellation and its progress reports."""

    def __init__(
        self,
        cancel: threading.Event | None = None,
        on_stage: Callable[[str], None] | None = None,
    ) -> None:
        self.timings = Timings()
        self.cancel = cancel or threading.Event()
        self._on_stage = on_stage

    @property
    def cancelled(self) -> bool:
        return self.cancel.is_set()

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        if self.cancel.is_set():
            raise Cancelled(f"cancelled before {name}")
        if self._on_stage is not None:
            self._on_stage(name)
        with self.timings.stage(name):
            yield

    def fork(self) -> RunContext:
        """A context with fresh timings that stops with this one (a member's own stages)."""
        return RunContext(self.cancel)

    def rounded(self) -> dict[str, float]:
        """The stage timings in ms, rounded (the envelope's ``timing_ms``)."""
        return self.timings.rounded()
