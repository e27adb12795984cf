"""Per-frame results shared between skills called on the same frame.

A planner's find → verify → localize → grasp runs four skills on one camera frame;
each needs the detector's candidates and the target's mask. :class:`FrameCache`
keeps them (least recently used dropped first), so the detector runs once.

Which frame: its ``source`` + ``stamp_ns`` when both are set (a camera topic or a
file names its image, the stamp says which capture), else a content hash of the
pixels (and depth), SHA-256, computed once per Frame object (a skill looks the cache
up several times; hashing a 741x500 RGB-D frame costs 1.6 ms): a Frame is one
capture, so editing its arrays in place and passing the same object again reuses
the old results; a new Frame is hashed anew. Never ``frame_id``: that is the TF
frame's name, the same for every image of a camera.

Which config: a result is stored with the config that produced it (the detector
role's backend and parameters, prompts; the segmenter role's for masks), so a
call with another backend or another candidate threshold never reuses it. The core's
thresholds (``detection.score_threshold``...) are applied after the detector, to
its raw candidates: changing them reuses the same candidates, by design.

The cache is shared by a runtime and the runtimes derived from it
(:meth:`vlaskills.runtime.Perception.derive`), so every face (CLI, tree, ROS,
MCP) benefits. Thread safety: one lock around the table; a miss computes outside it.
"""

from __future__ import annotations

import hashlib
import threading
from collections import Counter, OrderedDict
from collections.abc import Callable, Hashable
from typing import TypeVar

import numpy as np

from ..types import Frame

__all__ = ["FrameCache", "frame_key"]

T = TypeVar("T")


_DIGEST = "_pixels_digest"  # the memo's attribute on a Frame (not a field: replace() drops it)


def frame_key(frame: Frame) -> tuple[Hashable, ...]:
    """("stamp", source, stamp_ns) when both are set, else ("pixels", shape, digest)."""
    if frame.source and frame.stamp_ns:
        return ("stamp", frame.source, frame.stamp_ns)
    depth_shape = None if frame.depth is None else frame.depth.shape
    return ("pixels", frame.rgb.shape, depth_shape, _pixels_digest(frame))


def _pixels_digest(frame: Frame) -> str:
    known: str | None = frame.__dict__.get(_DIGEST)
    if known is not None:
        return known
    digest = hashlib.sha256(np.ascontiguousarray(frame.rgb).data)
    if frame.depth is not None:
        digest.update(np.ascontiguousarray(frame.depth).data)
    known = digest.hexdigest()
    object.__setattr__(frame, _DIGEST, known)  # frozen: the memo is not a field
    return known


class FrameCache:
    """A bounded LRU of per-frame results: (frame, kind, config key) → value.

    ``size`` entries at most; 0 turns the cache off (every call computes).
    ``hits`` and ``misses`` count look-ups per kind ("detections", "masks"), for
    benchmarks and tests.
    """

    def __init__(self, size: int) -> None:
        if size < 0:
            raise ValueError(f"size: expected >= 0 entries, got {size}")
        self.size = size
        self.hits: Counter[str] = Counter()
        self.misses: Counter[str] = Counter()
        self._lock = threading.Lock()
        self._table: OrderedDict[tuple[Hashable, ...], object] = OrderedDict()

    def __len__(self) -> int:
        return len(self._table)

    def clear(self) -> None:
        with self._lock:
            self._table.clear()

    def get_or_compute(
        self, frame: Frame, kind: str, config_key: Hashable, compute: Callable[[], T]
    ) -> T:
        """The stored value for (frame, kind, config_key), else ``compute()`` stored.

        A value is stored only when ``compute`` returns; an exception stores nothing.
        """
        if self.size == 0:
            self.misses[kind] += 1
            return compute()
        key = (frame_key(frame), kind, config_key)
        with self._lock:
            if key in self._table:
                self._table.move_to_end(key)
                self.hits[kind] += 1
                return self._table[key]  # type: ignore[return-value]
            self.misses[kind] += 1
        value = compute()
        with self._lock:
            self._table[key] = value
            self._table.move_to_end(key)
            while len(self._table) > self.size:
                self._table.popitem(last=False)
        return value
