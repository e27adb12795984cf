"""The inference queue: one inference at a time, first come first served, bounded.

Several planners (MCP clients over HTTP, ROS action clients) share one set of
models. :class:`InferenceQueue` admits one holder at a time and lines the others
up in arrival order (FIFO across every client: with one call in flight per client,
none waits longer than the calls that were queued before it). Its promises:

- **bounded**: at most ``capacity`` calls wait; one more is refused at once with
  :class:`QueueFull` (BACKEND_UNAVAILABLE, evidence ``{"queue": {...}}``, a hint
  to retry later) — a call never blocks behind an unbounded backlog;
- **cancellable**: a call whose ``cancel`` event is set while it waits leaves the
  queue without running (:class:`~vlaskills.failures.Cancelled`); the next in line
  moves up. A cancel that races the grant is honoured too: the slot is handed on;
- **re-entrant**: the holder's thread may enter again (a face holds its slot
  around a call that runs through :meth:`SkillServer.run`, which enters again);
- administration (``with queue:`` or ``acquire()`` as on a lock — load, unload, a
  config switch) waits its turn in the same line but is never refused;
- **idle**: ``on_idle`` runs when the last holder leaves and nobody waits (the
  server returns freed memory then, :mod:`~vlaskills.serving.heap`), outside the
  queue's lock, so a call that arrives meanwhile is not held up by it.

Pure Python and thread-based: the faces' worker threads (anyio's for MCP, the
ROS executor's for goals) wait here.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from ..failures import Cancelled, FailureCode, SkillFailure, VlaskillsError
from ..hints import Hint

__all__ = ["DEFAULT_QUEUE_LENGTH", "InferenceQueue", "QueueFull", "QueueStats"]

DEFAULT_QUEUE_LENGTH = 8  # calls that may wait behind the running one
# how often a waiter looks at its cancel event: a cancel is noticed this late at most
# (a grant wakes the waiter at once, whatever this is)
CANCEL_POLL_S = 0.02


class QueueFull(VlaskillsError):
    """The queue already holds ``capacity`` waiting calls: this one is refused at once."""

    code = FailureCode.BACKEND_UNAVAILABLE

    def __init__(self, waiting: int, capacity: int) -> None:
        super().__init__(
            f"the skill server is busy: {waiting} calls already wait for the models "
            f"(serving.queue_length {capacity}); this call was not queued",
            hints=(Hint.advice("retry later: the server answers the queued calls first"),),
        )
        self.waiting = waiting
        self.capacity = capacity

    def to_failure(self, evidence: Any = None) -> SkillFailure:
        queue = {"waiting": self.waiting, "capacity": self.capacity, "running": 1}
        return super().to_failure({"queue": queue, **(evidence or {})})


@dataclass(frozen=True)
class QueueStats:
    """A snapshot: calls waiting, whether one runs, and the totals since start."""

    waiting: int
    running: bool
    capacity: int
    admitted: int
    refused: int
    cancelled: int


class _Ticket:
    __slots__ = ("granted", "thread")

    def __init__(self, thread: int) -> None:
        self.thread = thread
        self.granted = threading.Event()


class InferenceQueue:
    """One holder at a time; waiters served first in, first out; at most ``capacity`` wait.

    ``capacity``: calls that may wait behind the running one (>= 0; 0: a call is run
    only when nothing else runs). ``on_idle``: called (in the releasing thread) each
    time the slot is given up with nobody waiting.
    """

    def __init__(
        self,
        capacity: int = DEFAULT_QUEUE_LENGTH,
        on_idle: Callable[[], object] | None = None,
    ) -> None:
        if not isinstance(capacity, int) or capacity < 0:
            raise ValueError(f"capacity: expected an integer >= 0, got {capacity!r}")
        self.capacity = capacity
        self._on_idle = on_idle
        self._mutex = threading.Lock()
        self._waiting: deque[_Ticket] = deque()
        self._holder: int | None = None  # thread ident of the holder
        self._depth = 0  # re-entrant holds of the holder
        self._admitted = self._refused = self._cancelled = 0

    # --- the public protocol -------------------------------------------------------------
    @contextmanager
    def slot(
        self, cancel: threading.Event | None = None, *, bounded: bool = True
    ) -> Iterator[None]:
        """Hold the models for the ``with`` body, after the calls queued before this one.

        Raises :class:`QueueFull` at once when ``bounded`` and ``capacity`` calls wait
        already, :class:`Cancelled` when ``cancel`` is set before the slot is granted.
        """
        self.enter(cancel, bounded=bounded)
        try:
            yield
        finally:
            self.release()

    def enter(self, cancel: threading.Event | None = None, *, bounded: bool = True) -> None:
        """Wait for the slot (see :meth:`slot`); pair with :meth:`release`."""
        if not self._wait(cancel, bounded, None):  # pragma: no cover - no timeout given
            raise AssertionError("unreachable: a wait without a timeout returned")

    # the lock protocol (``with server.lock:``, ``acquire(blocking=False)``): an
    # administrator's place in the same line, never refused
    def acquire(self, blocking: bool = True, timeout: float = -1) -> bool:
        """Like ``threading.RLock.acquire``: the slot, in line with the queued calls."""
        if not blocking:
            return self._wait(None, False, 0.0)
        return self._wait(None, False, None if timeout < 0 else timeout)

    def __enter__(self) -> InferenceQueue:
        self.acquire()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

    def _wait(self, cancel: threading.Event | None, bounded: bool, timeout: float | None) -> bool:
        me = threading.get_ident()
        with self._mutex:
            if self._holder == me:  # re-entrant: the holder's own nested call
                self._depth += 1
                return True
            if cancel is not None and cancel.is_set():
                self._cancelled += 1
                raise Cancelled("cancelled before it was queued")
            if self._holder is None and not self._waiting:
                self._grant_locked(me)
                return True
            if timeout == 0.0:
                return False
            if bounded and len(self._waiting) >= self.capacity:
                self._refused += 1
                raise QueueFull(len(self._waiting), self.capacity)
            ticket = _Ticket(me)
            self._waiting.append(ticket)
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            poll = CANCEL_POLL_S if cancel is not None else None
            if deadline is not None:
                left = max(deadline - time.monotonic(), 0.0)
                poll = left if poll is None else min(poll, left)
            if ticket.granted.wait(poll):
                break
            cancelled = cancel is not None and cancel.is_set()
            if cancelled or (deadline is not None and time.monotonic() >= deadline):
                with self._mutex:
                    if not ticket.granted.is_set():  # still waiting: leave the line
                        self._waiting.remove(ticket)
                        if not cancelled:
                            return False
                        self._cancelled += 1
                        raise Cancelled("cancelled while queued for the models")
                break  # granted in the meantime: handled below
        if cancel is not None and cancel.is_set():  # granted, but no longer wanted
            with self._mutex:
                self._cancelled += 1
            self.release()
            raise Cancelled("cancelled while queued for the models")
        return True

    def release(self) -> None:
        """Give the slot up (the next in line gets it)."""
        with self._mutex:
            if self._holder != threading.get_ident():
                raise RuntimeError("release() by a thread that does not hold the slot")
            if self._depth > 1:
                self._depth -= 1
                return
            self._holder, self._depth = None, 0
            idle = not self._waiting
            if not idle:
                ticket = self._waiting.popleft()
                self._grant_locked(ticket.thread)
                ticket.granted.set()
        if idle and self._on_idle is not None:
            self._on_idle()

    def stats(self) -> QueueStats:
        with self._mutex:
            return QueueStats(
                waiting=len(self._waiting),
                running=self._holder is not None,
                capacity=self.capacity,
                admitted=self._admitted,
                refused=self._refused,
                cancelled=self._cancelled,
            )

    def held_by_me(self) -> bool:
        """Whether this thread holds the slot now."""
        return self._holder == threading.get_ident()

    # --- internals ------------------------------------------------------------------------
    def _grant_locked(self, thread: int) -> None:
        self._holder, self._depth = thread, 1
        self._admitted += 1
