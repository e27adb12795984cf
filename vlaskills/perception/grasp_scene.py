"""What a parallel-jaw grasp may hit: the support an object rests on and what stands near it.

:func:`scene_around` gathers, from the frame's depth, the support under the object (the
nearest roughly horizontal :class:`~.support.Surface` below its points) and the depth
points near the object that are not in its mask (nor on that support): a neighbouring
object, a wall, anything the fingers or the palm could meet. Points inside a known
neighbour's box carry its label; the rest are "unlabelled points".

:func:`collisions` tests a gripper pose against them. The gripper frame is the one of
``propose_grasp``: z the approach, y the closing direction, x = y x z. Each finger is
a box ``finger_width`` (x) by ``finger_thickness`` (y) by ``finger_length`` (z), its
inner face at ``opening / 2`` from the grasp point and its tip ``finger_width / 2``
past it; the palm spans both fingers behind them, ``finger_thickness`` deep. Fingers
and palm sweep back along the approach by ``travel`` (the pre-grasp distance): what
lies in that volume would be hit on the way in. The support is a plane: the fingers'
lowest corner must stay ``support_margin`` above it (:func:`support_clearance`).

Points are metres in the camera optical frame; ``up`` is a unit vector in it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..types import Frame
from .geometry import pixel_points, valid_depth_mask
from .support import Surface, find_supports

__all__ = [
    "SUPPORT",
    "UNLABELLED",
    "Collision",
    "GraspScene",
    "Gripper",
    "SceneObstacle",
    "collisions",
    "finger_corners",
    "scene_around",
    "support_clearance",
]

UNLABELLED = "unlabelled points"
SUPPORT = "support surface"
_MASK_GROW_PX = 3  # the mask's own edge pixels (mixed depth) are no obstacle
_SUPPORT_BAND_M = 0.01  # points this close above the support are the support itself
_MAX_SUPPORT_TILT_DEG = 30.0  # a support is within this of horizontal
_STRIDE = 2  # obstacle points: every other pixel is plenty for a centimetre-sized finger


@dataclass(frozen=True)
class Gripper:
    """A parallel-jaw gripper at one opening (metres)."""

    opening: float
    finger_width: float
    finger_thickness: float
    finger_length: float
    travel: float = 0.0


@dataclass(frozen=True, eq=False)
class SceneObstacle:
    """Depth points of one thing near the object: (N, 3) metres and their (N, 2) pixels."""

    what: str
    bbox: tuple[float, float, float, float] | None
    points: np.ndarray
    pixels: np.ndarray


@dataclass(frozen=True, eq=False)
class GraspScene:
    """The support under an object (plane n.p + d = 0, n up; None: none found), the
    object's top height above it (metres) and the obstacles near it."""

    support_normal: np.ndarray | None
    support_offset: float
    object_top: float
    obstacles: tuple[SceneObstacle, ...] = field(default_factory=tuple)

    def height(self, points: np.ndarray) -> np.ndarray:
        """(N,) metres above the support of (N, 3) points (+inf without a support)."""
        points = np.atleast_2d(points)
        if self.support_normal is None:
            return np.full(len(points), np.inf)
        return np.asarray(points @ self.support_normal + self.support_offset)


@dataclass(frozen=True)
class Collision:
    """What a grasp would hit: what (a label, "support surface" or "unlabelled points"),
    its pixel box, the nearest point hit (metres, camera frame), the room it leaves
    (clearance_m: beside the object along the closing direction, or the fingertips'
    height above a support, negative below it) and which part hits it."""

    what: str
    bbox: tuple[float, float, float, float] | None
    where: tuple[float, float, float]
    clearance_m: float
    part: str  # "fingers" | "palm" | "fingertips"
    points: int = 0

    def to_json(self) -> dict[str, Any]:
        return {
            "what": self.what,
            "bbox": None if self.bbox is None else [round(v, 1) for v in self.bbox],
            "where": [round(v, 4) for v in self.where],
            "clearance_mm": round(self.clearance_m * 1000, 1),
            "part": self.part,
            "points": self.points,
        }


