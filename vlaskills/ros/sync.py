"""Approximate time synchronisation of camera streams, keeping only the latest set.

message_filters is not on PyPI; this is the small part of it a perception node
needs. The first stream is the *anchor* (the colour image): a set is emitted for
an anchor message when every other stream has a message whose header stamp is
within ``slop`` seconds of it. A stream's match is final once that stream has
delivered a message stamped at or after the anchor (a closer one cannot come,
streams being in order); until then the set waits, and a newer anchor that
matches supersedes it. Buffers are bounded (``queue_size`` per stream) and the
output is a single slot, so a flood of frames never grows memory: old frames are
overwritten, never queued.

Pure Python, no rclpy: the node and ``vlaskills replay`` both use it.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

__all__ = ["ApproximateSync", "LatestSlot", "Slotted", "Stamped"]

T = TypeVar("T")


@dataclass(frozen=True)
class Stamped:
    """A message's payload and its header stamp in integer nanoseconds."""

    stamp_ns: int
    value: Any


class ApproximateSync:
    """Match messages of several streams by header stamp, within ``slop`` seconds.

    ``add()`` returns the newest complete set ``{stream: Stamped}`` that the
    message completed, or None. Each anchor message is emitted at most once, and
    anchors older than an emitted one are dropped.
    """

    def __init__(self, streams: Sequence[str], slop: float, queue_size: int = 5) -> None:
        if not streams:
            raise ValueError("streams: expected at least the anchor stream, got none")
        if not slop >= 0:
            raise ValueError(f"slop: expected a non-negative number of seconds, got {slop}")
        if queue_size < 1:
            raise ValueError(f"queue_size: expected at least 1, got {queue_size}")
        self.streams = tuple(streams)
        self.slop_ns = round(slop * 1e9)
        self._buffers: dict[str, deque[Stamped]] = {
            s: deque(maxlen=queue_size) for s in self.streams
        }
        self._last_emitted_ns: int | None = None
        self._lock = threading.Lock()
        self.emitted = 0  # complete sets returned
        self.superseded = 0  # anchors that never completed before a newer set did

    def add(self, stream: str, stamp_ns: int, value: Any) -> dict[str, Stamped] | None:
        if stream not in self._buffers:
            raise KeyError(f"unknown stream '{stream}'; expected one of {', '.join(self.streams)}")
        with self._lock:
            anchor = self.streams[0]
            if (
                stream == anchor
                and self._last_emitted_ns is not None
                and stamp_ns <= self._last_emitted_ns
            ):
                return None  # older than what was already emitted
            self._buffers[stream].append(Stamped(stamp_ns, value))
            return self._match()

    def _match(self) -> dict[str, Stamped] | None:
        anchors = self._buffers[self.streams[0]]
        for candidate in reversed(anchors):  # the newest anchor first
            matched = self._complete(candidate)
            if matched is not None:
                dropped = sum(1 for a in anchors if a.stamp_ns < candidate.stamp_ns)
                self.superseded += dropped
                self._last_emitted_ns = candidate.stamp_ns
                while anchors and anchors[0].stamp_ns <= candidate.stamp_ns:
                    anchors.popleft()
                for stream in self.streams[1:]:
                    buffer = self._buffers[stream]
                    while buffer and buffer[0].stamp_ns <= matched[stream].stamp_ns:
                        buffer.popleft()
                self.emitted += 1
                return matched
        return None

    def _complete(self, anchor: Stamped) -> dict[str, Stamped] | None:
        out = {self.streams[0]: anchor}
        for stream in self.streams[1:]:
            buffer = self._buffers[stream]
            if not buffer:
                return None
            best = min(buffer, key=lambda m: abs(m.stamp_ns - anchor.stamp_ns))
            if abs(best.stamp_ns - anchor.stamp_ns) > self.slop_ns:
                return None
            if best.stamp_ns < anchor.stamp_ns and buffer[-1].stamp_ns < anchor.stamp_ns:
                return None  # a closer message may still come on this stream
            out[stream] = best
        return out

    def buffered(self) -> int:
        """Messages held for matching (bounded by streams x queue_size)."""
        with self._lock:
            return sum(len(b) for b in self._buffers.values())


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
