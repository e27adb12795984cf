"""Approximate time synchronisation of camera streams: the one pairing policy.

message_filters is not on PyPI; this is the small part of it a perception node
needs, and the policy every vlaskills frame source that pairs streams uses: the
ROS node's live topics (:mod:`vlaskills.ros.inputs`) and a recorded bag
(:mod:`vlaskills.sources.bags`, behind MCP bag cameras and ``vlaskills replay``).

The first stream is the *anchor* (the colour image): a set is emitted for an
anchor message when every other stream has a message whose header stamp is
within ``slop`` seconds of it (the nearest one). A stream's match is final once
that stream has delivered a message stamped at or after the anchor (a closer one
cannot come, streams being in order); until then the set waits, and a newer
anchor that matches supersedes it. A message pairs at most once; anchors older
than an emitted set are dropped. Buffers are bounded (``queue_size`` per stream),
so a flood of frames never grows memory. ``flush()`` ends the streams (a bag's
last frame need not wait for a message that will never come).

Pure Python, no rclpy.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["ApproximateSync", "Stamped"]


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
        self._final = False  # flush(): no message comes after these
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
            waiting = best.stamp_ns < anchor.stamp_ns and buffer[-1].stamp_ns < anchor.stamp_ns
            if waiting and not self._final:
                return None  # a closer message may still come on this stream
            out[stream] = best
        return out

    def flush(self) -> dict[str, Stamped] | None:
        """The end of the streams (a bag read to its end): the newest anchor whose every
        stream has a message within ``slop`` completes now, as no closer one can come."""
        with self._lock:
            self._final = True
            try:
                return self._match()
            finally:
                self._final = False

    def buffered(self) -> int:
        """Messages held for matching (bounded by streams x queue_size)."""
        with self._lock:
            return sum(len(b) for b in self._buffers.values())