def _support_under(
    surfaces: Sequence[Surface], points: np.ndarray, up: np.ndarray | None
) -> tuple[np.ndarray, float] | None:
    """The nearest roughly horizontal plane below ``points``: (normal up, offset)."""
    best: tuple[float, np.ndarray, float] | None = None
    for surface in surfaces:
        normal, offset = surface.normal, surface.offset
        if up is not None:
            if normal @ up < 0:
                normal, offset = -normal, -offset
            if float(normal @ up) < math.cos(math.radians(_MAX_SUPPORT_TILT_DEG)):
                continue
        elif surface.kind != "horizontal":
            continue
        heights = points @ normal + offset
        low = float(np.percentile(heights, 2))
        if float(np.median(heights)) <= 0 or low < -0.02:
            continue  # not below the object
        if best is None or low < best[0]:
            best = (low, normal, offset)
    return None if best is None else (best[1], best[2])


def scene_around(
    frame: Frame,
    mask: np.ndarray,
    centre: Sequence[float],
    reach_m: float,
    neighbours: Sequence[tuple[str, tuple[float, float, float, float]]] = (),
    *,
    up: np.ndarray | None = None,
    supports: Sequence[Surface] | None = None,
) -> GraspScene:
    """The grasp scene around the object under ``mask`` ((H, W) bool) at ``centre``.

    reach_m: obstacle points farther than this from the centre are ignored (a grasp's
    fingers, palm and approach stay within it). neighbours: (label, pixel xyxy box) of
    the other things seen. supports: the frame's surfaces when the caller has them.
    """
    import cv2

    assert frame.depth is not None and frame.intrinsics is not None
    k = frame.intrinsics
    depth = np.asarray(frame.depth, np.float32)
    valid = valid_depth_mask(depth)
    mask = np.asarray(mask, bool)
    v, u = np.nonzero(mask & valid)
    if len(v) == 0:
        return GraspScene(None, 0.0, 0.0)
    obj = pixel_points(u, v, depth[v, u], k)
    if supports is None:
        supports = find_supports(depth, k, valid=valid)
    under = _support_under(supports, obj, up)
    normal, offset = (None, 0.0) if under is None else under
    top = 0.0 if normal is None else float(np.percentile(obj @ normal + offset, 98))
    # a window around the mask that holds everything within reach_m of the centre
    middle = np.asarray(centre, float)
    grow = int(math.ceil(reach_m * max(k.fx, k.fy) / max(float(middle[2]) - reach_m, 0.05)))
    h, w = depth.shape
    y1, y2 = max(int(v.min()) - grow, 0), min(int(v.max()) + grow + 1, h)
    x1, x2 = max(int(u.min()) - grow, 0), min(int(u.max()) + grow + 1, w)
    size = 2 * _MASK_GROW_PX + 1
    own = cv2.dilate(mask[y1:y2, x1:x2].astype(np.uint8), np.ones((size, size), np.uint8))
    keep = valid[y1:y2, x1:x2] & ~own.astype(bool)
    keep[1::_STRIDE] = False
    keep[:, 1::_STRIDE] = False
    vv, uu = np.nonzero(keep)
    z = depth[y1:y2, x1:x2][vv, uu]
    uu, vv = uu + x1, vv + y1
    points = pixel_points(uu, vv, z, k)
    near = np.linalg.norm(points - middle, axis=1) <= reach_m
    if normal is not None:  # the support itself, and what lies beyond it, is no obstacle
        near &= points @ normal + offset > _SUPPORT_BAND_M
    points, pixels = points[near], np.column_stack([uu, vv])[near].astype(np.float64)
    owner = np.full(len(points), -1)
    area = np.full(len(points), np.inf)
    for i, (_, box) in enumerate(neighbours):  # the smallest box holding a point names it
        bx1, by1, bx2, by2 = box
        box_area = max((bx2 - bx1) * (by2 - by1), 1e-6)
        inside = (
            (pixels[:, 0] >= bx1) & (pixels[:, 0] < bx2) & (pixels[:, 1] >= by1)
            & (pixels[:, 1] < by2) & (box_area < area)
        )  # fmt: skip
        owner[inside], area[inside] = i, box_area
    obstacles = []
    for i, (label, box) in enumerate(neighbours):
        mine = owner == i
        if mine.any():
            x1b, y1b, x2b, y2b = (float(c) for c in box)
            obstacles.append(SceneObstacle(label, (x1b, y1b, x2b, y2b), points[mine], pixels[mine]))
    rest = owner < 0
    if rest.any():
        obstacles.append(SceneObstacle(UNLABELLED, None, points[rest], pixels[rest]))
    return GraspScene(normal, offset, top, tuple(obstacles))


