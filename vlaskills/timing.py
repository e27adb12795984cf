"""Per-stage wall-clock timings, reported in results and by ``vlaskills bench``.

Stages are also where a run can be cancelled: every skill enters a stage
between its steps, so a set ``cancel`` event stops the run at the next
boundary with :class:`Cancelled` — an action goal, an MCP call or an
interrupted behaviour all stop the same way.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

from .failures import FailureCode, VlaskillsError

__all__ = ["Cancelled", "Timings"]


class Cancelled(VlaskillsError):
    """The caller cancelled the run; raised at the next stage boundary."""

    code = FailureCode.CANCELLED


class Timings:
    """Accumulates milliseconds per named stage (load, preprocess, model, ...)."""

    def __init__(self, cancel: threading.Event | None = None) -> None:
        self.ms: dict[str, float] = {}
        self.cancel = cancel

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        if self.cancel is not None and self.cancel.is_set():
            raise Cancelled(f"cancelled before {name}")
        start = time.perf_counter()
        try:
            yield
        finally:
            elapsed = (time.perf_counter() - start) * 1000.0
            self.ms[name] = self.ms.get(name, 0.0) + elapsed

    def rounded(self) -> dict[str, float]:
        return {name: round(value, 2) for name, value in self.ms.items()}
