"""What every frame source gives: a :class:`~vlaskills.types.Frame` that says what it is.

A camera is anything implementing :class:`FrameSource` — ``latest()`` returns a
Frame whose ``stamp_ns`` (capture time, integer nanoseconds since the epoch) and
``source`` (which image: ``"<origin>:<which>"``) name the image, so every result
can name it too. :func:`frame_ref` is that identity as JSON (the ``frame`` object
of an MCP tool result). The ROS node plugs its latest synchronised frame in the
same way::

    class RosLatestFrame:
        name = "robot"
        def latest(self) -> Frame: ...        # raise InputError(STALE_INPUT) if old
        def describe(self) -> dict[str, Any]: ...
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

from ..types import Frame

__all__ = ["FrameSource", "frame_ref"]


@runtime_checkable
class FrameSource(Protocol):
    """A camera: ``latest()`` returns its newest frame (thread-safe; may block briefly).

    It raises :class:`~vlaskills.failures.InputError` (code STALE_INPUT,
    NO_CAMERA_INFO, ...) when it has no usable frame; ``describe()`` is a JSON
    summary for capabilities. The frames' ``source`` starts with ``"<name>:"``.
    """

    name: str

    def latest(self) -> Frame: ...

    def describe(self) -> dict[str, Any]: ...


def frame_ref(frame: Frame) -> dict[str, Any]:
    """The frame's identity as JSON: ``id`` (its ``source``: "file:coffee.png",
    "camera:3 (0003.png)"), ``stamp`` (float seconds), ``stamp_ns`` (exact), ``source``
    (the origin: "file" or the camera's name, ``id`` up to its first ":"),
    ``frame_id``, ``size`` ([width, height] pixels) and ``depth`` (bool)."""
    origin = frame.source.partition(":")[0]
    return {
        "id": frame.source,
        "stamp": round(frame.stamp, 6),
        "stamp_ns": frame.stamp_ns,
        "source": origin,
        "frame_id": frame.frame_id,
        "size": [frame.width, frame.height],
        "depth": frame.depth is not None,
    }