def finger_corners(point: np.ndarray, rotation: np.ndarray, gripper: Gripper) -> np.ndarray:
    """(16, 3) the corners of both fingers at the grasp (camera frame)."""
    fw, ft, fl = gripper.finger_width, gripper.finger_thickness, gripper.finger_length
    tip = fw / 2
    corners = []
    for side in (-1.0, 1.0):
        for x in (-fw / 2, fw / 2):
            for y in (gripper.opening / 2, gripper.opening / 2 + ft):
                for zz in (tip - fl, tip):
                    corners.append((x, side * y, zz))
    return np.asarray(point) + np.asarray(corners) @ rotation.T


def support_clearance(
    scene: GraspScene, point: np.ndarray, rotation: np.ndarray, gripper: Gripper
) -> float:
    """Metres the fingers' lowest corner stays above the support (+inf without one)."""
    return float(scene.height(finger_corners(point, rotation, gripper)).min())


def collisions(
    scene: GraspScene,
    point: np.ndarray,
    rotation: np.ndarray,
    gripper: Gripper,
    object_width: float,
    min_points: int,
) -> list[Collision]:
    """What the fingers and palm would hit at the grasp or on the way in (see module doc).

    point: (3,) the grasp point; rotation: (3, 3) columns x, closing y, approach z;
    object_width: metres across the closing direction; min_points: fewer points of one
    obstacle in the volume are noise (flying pixels at a silhouette).
    """
    fw, ft, fl = gripper.finger_width, gripper.finger_thickness, gripper.finger_length
    half, tip = gripper.opening / 2, fw / 2
    found = []
    for obstacle in scene.obstacles:
        local = (obstacle.points - point) @ rotation
        x, y, z = np.abs(local[:, 0]), np.abs(local[:, 1]), local[:, 2]
        across = x <= fw / 2
        fingers = (
            across & (y >= half) & (y <= half + ft) & (z <= tip) & (z >= tip - fl - gripper.travel)
        )
        palm_z = tip - fl
        palm = across & (y <= half + ft) & (z <= palm_z) & (z >= palm_z - ft - gripper.travel)
        hit = fingers | palm
        if int(hit.sum()) < min_points:
            continue
        idx = np.flatnonzero(hit)
        nearest = idx[int(np.argmin(y[idx]))]
        pix = obstacle.pixels[idx]
        box = (
            float(pix[:, 0].min()),
            float(pix[:, 1].min()),
            float(pix[:, 0].max() + 1),
            float(pix[:, 1].max() + 1),
        )
        where = obstacle.points[nearest]
        found.append(
            Collision(
                obstacle.what,
                obstacle.bbox if obstacle.bbox is not None else box,
                (float(where[0]), float(where[1]), float(where[2])),
                max(float(y[nearest]) - object_width / 2, 0.0),
                "fingers" if fingers[nearest] else "palm",
                int(hit.sum()),
            )
        )
    return sorted(found, key=lambda c: c.clearance_m)
