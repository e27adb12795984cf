"""The node's latest-frame slot: only the newest synchronised frame is kept.

Pairing colour with depth is :class:`vlaskills.sources.sync.ApproximateSync` (the
policy bags use too); its sets land here. The output is a single slot, so a flood
of frames never grows memory: old frames are overwritten, never queued.

Pure Python, no rclpy.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, TypeVar

__all__ = ["LatestSlot", "Slotted"]

T = TypeVar("T")


@dataclass(frozen=True)
class Slotted(Generic[T]):
    """A value in a LatestSlot: its sequence number and when it arrived (monotonic s)."""

    seq: int
    value: T
    received: float


class LatestSlot(Generic[T]):
    """The newest value only: ``put`` overwrites, readers wait for something newer."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._entry: Slotted[T] | None = None
        self._seq = 0
        self._taken = False
        self.overwritten = 0  # values replaced before anyone took them

    def put(self, value: T) -> int:
        with self._cond:
            if self._entry is not None and not self._taken:
                self.overwritten += 1
            self._seq += 1
            self._entry = Slotted(self._seq, value, time.monotonic())
            self._taken = False
            self._cond.notify_all()
            return self._seq

    @property
    def seq(self) -> int:
        """The sequence number of the newest value put (0: none yet)."""
        with self._cond:
            return self._seq

    def latest(self) -> Slotted[T] | None:
        with self._cond:
            self._taken = True
            return self._entry

    def peek(self) -> Slotted[T] | None:
        """The newest value, without marking it taken (the overwritten count is unchanged)."""
        with self._cond:
            return self._entry

    def clear(self) -> None:
        """Forget the value (sequence numbers keep counting up)."""
        with self._cond:
            self._entry = None

    def wait_newer(
        self,
        seq: int,
        timeout: float,
        stop: Callable[[], bool] | None = None,
        poll: float = 0.05,
    ) -> Slotted[T] | None:
        """The first value with a sequence number above ``seq``, waiting at most
        ``timeout`` seconds; None on timeout or as soon as ``stop()`` is true."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while self._entry is None or self._entry.seq <= seq:
                if stop is not None and stop():
                    return None
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(min(left, poll))
            self._taken = True
            return self._entry

    def notify(self) -> None:
        """Wake every waiter (e.g. to let it see a stop condition)."""
        with self._cond:
            self._cond.notify_all()
