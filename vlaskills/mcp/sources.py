"""Where a tool call's frame comes from: files named in the call, or a camera.

A camera is anything implementing :class:`FrameSource` — one method,
``latest()``, returning a :class:`CapturedFrame` (the Frame plus the id and
source that every result names). This module provides a directory of images
replayed as a camera; :mod:`vlaskills.mcp.bag` a ROS 2 bag; the ROS node plugs
its latest synchronised frame in the same way::

    class RosLatestFrame:
        name = "robot"
        def latest(self) -> CapturedFrame: ...        # raise InputError(STALE_INPUT) if old
        def describe(self) -> dict[str, Any]: ...

    serve(perception, cameras={"robot": RosLatestFrame(node)})

Directory layout: ``NAME.png|.jpg`` colour images replayed in name order,
optional ``NAME_depth.png`` (16-bit, scaled by ``depth_scale``) or
``NAME_depth.npy`` (metres) beside each, and optional ``intrinsics.txt``
holding ``fx,fy,cx,cy``.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from ..failures import InputError
from ..io import load_frame
from ..types import Frame

__all__ = [
    "CapturedFrame",
    "DirectoryCamera",
    "FrameSource",
    "camera_for",
    "frame_from_arguments",
    "frame_from_files",
    "open_camera",
]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
DEFAULT_FRAME_ID = "camera_color_optical_frame"


@dataclass(frozen=True, eq=False)
class CapturedFrame:
    """A frame and where it came from.

    id: which image this is ("file:/abs/path.png", "camera:3 (0003.png)"); the
    capture time is ``frame.stamp`` (seconds since the epoch); source: "file"
    or the camera's name.
    """

    frame: Frame
    id: str
    source: str

    def ref(self) -> dict[str, Any]:
        """The ``frame`` object of a tool result."""
        return {
            "id": self.id,
            "stamp": round(self.frame.stamp, 6),
            "source": self.source,
            "frame_id": self.frame.frame_id,
            "size": [self.frame.width, self.frame.height],
            "depth": self.frame.depth is not None,
        }


@runtime_checkable
class FrameSource(Protocol):
    """A camera: ``latest()`` returns its newest frame (thread-safe; may block briefly).

    It raises :class:`InputError` (code STALE_INPUT, NO_CAMERA_INFO, ...) when
    it has no usable frame; ``describe()`` is a JSON summary for capabilities.
    """

    name: str

    def latest(self) -> CapturedFrame: ...

    def describe(self) -> dict[str, Any]: ...


def _intrinsics_text(values: Any) -> str | None:
    if values is None:
        return None
    return ",".join(str(float(v)) for v in values)


def frame_from_arguments(
    arguments: Mapping[str, Any],
    cameras: Mapping[str, FrameSource],
    image_root: Path | None = None,
) -> CapturedFrame:
    """The frame a tool call names: its ``image`` (+ depth) files, or a camera's latest.

    Without ``image`` or ``camera`` the only camera is used; a call that names
    no usable source is an InputError naming what to pass.
    """
    source = camera_for(arguments, cameras)
    if source is not None:
        return source.latest()
    return frame_from_files(arguments, image_root)


def camera_for(
    arguments: Mapping[str, Any], cameras: Mapping[str, FrameSource]
) -> FrameSource | None:
    """The camera a call names (or the only one when it names no image); None: files."""
    camera = arguments.get("camera")
    if arguments.get("image") is not None:
        if camera is not None:
            raise InputError("pass either image or camera, not both")
        return None
    if camera is None:
        if len(cameras) != 1:
            raise InputError(
                "no frame: pass image (a file path)"
                + (f" or camera (one of {', '.join(cameras)})" if cameras else ""),
                hints=("pass image=/path/to/photo.png",),
            )
        camera = next(iter(cameras))
    if camera not in cameras:
        raise InputError(f"unknown camera '{camera}'; known: {', '.join(cameras) or 'none'}")
    if arguments.get("depth") is not None or arguments.get("intrinsics") is not None:
        raise InputError("depth and intrinsics come with the camera; pass them with image")
    return cameras[camera]


def frame_from_files(arguments: Mapping[str, Any], image_root: Path | None = None) -> CapturedFrame:
    """The frame from the call's ``image``, ``depth``, ``intrinsics`` and ``depth_scale``."""
    path = _checked_path(str(arguments["image"]), image_root, "image")
    depth = arguments.get("depth")
    depth_path = None if depth is None else _checked_path(str(depth), image_root, "depth")
    frame = load_frame(
        path,
        depth_path,
        _intrinsics_text(arguments.get("intrinsics")),
        float(arguments.get("depth_scale", 0.001)),
    )
    frame = dataclasses.replace(frame, stamp=path.stat().st_mtime)
    return CapturedFrame(frame, f"file:{path}", "file")


