"""A 3D box around a mask's depth points: what ``vision_msgs/Detection3D.bbox`` carries.

The mask's pixels with a valid depth reading are back-projected into the camera
optical frame (REP-103: x right, y down, z forward, metres); along each of the
frame's three axes the box spans the ``low``-th to ``high``-th percentile of the
points (default 5 and 95: a few stray readings on the mask's rim, from the
background or a neighbour, do not stretch it). The box is axis-aligned in the
optical frame (orientation identity); ``centre`` is the middle of the percentile
range, ``size`` its full extent per axis.

A camera sees only the near side of an object: the box bounds the *visible
surface*, so its z extent is the depth spread of that surface (about half of a
cylinder's diameter, the front face of a box seen head on) and its centre lies
that much nearer than the object's centre. A mask with fewer than ``min_points``
valid readings has no box (None): its 3D is unknown.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..types import CameraIntrinsics
from .geometry import backproject, valid_depth_mask

__all__ = ["Box3D", "mask_box3d"]


@dataclass(frozen=True)
class Box3D:
    """Axis-aligned box in the camera optical frame: centre and full size (metres)."""

    centre: tuple[float, float, float]
    size: tuple[float, float, float]
    points: int  # valid depth readings it was made from


def mask_box3d(
    depth: np.ndarray,
    intrinsics: CameraIntrinsics,
    mask: np.ndarray,
    *,
    min_depth: float,
    max_depth: float,
    min_points: int = 30,
    low: float = 5.0,
    high: float = 95.0,
) -> Box3D | None:
    """The percentile box of ``mask``'s valid depth points, or None below ``min_points``.

    depth: (H, W) metres registered to the mask's pixels; mask: (H, W) bool;
    readings outside [min_depth, max_depth] are not used.
    """
    if not 0.0 <= low < high <= 100.0:
        raise ValueError(f"percentiles: expected 0 <= low < high <= 100, got {low}, {high}")
    usable = mask & valid_depth_mask(depth, min_depth, max_depth)
    count = int(np.count_nonzero(usable))
    if count < max(min_points, 1):
        return None
    points = backproject(depth, intrinsics, usable)
    lo, hi = np.percentile(points, [low, high], axis=0)
    centre, size = (lo + hi) / 2, hi - lo
    return Box3D(
        (float(centre[0]), float(centre[1]), float(centre[2])),
        (float(size[0]), float(size[1]), float(size[2])),
        count,
    )
