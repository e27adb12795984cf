"""Where a tool call's frame comes from: files named in the call, or a camera.

A camera is any :class:`vlaskills.sources.FrameSource` — ``latest()`` returns a
Frame whose ``source`` and ``stamp_ns`` every result names
(:func:`vlaskills.sources.frame_ref`). ``--camera PATH`` opens a directory of
images (:class:`vlaskills.sources.DirectoryCamera`) or a ROS 2 bag
(:class:`vlaskills.sources.BagCamera`). A call that names no camera uses the first.

A *live* camera (:class:`LiveSource`, e.g. the ROS node's cameras under
``vlaskills ros --mcp``, :mod:`vlaskills.live`) also answers :meth:`LiveSource.capture`
for a :class:`FrameRequest`: the latest frame when it is recent enough, else the
next one to arrive, or with ``fresh`` the first frame taken after the call began —
waiting as the camera's own rules say (the ROS node's ``max_frame_age`` and
``frame_timeout``), and answering a :class:`~vlaskills.failures.SkillFailure`
(STALE_INPUT naming what is missing, CANCELLED) rather than raising. It may hand the
camera → base transform valid for that frame with it (:class:`Captured`).

File access (``image``/``depth`` in a call) is confined: a server reads files
only under its ``image_root`` (paths resolved, symlinks included, and kept
inside it), or anywhere when started with the explicit ``allow_any_path``
opt-out; with neither it reads no files at all (cameras only). A file that is
absent, unreadable or not a regular file gets one error text (no existence
oracle), and errors echo only the path the client sent, capped in length. A
file frame's ``source`` is ``"file:<path as sent>"`` (never the resolved path)
and its ``stamp_ns`` the file's modification time.
"""

from __future__ import annotations

import math
import os
import stat
import threading
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from ..config import FramesConfig
from ..failures import InputError, SkillFailure
from ..hints import Hint
from ..io import check_intrinsics_values
from ..sources import BagCamera, DirectoryCamera, FrameSource, is_bag, load_frame
from ..types import Frame

__all__ = [
    "Captured",
    "DirectoryCamera",
    "FrameRequest",
    "FrameSource",
    "LiveSource",
    "camera_for",
    "frame_from_arguments",
    "frame_from_files",
    "open_camera",
]

MAX_ECHO_CHARS = 200  # the longest piece of a client's value an error quotes back


def short(value: Any, limit: int = MAX_ECHO_CHARS) -> str:
    """``value`` as text, cut to ``limit`` characters with an ellipsis."""
    text = value if isinstance(value, str) else repr(value)
    return text if len(text) <= limit else text[:limit] + "…"


@dataclass(frozen=True)
class FrameRequest:
    """What a call asks of a live camera.

    ``fresh``: the first frame that arrives after the call began (else the latest one
    when it is recent enough); ``needs_depth``: the skill uses depth (else a colour
    image alone will do when no colour+depth pair is recent); ``cancel``: set when the
    call is cancelled or timed out (stop waiting).
    """

    fresh: bool = False
    needs_depth: bool = True
    cancel: threading.Event | None = None


@dataclass(frozen=True)
class Captured:
    """A live camera's frame, with the camera → base transform valid at its stamp
    (None: the config's ``frames``)."""

    frame: Frame
    frames: FramesConfig | None = None


@runtime_checkable
class LiveSource(FrameSource, Protocol):
    """A camera that waits for frames (thread-safe): :meth:`capture` blocks until a frame
    fits the request or the camera's own timeout passes."""

    def capture(self, request: FrameRequest) -> Captured | SkillFailure: ...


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
) -> Frame:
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
    """The camera a call names (the first one when it names neither camera nor image);
    None: files."""
    camera = arguments.get("camera")
    if arguments.get("image") is not None:
        if camera is not None:
            raise InputError("pass either image or camera, not both")
        return None
    if camera is None:
        if not cameras:
            raise InputError(
                "no frame: pass image (a file path)",
                hints=(Hint.fix_input("pass image=/path/to/photo.png", "image"),),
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
) -> Frame:
    """The frame from the call's ``image``, ``depth``, ``intrinsics`` and ``depth_scale``."""
    sent = str(arguments["image"])
    path = checked_path(sent, image_root, "image", allow_any_path=allow_any_path)
    depth = arguments.get("depth")
    depth_path = None
    if depth is not None:
        depth_path = checked_path(str(depth), image_root, "depth", allow_any_path=allow_any_path)
    try:
        # the source names the file as the client sent it: a result never reveals the
        # resolved path
        return load_frame(
            path,
            depth_path,
            _intrinsics_text(arguments.get("intrinsics")),
            _depth_scale(arguments.get("depth_scale", 0.001)),
            source=f"file:{short(sent)}",
        )
    except InputError as exc:  # quote what the client sent, never the resolved path
        message = exc.message
        for resolved, given in ((path, sent), (depth_path, str(depth))):
            if resolved is not None:  # io quotes a long path cut to MAX_ECHO_CHARS
                for form in (str(resolved), short(str(resolved))):
                    message = message.replace(form, short(given))
        raise InputError(message, exc.hints, exc.code) from None
    except OSError:
        raise _unreadable("image", sent) from None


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
            hints=(Hint.fix_input("0.001 for a 16-bit PNG in millimetres", "depth"),),
        )
    return scale


def _unreadable(what: str, sent: str) -> InputError:
    """The one answer for a file that is absent, unreadable, special or unresolvable."""
    return InputError(
        f"{what} file {short(sent)!r} is absent or not a readable file",
        hints=(Hint.fix_input("pass a path to an existing image file", "image"),),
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
                Hint.fix_input("use a camera (see capabilities)", "camera"),
                Hint.fix_setup(
                    "vlaskills serve --image-root DIR",
                    "restart the server with --image-root DIR to read files under DIR",
                ),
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
        hints=(Hint.fix_input("pass a path relative to the image root", "image"),),
    )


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
    if is_bag(path):
        return BagCamera(path, name, fps=fps, depth_scale=depth_scale, intrinsics=intrinsics)
    return DirectoryCamera(path, name, fps=fps, depth_scale=depth_scale, intrinsics=intrinsics)