def _checked_path(text: str, root: Path | None, what: str) -> Path:
    path = Path(text).expanduser()
    if not path.is_absolute():
        path = (root or Path.cwd()) / path
    path = path.resolve()
    if root is not None and not path.is_relative_to(root.resolve()):
        raise InputError(
            f"{what} path must be inside {root}", hints=(f"copy the file under {root}",)
        )
    if not path.is_file():
        raise InputError(
            f"{what} file {path} does not exist" if not path.exists() else f"{path} is not a file"
        )
    return path


@dataclass(frozen=True)
class _Entry:
    image: Path
    depth: Path | None


class DirectoryCamera:
    """A directory of images (and optional depth) replayed as a camera.

    ``fps`` 0 steps: every ``latest()`` returns the next frame (in name order,
    looping), so a run is reproducible. ``fps`` > 0 replays on the wall clock
    like a live camera: ``latest()`` is the frame due now.
    """

    def __init__(
        self,
        path: str | Path,
        name: str = "camera",
        *,
        fps: float = 0.0,
        depth_scale: float = 0.001,
        intrinsics: str | None = None,
        frame_id: str = DEFAULT_FRAME_ID,
    ) -> None:
        self.path = Path(path)
        self.name = name
        self.fps = fps
        self.depth_scale = depth_scale
        self.frame_id = frame_id
        if not self.path.is_dir():
            raise InputError(f"camera directory {self.path} does not exist")
        self.entries = self._scan()
        if not self.entries:
            raise InputError(
                f"camera directory {self.path} has no images ({', '.join(IMAGE_SUFFIXES)})"
            )
        k_file = self.path / "intrinsics.txt"
        self.intrinsics = intrinsics or (k_file.read_text().strip() if k_file.exists() else None)
        self._lock = threading.Lock()
        self._next = 0
        self._start = time.time()
        self._cache: tuple[int, Frame] | None = None

    def _scan(self) -> list[_Entry]:
        entries = []
        for image in sorted(self.path.iterdir()):
            if image.suffix.lower() not in IMAGE_SUFFIXES or image.stem.endswith("_depth"):
                continue
            depth = next(
                (
                    d
                    for d in (image.with_name(f"{image.stem}_depth{s}") for s in (".png", ".npy"))
                    if d.exists()
                ),
                None,
            )
            entries.append(_Entry(image, depth))
        return entries

    def latest(self) -> CapturedFrame:
        with self._lock:
            now = time.time()
            if self.fps > 0:
                tick = int((now - self._start) * self.fps)
                index, stamp = tick % len(self.entries), self._start + tick / self.fps
            else:
                index, stamp = self._next, now
                self._next = (self._next + 1) % len(self.entries)
            frame = self._load(index)
        entry = self.entries[index]
        return CapturedFrame(
            dataclasses.replace(frame, stamp=stamp),
            f"{self.name}:{index} ({entry.image.name})",
            self.name,
        )

    def _load(self, index: int) -> Frame:
        if self._cache is not None and self._cache[0] == index:
            return self._cache[1]
        entry = self.entries[index]
        # intrinsics without depth are still the camera's (relations, pixel rays)
        frame = load_frame(
            entry.image,
            entry.depth,
            self.intrinsics,
            self.depth_scale,
            self.frame_id,
        )
        self._cache = (index, frame)
        return frame

    def describe(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "kind": "directory",
            "path": str(self.path),
            "frames": len(self.entries),
            "with_depth": sum(e.depth is not None for e in self.entries),
            "intrinsics": self.intrinsics is not None,
            "mode": f"replay at {self.fps:g} fps" if self.fps > 0 else "next frame per call",
        }


def open_camera(
    path: str | Path,
    name: str = "camera",
    *,
    fps: float = 0.0,
    depth_scale: float = 0.001,
    intrinsics: str | None = None,
) -> FrameSource:
    """A camera for ``--camera PATH``: a directory of images, or a ROS 2 bag (.mcap, .db3, dir)."""
    path = Path(path)
    from .bag import BagCamera, is_bag

    if is_bag(path):
        return BagCamera(path, name, fps=fps, depth_scale=depth_scale, intrinsics=intrinsics)
    return DirectoryCamera(path, name, fps=fps, depth_scale=depth_scale, intrinsics=intrinsics)
