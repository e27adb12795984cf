"""Spatial selectors and relations between objects, in 3D when depth exists, else in 2D.

Every function ranks or filters indices into a list of :class:`Placed` objects
and never looks at labels: grounding decides which objects take part.

Conventions: image u grows to the right and v downwards; camera optical frame
x right, y down, z forward. "Left" and "right" are the image's (the camera's
view), so they flip exactly with image x. Without depth, "nearest" falls back
to the lowest box bottom in the image (closer objects on a floor or table sit
lower in a camera's view) and "largest" to mask area in pixels.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Placed", "apply_relation", "pick_ordinal", "pick_position", "rank_superlative"]


@dataclass(frozen=True)
class Placed:
    """Where an object is: pixel box and mask area, and 3D when depth gave a pose."""

    bbox: tuple[float, float, float, float]  # pixel xyxy
    mask_area: int
    position: tuple[float, float, float] | None = None  # metres, camera optical frame
    extents: tuple[float, float, float] | None = None  # metres, major → minor

    @property
    def center(self) -> tuple[float, float]:
        x1, y1, x2, y2 = self.bbox
        return (x1 + x2) / 2, (y1 + y2) / 2


def _all_3d(objects: Sequence[Placed]) -> bool:
    return all(o.position is not None for o in objects)


def _key(objects: Sequence[Placed], kind: str) -> np.ndarray:
    """A value per object; smaller ranks first."""
    three_d = _all_3d(objects)
    if kind in ("nearest", "farthest"):
        if three_d:
            value = np.array([np.linalg.norm(o.position) for o in objects])  # type: ignore[arg-type]
        else:
            value = -np.array([o.bbox[3] for o in objects])  # lower in the image: nearer
        return value if kind == "nearest" else -value
    if kind in ("largest", "smallest"):
        if three_d and all(o.extents is not None for o in objects):
            # visible 3D area: the two largest extents (the minor one is depth-limited)
            value = -np.array([o.extents[0] * o.extents[1] for o in objects])  # type: ignore[index]
        else:
            value = -np.array([float(o.mask_area) for o in objects])
        return value if kind == "largest" else -value
    u = np.array([o.center[0] for o in objects])
    v = np.array([o.center[1] for o in objects])
    return {"leftmost": u, "rightmost": -u, "topmost": v, "lowest": -v}[kind]


def rank_superlative(objects: Sequence[Placed], kind: str) -> list[int]:
    """Indices best first for largest, smallest, nearest, farthest, leftmost, ... ."""
    if not objects:
        return []
    return [int(i) for i in np.argsort(_key(objects, kind), kind="stable")]


# a side of the scene → the superlative that puts the object on that side first
_SIDE_ORDER = {
    "left": "leftmost",
    "right": "rightmost",
    "top": "topmost",
    "bottom": "lowest",
    "front": "nearest",
    "back": "farthest",
}


def pick_position(
    objects: Sequence[Placed], position: str, image_size: tuple[int, int]
) -> list[int]:
    """Rank for "on the left/right", "at the top/bottom", "in the middle", "in front/back"."""
    if position == "center":
        width, height = image_size
        d = [np.hypot(o.center[0] - width / 2, o.center[1] - height / 2) for o in objects]
        return [int(i) for i in np.argsort(d, kind="stable")]
    return rank_superlative(objects, _SIDE_ORDER[position])


def pick_ordinal(objects: Sequence[Placed], ordinal: int, side: str | None) -> int | None:
    """The ``ordinal``-th object (1-based, -1 = last) counted from ``side`` (default left)."""
    order = rank_superlative(objects, _SIDE_ORDER[side or "left"])
    index = ordinal - 1 if ordinal > 0 else len(order) + ordinal
    return order[index] if 0 <= index < len(order) else None


def _distance(a: Placed, b: Placed, diagonal: float) -> float:
    if a.position is not None and b.position is not None:
        return float(np.linalg.norm(np.subtract(a.position, b.position)))
    return float(np.hypot(a.center[0] - b.center[0], a.center[1] - b.center[1]) / diagonal)


def _holds(kind: str, obj: Placed, ref: Placed) -> bool:
    (u, v), (ru, rv) = obj.center, ref.center
    both_3d = obj.position is not None and ref.position is not None
    if kind == "left_of":
        return u < ru
    if kind == "right_of":
        return u > ru
    if kind in ("in_front_of", "behind"):
        if both_3d:
            closer = obj.position[2] < ref.position[2]  # type: ignore[index]
        else:
            closer = obj.bbox[3] > ref.bbox[3]
        return closer if kind == "in_front_of" else not closer
    overlaps = obj.bbox[0] < ref.bbox[2] and obj.bbox[2] > ref.bbox[0]
    if kind in ("above", "on"):
        return overlaps and v < rv
    if kind == "below":
        return overlaps and v > rv
    if kind == "in":
        return ref.bbox[0] <= u <= ref.bbox[2] and ref.bbox[1] <= v <= ref.bbox[3]
    return True  # next_to, nearest_to, farthest_from: ranking only


def apply_relation(
    objects: Sequence[Placed],
    kind: str,
    references: Sequence[Placed],
    image_size: tuple[int, int],
) -> list[int]:
    """Objects for which ``kind`` holds against some reference, nearest to it first."""
    diagonal = float(np.hypot(*image_size))
    scored = []
    for i, obj in enumerate(objects):
        others = [r for r in references if r.bbox != obj.bbox]  # an object is not its own reference
        holding = [r for r in others if _holds(kind, obj, r)]
        if holding:
            scored.append((min(_distance(obj, r, diagonal) for r in holding), i))
    scored.sort(reverse=kind == "farthest_from")
    return [i for _, i in scored]
