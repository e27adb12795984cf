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

File access (``image``/``depth`` in a call) is confined: a server reads files
only under its ``image_root`` (paths resolved, symlinks included, and kept
inside it), or anywhere when started with the explicit ``allow_any_path``
opt-out; with neither it reads no files at all (cameras only). A file that is
absent, unreadable or not a regular file gets one error text (no existence
oracle), and errors echo only the path the client sent, capped in length.
"""

from __future__ import annotations

import dataclasses
import math
import os
import stat
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from ..failures import InputError
from ..io import check_intrinsics_values, load_frame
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

    id: which image this is ("file:<path as sent>", "camera:3 (0003.png)"); the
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


MAX_ECHO_CHARS = 200  # the longest piece of a client's value an error quotes back


def short(value: Any, limit: int = MAX_ECHO_CHARS) -> str:
    """``value`` as text, cut to ``limit`` characters with an ellipsis."""
    text = value if isinstance(value, str) else repr(value)
    return text if len(text) <= limit else text[:limit] + "…"


def _intrinsics_text(values: Any) -> str | None:
    if values is None:
        return None
    if not isinstance(values, (list, tuple)):
        raise InputError(f"intrinsics: expected [fx, fy, cx, cy], got {short(values)}")
    # 10**400 (a JSON integer float() cannot hold), 1e308, 1e-300: INVALID_INPUT here
    return ",".join(repr(v) for v in check_intrinsics_values(values, "intrinsics"))


def frame_from_arguments(
    arguments: Mapping[str, Any],
    cameras: Mapping[str, FrameSource],
    image_root: Path | None = None,
    *,
    allow_any_path: bool = False,
) -> CapturedFrame:
    """The frame a tool call names: its ``image`` (+ depth) files, or a camera's latest.

    Without ``image`` or ``camera`` the only camera is used; a call that names
    no usable source is an InputError naming what to pass. Files are read only
    under ``image_root``, or anywhere with ``allow_any_path``; with neither, not at all.
    """
    source = camera_for(arguments, cameras)
    if source is not None:
        return source.latest()
    return frame_from_files(arguments, image_root, allow_any_path=allow_any_path)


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


def frame_from_files(
    arguments: Mapping[str, Any],
    image_root: Path | None = None,
    *,
    allow_any_path: bool = False,
) -> CapturedFrame:
    """The frame from the call's ``image``, ``depth``, ``intrinsics`` and ``depth_scale``."""
    sent = str(arguments["image"])
    path = checked_path(sent, image_root, "image", allow_any_path=allow_any_path)
    depth = arguments.get("depth")
    depth_path = None
    if depth is not None:
        depth_path = checked_path(str(depth), image_root, "depth", allow_any_path=allow_any_path)
    try:
        frame = load_frame(
            path,
            depth_path,
            _intrinsics_text(arguments.get("intrinsics")),
            _depth_scale(arguments.get("depth_scale", 0.001)),
        )
        stamp = path.stat().st_mtime
    except InputError as exc:  # quote what the client sent, never the resolved path
        message = exc.message
        for resolved, given in ((path, sent), (depth_path, str(depth))):
            if resolved is not None:  # io quotes a long path cut to MAX_ECHO_CHARS
                for form in (str(resolved), short(str(resolved))):
                    message = message.replace(form, short(given))
        raise InputError(message, exc.hints, exc.code) from None
    except OSError:
        raise _unreadable("image", sent) from None
    frame = dataclasses.replace(frame, stamp=stamp)
    # the id names the file as the client sent it: a result never reveals the resolved path
    return CapturedFrame(frame, f"file:{short(sent)}", "file")


MAX_DEPTH_SCALE = 1000.0  # metres per depth unit, as the command line's --depth-scale


def _depth_scale(value: Any) -> float:
    """A positive finite ``depth_scale`` of at most ``MAX_DEPTH_SCALE`` (10**400: InputError)."""
    try:
        scale = float(value)
    except (TypeError, ValueError, OverflowError):
        scale = math.nan
    if isinstance(value, bool) or not (0.0 < scale <= MAX_DEPTH_SCALE):
        raise InputError(
            f"depth_scale: expected a number > 0 and <= {MAX_DEPTH_SCALE:g}, got {short(value)}",
            hints=("0.001 for a 16-bit PNG in millimetres",),
        )
    return scale


def _unreadable(what: str, sent: str) -> InputError:
    """The one answer for a file that is absent, unreadable, special or unresolvable."""
    return InputError(
        f"{what} file {short(sent)!r} is absent or not a readable file",
        hints=("pass a path to an existing image file",),
    )


def checked_path(text: str, root: Path | None, what: str, *, allow_any_path: bool = False) -> Path:
    """The resolved path of a client's ``text``, or InputError.

    Relative paths resolve under ``root`` (else the working directory, with
    ``allow_any_path``); the resolved path (symlinks followed) must stay inside
    ``root``. Absent, unreadable, non-regular and unresolvable paths (a symlink
    loop, a name too long, a NUL) all get the same error text.
    """
    if root is None and not allow_any_path:
        raise InputError(
            f"this server reads no {what} files: it was started without --image-root",
            hints=(
                "use a camera (see capabilities)",
                "restart the server with --image-root DIR to read files under DIR",
            ),
        )
    if "\x00" in text:
        raise InputError(f"{what} path holds a NUL character")
    base = root.resolve() if root is not None else Path.cwd()
    joined = Path(os.path.normpath(base / text))  # lexical: no file system touched yet
    if root is not None and not joined.is_relative_to(base):
        raise _outside(what, text, root)
    try:
        resolved = joined.resolve()  # symlinks of the part that exists
    except (OSError, RuntimeError, ValueError):  # loop, name too long, ...
        raise _unreadable(what, text) from None
    if root is not None and not resolved.is_relative_to(base):
        raise _outside(what, text, root)  # a symlink inside the root pointing out of it
    try:
        info = os.stat(resolved)
    except (OSError, ValueError):
        raise _unreadable(what, text) from None
    if not stat.S_ISREG(info.st_mode) or not os.access(resolved, os.R_OK):
        raise _unreadable(what, text)
    return resolved


def _outside(what: str, text: str, root: Path) -> InputError:
    return InputError(
        f"{what} path {short(text)!r} is outside the server's image root",
        hints=("pass a path relative to the image root",),
    )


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
