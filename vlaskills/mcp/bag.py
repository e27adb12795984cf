"""A ROS 2 bag (mcap or sqlite3) replayed as a camera, read with ``rosbags`` (pure Python).

Topics are found by type: the ``sensor_msgs/msg/Image`` topic whose name
contains "depth" is the depth stream, another Image topic the colour stream,
and the first ``sensor_msgs/msg/CameraInfo`` gives the intrinsics. Each
colour frame is paired with the depth image nearest in time (within
``max_depth_skew`` seconds). Encodings: rgb8, bgr8, rgba8, bgra8, mono8 for
colour; 16UC1/mono16 (scaled by ``depth_scale``) and 32FC1 (metres) for depth.
"""

from __future__ import annotations

import bisect
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..failures import FailureCode, InputError
from ..io import parse_intrinsics
from ..ros.conversions import depth_from_image, rgb_from_image
from ..types import CameraIntrinsics, Frame
from .sources import DEFAULT_FRAME_ID, CapturedFrame

__all__ = ["BagCamera", "is_bag"]

IMAGE = "sensor_msgs/msg/Image"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"


def is_bag(path: Path) -> bool:
    """A ROS 2 bag: an .mcap/.db3 file, or a directory holding metadata.yaml."""
    return path.suffix in (".mcap", ".db3") or (path / "metadata.yaml").exists()


def _stamp(msg: Any) -> float:
    return float(msg.header.stamp.sec) + float(msg.header.stamp.nanosec) * 1e-9


class BagCamera:
    """A recorded camera: colour (+ depth, + CameraInfo) topics of a ROS 2 bag.

    ``fps`` 0 steps through the colour frames, one per ``latest()`` (looping);
    ``fps`` > 0 replays at the recorded pace (the value only switches the mode).
    """

    def __init__(
        self,
        path: str | Path,
        name: str = "camera",
        *,
        fps: float = 0.0,
        depth_scale: float = 0.001,
        intrinsics: str | None = None,
        max_depth_skew: float = 0.05,
    ) -> None:
        try:
            from rosbags.highlevel import AnyReader
        except ImportError as exc:
            raise InputError(
                "replaying a bag needs the rosbags package", hints=("pip install rosbags",)
            ) from exc
        self.path, self.name, self.fps = Path(path), name, fps
        self.depth_scale, self.intrinsics_text = depth_scale, intrinsics
        self.max_depth_skew = max_depth_skew
        bag_path = self.path.parent if self.path.suffix in (".mcap", ".db3") else self.path
        self._reader = AnyReader([bag_path])
        self._reader.open()
        try:
            self._index()
        except BaseException:
            self._reader.close()
            raise
        self._lock = threading.Lock()
        self._next, self._start = 0, time.time()

    def _index(self) -> None:
        images = [c for c in self._reader.connections if c.msgtype == IMAGE]
        depth = [c for c in images if "depth" in c.topic]
        colour = [c for c in images if "depth" not in c.topic]
        if not colour:
            raise InputError(f"bag {self.path} has no colour {IMAGE} topic")
        self._colour, self._depth = colour[0], depth[0] if depth else None
        self._k = self._camera_info()
        self._colour_times = [t for _, t, _ in self._reader.messages(connections=[self._colour])]
        self._depth_times = (
            [t for _, t, _ in self._reader.messages(connections=[self._depth])]
            if self._depth
            else []
        )

    def _camera_info(self) -> tuple[float, float, float, float] | None:
        infos = [c for c in self._reader.connections if c.msgtype == CAMERA_INFO]
        for connection, _, raw in self._reader.messages(connections=infos):
            k = self._reader.deserialize(raw, connection.msgtype).k  # type: ignore[attr-defined]
            return float(k[0]), float(k[4]), float(k[2]), float(k[5])
        return None

    def _message(self, connection: Any, t: int) -> Any:
        for conn, _, raw in self._reader.messages(connections=[connection], start=t, stop=t + 1):
            return self._reader.deserialize(raw, conn.msgtype)
        raise InputError(f"bag {self.path}: no message at {t} ns on {connection.topic}")

    def latest(self) -> CapturedFrame:
        with self._lock:
            n = len(self._colour_times)
            if self.fps > 0:  # recorded pace: the newest frame recorded by this point of replay
                elapsed = int((time.time() - self._start) * 1e9) % max(
                    self._colour_times[-1] - self._colour_times[0], 1
                )
                due = self._colour_times[0] + elapsed
                index = max(bisect.bisect_right(self._colour_times, due) - 1, 0)
            else:
                index, self._next = self._next, (self._next + 1) % n
            frame = self._frame(index)
        return CapturedFrame(frame, f"{self.name}:{index} ({self._colour.topic})", self.name)

    def _frame(self, index: int) -> Frame:
        msg = self._message(self._colour, self._colour_times[index])
        rgb = rgb_from_image(msg)  # checks encoding, step and size
        h, w = rgb.shape[:2]
        depth = self._depth_near(self._colour_times[index], (h, w))
        k: CameraIntrinsics | None = None
        if self.intrinsics_text:
            k = parse_intrinsics(self.intrinsics_text, w, h)
        elif self._k is not None:
            k = CameraIntrinsics(*self._k, width=w, height=h)
        if depth is not None and k is None:
            raise InputError(
                f"bag {self.path} has depth but no {CAMERA_INFO}",
                hints=("pass --intrinsics fx,fy,cx,cy",),
                code=FailureCode.NO_CAMERA_INFO,
            )
        frame_id = str(msg.header.frame_id) or DEFAULT_FRAME_ID
        return Frame(rgb=rgb, depth=depth, intrinsics=k, frame_id=frame_id, stamp=_stamp(msg))

    def _depth_near(self, t: int, shape: tuple[int, int]) -> np.ndarray | None:
        if self._depth is None or not self._depth_times:
            return None
        i = bisect.bisect_left(self._depth_times, t)
        near = min(
            (j for j in (i - 1, i) if 0 <= j < len(self._depth_times)),
            key=lambda j: abs(self._depth_times[j] - t),
        )
        if abs(self._depth_times[near] - t) > self.max_depth_skew * 1e9:
            return None
        msg = self._message(self._depth, self._depth_times[near])
        depth = depth_from_image(msg, self.depth_scale)
        if depth.shape != shape:
            raise InputError(f"bag {self.path}: depth {depth.shape} does not match colour {shape}")
        return depth

    def describe(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "kind": "rosbag",
            "path": str(self.path),
            "frames": len(self._colour_times),
            "colour_topic": self._colour.topic,
            "depth_topic": None if self._depth is None else self._depth.topic,
            "intrinsics": self._k is not None or bool(self.intrinsics_text),
            "mode": "recorded pace" if self.fps > 0 else "next frame per call",
        }

    def close(self) -> None:
        self._reader.close()

    def __enter__(self) -> BagCamera:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
