"""Drawing results onto images: boxes, masks, labels, scores and pose axes."""

from __future__ import annotations

import numpy as np

from .perception.geometry import quaternion_to_rotation
from .skills.find_object import FindResult
from .types import CameraIntrinsics

__all__ = ["annotate"]

_TARGET = (0, 255, 0)
_CANDIDATE = (255, 200, 0)
_AXES = ((255, 0, 0), (0, 255, 0), (0, 0, 255))  # x red, y green, z blue (RViz colours)


def annotate(
    rgb: np.ndarray, result: FindResult, intrinsics: CameraIntrinsics | None = None
) -> np.ndarray:
    """A copy of ``rgb`` (HxWx3 uint8) with the result drawn on it."""
    import cv2

    canvas = rgb.copy()
    for found in reversed(result.candidates):  # the target last, on top
        colour = _TARGET if found is result.target else _CANDIDATE
        tint = np.zeros_like(canvas)
        tint[found.mask] = colour
        canvas = np.where(
            found.mask[:, :, None], cv2.addWeighted(canvas, 0.6, tint, 0.4, 0), canvas
        )
        x1, y1, x2, y2 = (round(v) for v in found.bbox)
        cv2.rectangle(canvas, (x1, y1), (x2, y2), colour, 2)
        text = f"{found.label} {found.score:.2f}"
        cv2.putText(
            canvas,
            text,
            (x1 + 2, max(y1 - 6, 12)),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.5,
            colour,
            1,
            cv2.LINE_AA,
        )
    pose = result.target.pose
    if pose is not None and intrinsics is not None:
        _draw_axes(
            canvas,
            pose.position,
            quaternion_to_rotation(pose.orientation),
            intrinsics,
            length=max(max(pose.extents) / 2, 0.03),
        )
    return canvas


def _draw_axes(
    canvas: np.ndarray,
    position: tuple[float, float, float],
    rotation: np.ndarray,
    k: CameraIntrinsics,
    length: float,
) -> None:
    import cv2

    origin = np.asarray(position)
    points = [origin] + [origin + rotation[:, i] * length for i in range(3)]
    if any(p[2] <= 1e-3 for p in points):
        return
    pixels = [(int(k.fx * p[0] / p[2] + k.cx), int(k.fy * p[1] / p[2] + k.cy)) for p in points]
    for i, colour in enumerate(_AXES):
        cv2.arrowedLine(canvas, pixels[0], pixels[i + 1], colour, 2, cv2.LINE_AA, tipLength=0.15)
