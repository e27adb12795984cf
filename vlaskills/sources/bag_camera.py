"""A ROS 2 bag replayed as a camera: a :class:`~vlaskills.sources.bags.BagReader`'s
synchronised frames served one per ``latest()`` (stepping) or at the recorded pace."""

from __future__ import annotations

import bisect
import threading
import time
from pathlib import Path
from typing import Any

from ..failures import FailureCode, InputError
from ..hints import Hint
from ..types import Frame
from .bags import CAMERA_INFO, DEFAULT_MAX_SKEW, BagReader

__all__ = ["BagCamera"]


class BagCamera:
    """A recorded camera: a :class:`BagReader`'s frames served as a FrameSource.

    ``fps`` 0 steps through the frames, one per ``latest()`` (looping); ``fps`` > 0
    replays at the recorded pace (the value only switches the mode). A frame with
    depth but no intrinsics is InputError NO_CAMERA_INFO.
    """

    def __init__(
        self,
        path: str | Path,
        name: str = "camera",
        *,
        fps: float = 0.0,
        depth_scale: float = 0.001,
        intrinsics: str | None = None,
        max_skew: float = DEFAULT_MAX_SKEW,
    ) -> None:
        self.name, self.fps = name, fps
        self.reader = BagReader(
            path, name=name, depth_scale=depth_scale, max_skew=max_skew, intrinsics=intrinsics
        )
        try:
            self._sets = self.reader.sets()
            if not self._sets:
                raise InputError(
                    f"bag {self.reader.path} has no frame: no {self.reader.color_topic} image"
                    + (
                        f" with a {self.reader.depth_topic} image within {max_skew:g} s"
                        if self.reader.depth_topic
                        else ""
                    )
                )
        except BaseException:
            self.reader.close()
            raise
        self._times = [s.colour for s in self._sets]
        self._lock = threading.Lock()
        self._next, self._start = 0, time.time()

    def latest(self) -> Frame:
        with self._lock:
            if self.fps > 0:  # recorded pace: the newest frame recorded by this point of replay
                span = max(self._times[-1] - self._times[0], 1)
                due = self._times[0] + int((time.time() - self._start) * 1e9) % span
                index = max(bisect.bisect_right(self._times, due) - 1, 0)
            else:
                index, self._next = self._next, (self._next + 1) % len(self._sets)
            frame = self.reader.frame(index)
        if frame.depth is not None and frame.intrinsics is None:
            why = next((p for p in self.reader.problems if p.startswith(f"frame {index}:")), "")
            raise InputError(
                f"bag {self.reader.path} has depth but no {CAMERA_INFO} that fits"
                + (f" ({why})" if why else ""),
                hints=(Hint.fix_input("pass --intrinsics fx,fy,cx,cy", "intrinsics"),),
                code=FailureCode.NO_CAMERA_INFO,
            )
        return frame

    def describe(self) -> dict[str, Any]:
        reader = self.reader
        return {
            "name": self.name,
            "kind": "rosbag",
            "path": str(reader.path),
            "frames": len(self._sets),
            "colour_topic": reader.color_topic,
            "depth_topic": reader.depth_topic or None,
            "max_skew_s": reader.max_skew,
            "intrinsics": reader.has_camera_info or bool(reader.intrinsics_text),
            "mode": "recorded pace" if self.fps > 0 else "next frame per call",
        }

    def close(self) -> None:
        self.reader.close()

    def __enter__(self) -> BagCamera:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
