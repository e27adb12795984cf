"""A camera's latest-frame slot whose unregistered depth is registered when read.

Registering depth into the colour image costs 30-50 ms at 640x480
(:func:`vlaskills.sources.registration.register_depth`). Done in the camera
callbacks, it was paid for every pair at the camera's rate, whether or not a goal
or continuous mode ever read the frame, and it held up the callbacks behind it. So
the callbacks put a :class:`PendingFrame` (the colour frame, the raw depth and the
depth CameraInfo it paired with) and the first reader that takes it registers it,
once: the result is kept with that pending frame, so later reads of it (another
goal, continuous mode) reuse it. A pending frame that cannot be registered (no
transform) is skipped, as if it never came: readers get the newest frame that could.

Pure Python, no rclpy.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..types import CameraIntrinsics, Frame
from .sync import LatestSlot, Slotted

__all__ = ["FrameSlot", "PendingFrame", "RawDepth"]


@dataclass(frozen=True)
class RawDepth:
    """A paired depth image as received: on the depth camera's pixels."""

    array: np.ndarray  # HxW float32 metres
    intrinsics: CameraIntrinsics  # the depth CameraInfo when it paired
    frame_id: str  # the depth optical frame


class _Once:
    """A value computed at most once, by whichever thread asks first."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._done = False
        self._value: Frame | None = None

    def get(self, compute: Callable[[], Frame | None]) -> Frame | None:
        with self._lock:  # a second reader waits for the first one's result
            if not self._done:
                self._value = compute()
                self._done = True
            return self._value

    def failed(self) -> bool:
        """Computed, and nothing came of it."""
        with self._lock:
            return self._done and self._value is None


@dataclass(frozen=True, eq=False)
class PendingFrame(Frame):
    """A colour frame (its ``depth`` None) with the raw depth it paired with."""

    raw: RawDepth | None = None
    _registration: _Once = field(default_factory=_Once, repr=False)

    def registered(self, register: Callable[[PendingFrame], Frame | None]) -> Frame | None:
        """``register(self)`` on the first call, its result on every call."""
        return self._registration.get(lambda: register(self))

    def unusable(self) -> bool:
        return self._registration.failed()


Register = Callable[[PendingFrame], Frame | None]  # the frame with registered depth, or None


class FrameSlot(LatestSlot[Frame]):
    """:class:`LatestSlot` of frames whose :class:`PendingFrame` values are registered
    by ``register`` when read (``latest``, ``peek``, ``wait_newer``), once each."""

    def __init__(self, register: Register) -> None:
        super().__init__()
        self._register = register
        self._good_lock = threading.Lock()
        self._good: Slotted[Frame] | None = None  # the newest entry registered so far

    def latest(self) -> Slotted[Frame] | None:
        return self._usable(super().latest())

    def peek(self) -> Slotted[Frame] | None:
        return self._usable(super().peek())

    def wait_newer(
        self,
        seq: int,
        timeout: float,
        stop: Callable[[], bool] | None = None,
        poll: float = 0.05,
    ) -> Slotted[Frame] | None:
        deadline = time.monotonic() + timeout
        while True:
            left = max(deadline - time.monotonic(), 0.0)
            entry = super().wait_newer(seq, left, stop, poll)
            if entry is None:
                return None
            ready = self._ready(entry)
            if ready is not None:
                return ready
            seq = entry.seq  # its depth could not be registered: wait for a newer one

    def clear(self) -> None:
        super().clear()
        with self._good_lock:
            self._good = None

    def newest_received(self) -> float | None:
        """When the newest frame that is not known to be unusable arrived (monotonic s),
        without registering anything; it counts as taken, as ``latest`` does."""
        entry = super().latest()
        if entry is None:
            return None
        if isinstance(entry.value, PendingFrame) and entry.value.unusable():
            with self._good_lock:
                return None if self._good is None else self._good.received
        return entry.received

    def _usable(self, entry: Slotted[Frame] | None) -> Slotted[Frame] | None:
        """``entry`` ready to use, else the newest entry that was (None: none was)."""
        if entry is None:
            return None
        ready = self._ready(entry)
        if ready is not None:
            return ready
        with self._good_lock:
            return self._good

    def _ready(self, entry: Slotted[Frame]) -> Slotted[Frame] | None:
        pending = entry.value
        if not isinstance(pending, PendingFrame):
            return entry
        frame = pending.registered(self._register)
        if frame is None:
            return None
        ready = Slotted(entry.seq, frame, entry.received)
        with self._good_lock:
            if self._good is None or self._good.seq < ready.seq:
                self._good = ready
        return ready
