"""What each object rests on: the support surface just below its lowest points.

"The box on the bottom shelf", "the cup on the table": with registered depth the
scene's horizontal supports (:func:`.support.find_supports`: tables, shelf boards,
floor) are planes, and an object rests on the one whose plane lies just below its
lowest points (within ``max_gap_m`` above or ``tol_m`` below, under its footprint).
A shelf board seen edge-on may cover too little area to be found; the object then
rests on a level of its own, its base height. Heights are along the scene's up
(the largest horizontal support's normal, oriented by the ``up`` hint), so shelf
levels are ordered by height whatever the camera's tilt; objects whose resting
heights agree within ``level_tol_m`` share a level (one board).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..types import Frame
from .geometry import backproject, pixel_points, valid_depth_mask
from .support import SupportParams, Surface, find_supports, pixel_rays

__all__ = ["Resting", "RestingParams", "pick_level", "resting_on", "scene_supports"]

STRIDE = 2  # supports are found on every 2nd pixel (as the depth_objects detector does)


@dataclass(frozen=True)
class RestingParams:
    """When an object rests on a surface (metres)."""

    max_gap_m: float = 0.05  # its lowest points at most this above the plane
    tol_m: float = 0.02  # ... or this below it (noise, a mask's bleed onto the board)
    level_tol_m: float = 0.04  # resting heights this close: the same level
    footprint_m: float = 0.1  # the surface has readings this close to the object's foot


@dataclass(frozen=True)
class Resting:
    """Where one object rests: height of its support along up (metres, from the camera
    centre), the surface index into the supports (None: no surface found under it, the
    height is its own base), and the surface's kind."""

    height_m: float | None  # None: no depth under the object's mask
    surface: int | None
    kind: str  # "surface" | "base" | "unknown"


def scene_supports(
    frame: Frame, up_hint: Sequence[float] = (0.0, -1.0, 0.0), max_object_m: float = 0.8
) -> tuple[list[Surface], np.ndarray | None]:
    """The frame's support surfaces at 1/STRIDE resolution (masks at that resolution)
    and the scene's up (None without a horizontal one)."""
    assert frame.depth is not None and frame.intrinsics is not None
    k = frame.intrinsics
    depth = np.ascontiguousarray(frame.depth[::STRIDE, ::STRIDE]).astype(np.float32)
    from ..types import CameraIntrinsics

    small = CameraIntrinsics(
        k.fx / STRIDE, k.fy / STRIDE, k.cx / STRIDE, k.cy / STRIDE, depth.shape[1], depth.shape[0]
    )
    valid = valid_depth_mask(depth, 0.1, 10.0, inclusive=False)
    depth = np.where(valid, depth, 0).astype(np.float32)
    hint = np.asarray(up_hint, np.float64) / np.linalg.norm(up_hint)
    rays = pixel_rays(small, *depth.shape)
    surfaces = find_supports(
        depth, small, SupportParams(board_span_m=max_object_m), valid=valid, up=hint, rays=rays
    )
    flat = [s for s in surfaces if s.kind == "horizontal"]
    if not flat:
        return surfaces, None
    normal = max(flat, key=lambda s: s.area_m2).normal
    return surfaces, np.asarray(normal if normal @ hint >= 0 else -normal)


def _points(frame: Frame, mask: np.ndarray) -> np.ndarray:
    assert frame.depth is not None and frame.intrinsics is not None
    return backproject(frame.depth, frame.intrinsics, mask & valid_depth_mask(frame.depth))


def resting_on(
    frame: Frame,
    masks: Sequence[np.ndarray],
    surfaces: Sequence[Surface],
    up: np.ndarray,
    params: RestingParams = RestingParams(),
) -> list[Resting]:
    """Where each object (its (H, W) bool mask on ``frame``) rests."""
    assert frame.intrinsics is not None
    k = frame.intrinsics
    flat = [(i, s) for i, s in enumerate(surfaces) if s.kind == "horizontal"]
    # each horizontal surface's readings as points (at the supports' resolution)
    support_points = []
    for _, s in flat:
        v, u = np.nonzero(s.mask)
        assert frame.depth is not None
        u, v = u * STRIDE, v * STRIDE
        support_points.append(pixel_points(u, v, frame.depth[v, u], k))
    out = []
    for mask in masks:
        points = _points(frame, mask)
        if len(points) < 10:
            out.append(Resting(None, None, "unknown"))
            continue
        heights = points @ up
        base = float(np.percentile(heights, 5))
        foot = points[heights <= base + params.tol_m].mean(axis=0)
        best: tuple[float, int, float] | None = None
        for (index, s), sp in zip(flat, support_points, strict=True):
            plane = -s.offset * float(s.normal @ up)  # the plane's height along up
            gap = base - plane
            if not -params.tol_m <= gap <= params.max_gap_m:
                continue
            # readings of the surface near the foot, across the up axis
            across = (sp - foot) - np.outer((sp - foot) @ up, up)
            if not np.any(np.einsum("ij,ij->i", across, across) <= params.footprint_m**2):
                continue
            if best is None or abs(gap) < best[0]:
                best = (abs(gap), index, plane)
        if best is None:
            out.append(Resting(round(base, 4), None, "base"))
        else:
            out.append(Resting(round(best[2], 4), best[1], "surface"))
    return out


def pick_level(restings: Sequence[Resting], which: str | None, tol_m: float) -> list[int]:
    """Indices of the objects on the ``which`` level ("top", "bottom", "middle"; None:
    every object that rests somewhere), in their order."""
    known = [i for i, r in enumerate(restings) if r.height_m is not None]
    if which is None or not known:
        return known
    heights = sorted({float(restings[i].height_m) for i in known})  # type: ignore[arg-type]
    levels: list[list[float]] = []
    for h in heights:  # group heights into levels, bottom first
        if levels and h - levels[-1][-1] <= tol_m:
            levels[-1].append(h)
        else:
            levels.append([h])
    if which == "top":
        chosen = levels[-1]
    elif which == "bottom":
        chosen = levels[0]
    else:  # middle: the level nearest the middle height
        middle = (heights[0] + heights[-1]) / 2
        chosen = min(levels, key=lambda lv: abs(float(np.mean(lv)) - middle))
    lo, hi = chosen[0], chosen[-1]
    return [i for i in known if lo <= float(restings[i].height_m) <= hi]  # type: ignore[arg-type]
