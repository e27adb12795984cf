"""An object's mask inside its box from depth alone, with the scene's supports taken out.

A box around an object on a table seen obliquely holds table pixels at the object's own
depth (the table runs under it) and, past the object's edges, background farther away.
:func:`solid_in_box` keeps the solid:

1. support pixels go: the inliers of a :class:`~.support.Surface` (table, shelf board,
   wall) whose local surface normal agrees with the plane's within
   ``normal_tolerance_deg``, or that lie within ``tight_band_m`` + 3 sigma(z) of it
   (an object's side face near its foot is on the plane's band but turned 90 degrees
   from it: it stays);
2. so do pixels beyond a support seen in the box (the floor past a table's edge);
3. the rest splits at depth jumps larger than the step of a surface seen at
   ``max_incidence_deg`` (plus 3 noise sigmas), the farther pixel of a jump taken out,
   so the background behind an edge does not join; the piece with the most pixels in
   the box's central ``core`` is the object (the largest when the core has none); a
   face seen at grazing incidence, cut pixel by pixel, regrows into it (``regrow_px``
   pixels through steps of at most ``regrow_steps`` jumps);
4. a missing reading with ``bridge_neighbours`` kept 8-neighbours joins them (a dark
   surface drops half its readings at random), and readings missing inside the solid
   (holes) are filled: a mask covers the object, a pose uses the readings it has.

Points are metres in the camera optical frame; masks are bool, the box's window.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..types import CameraIntrinsics
from .support import Surface, check_ranges

__all__ = ["DepthMaskParams", "solid_in_box", "surface_normals"]


@dataclass(frozen=True)
class DepthMaskParams:
    """How a solid is told from its supports and background (metres, degrees)."""

    normal_tolerance_deg: float = 40.0  # a support pixel's normal within this of the plane's
    tight_band_m: float = 0.0005  # this close to a support's plane (plus noise): support anyway
    max_incidence_deg: float = 75.0  # depth steps of surfaces seen more obliquely are jumps
    jump_floor_m: float = 0.004  # a depth jump is at least this
    min_support_share: float = 0.02  # a support counts in a box where it holds this share
    bridge_neighbours: int = 3  # a missing reading with this many kept 8-neighbours joins them
    regrow_px: int = 4  # a grazing face cut at jumps regrows into the solid this far
    regrow_steps: float = 3.0  # ... through steps of at most this many jumps

    def __post_init__(self) -> None:
        check_ranges(
            self,
            {
                "normal_tolerance_deg": (0.0, 90.0),
                "tight_band_m": (0.0, 0.1),
                "max_incidence_deg": (0.0, 89.0),
                "jump_floor_m": (0.0, 1.0),
                "min_support_share": (0.0, 1.0),
                "bridge_neighbours": (1, 8),
                "regrow_px": (0, 100),
                "regrow_steps": (0.0, 100.0),
            },
        )


def surface_normals(points: np.ndarray) -> np.ndarray:
    """(h, w, 3) unit normals of an (h, w, 3) point grid by central differences (zero at
    the border and where a neighbour is missing, i.e. has z <= 0 or NaN)."""
    normals = np.zeros_like(points, dtype=np.float64)
    if points.shape[0] < 3 or points.shape[1] < 3:
        return normals
    du = points[1:-1, 2:] - points[1:-1, :-2]
    dv = points[2:, 1:-1] - points[:-2, 1:-1]
    n = np.cross(du, dv)
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    z = points[..., 2]
    ok = ((z[1:-1, 2:] > 0) & (z[1:-1, :-2] > 0) & (z[2:, 1:-1] > 0) & (z[:-2, 1:-1] > 0)) & (
        norm[..., 0] > 1e-12
    )
    with np.errstate(invalid="ignore", divide="ignore"):
        inner = np.where(ok[..., None], n / np.where(norm > 0, norm, 1.0), 0.0)
    normals[1:-1, 1:-1] = inner
    return normals


_CROSS = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], np.uint8)
_RING = np.array([[1, 1, 1], [1, 0, 1], [1, 1, 1]], np.float32)


def _neighbour_depth(z: np.ndarray) -> np.ndarray:
    """(h, w) the smallest depth among each pixel's 4 neighbours (inf where none)."""
    out = np.full(z.shape, np.inf)
    out[1:] = np.minimum(out[1:], z[:-1])
    out[:-1] = np.minimum(out[:-1], z[1:])
    out[:, 1:] = np.minimum(out[:, 1:], z[:, :-1])
    out[:, :-1] = np.minimum(out[:, :-1], z[:, 1:])
    return out


def _jump_cuts(z: np.ndarray, valid: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """(h, w) bool: the farther pixel of each 4-neighbour pair whose depths differ by more
    than ``limit`` (h, w metres, at the nearer pixel)."""
    cut = np.zeros(z.shape, bool)
    for axis in (0, 1):
        a = [slice(None), slice(None)]
        b = [slice(None), slice(None)]
        a[axis], b[axis] = slice(None, -1), slice(1, None)
        za, zb = z[tuple(a)], z[tuple(b)]
        both = valid[tuple(a)] & valid[tuple(b)]
        step = zb - za
        far_b = both & (step > limit[tuple(a)])
        far_a = both & (-step > limit[tuple(b)])
        cut[tuple(b)] |= far_b
        cut[tuple(a)] |= far_a
    return cut


def solid_in_box(
    depth: np.ndarray,
    intrinsics: CameraIntrinsics,
    box: tuple[int, int, int, int],
    supports: Sequence[Surface],
    core: tuple[slice, slice],
    params: DepthMaskParams = DepthMaskParams(),
    *,
    noise_at_1m: float = 0.0,
) -> np.ndarray:
    """(y2 - y1, x2 - x1) bool: the solid in pixel box ``(x1, y1, x2, y2)`` (clipped).

    depth: (H, W) float32 metres (0 or non-finite: no reading); supports: the frame's
    surfaces (:func:`.support.find_supports`); core: the box-relative rows and columns
    assumed to be on the object; noise_at_1m: depth sigma at 1 m (metres).
    """
    import cv2

    x1, y1, x2, y2 = box
    z = np.asarray(depth[y1:y2, x1:x2], np.float64)
    h, w = z.shape
    valid = np.isfinite(z) & (z > 0)
    if h == 0 or w == 0 or not valid.any():
        return np.zeros((h, w), bool)
    z = np.where(valid, z, 0.0)
    u = (np.arange(x1, x2, dtype=np.float64) - intrinsics.cx) / intrinsics.fx
    v = (np.arange(y1, y2, dtype=np.float64) - intrinsics.cy) / intrinsics.fy
    points = np.empty((h, w, 3))
    points[..., 0] = u[None, :] * z
    points[..., 1] = v[:, None] * z
    points[..., 2] = z
    sigma3 = 3.0 * noise_at_1m * z * z
    normals = surface_normals(points)
    cos_tol = math.cos(math.radians(params.normal_tolerance_deg))
    support = np.zeros((h, w), bool)
    beyond = np.zeros((h, w), bool)
    for surface in supports:
        inliers = surface.mask[y1:y2, x1:x2] & valid
        if inliers.sum() < params.min_support_share * h * w:
            continue
        distance = points @ surface.normal + surface.offset  # positive: the camera's side
        facing = np.abs(normals @ surface.normal) >= cos_tol
        near = np.abs(distance) <= params.tight_band_m + sigma3
        support |= inliers & (facing | near)
        band = 0.01 + sigma3  # the supports' own band floor (SupportParams.band_m)
        beyond |= valid & (distance < -band)
    # a surface at incidence theta steps z/f * tan(theta) per pixel in depth
    step = z / min(intrinsics.fx, intrinsics.fy) * math.tan(math.radians(params.max_incidence_deg))
    limit = params.jump_floor_m + step + sigma3 * math.sqrt(2.0)
    keep = valid & ~support & ~beyond
    keep &= ~_jump_cuts(z, valid, limit)
    # a missing reading amid kept ones (a dark surface drops half its readings) bridges them
    around = cv2.filter2D(keep.astype(np.uint8), -1, _RING, borderType=cv2.BORDER_CONSTANT)
    bridge = ~valid & (around >= params.bridge_neighbours)
    keep |= bridge
    count, labels = cv2.connectedComponents(keep.astype(np.uint8), connectivity=4)
    if count <= 1:
        return np.zeros((h, w), bool)
    labels = np.asarray(labels)
    votes = np.bincount(labels[core].ravel(), minlength=count)
    votes[0] = 0
    if votes.max() == 0:
        votes = np.bincount(labels.ravel(), minlength=count)
        votes[0] = 0
    solid = labels == int(votes.argmax())
    # a face seen at grazing incidence steps more than a jump per pixel: regrow into the
    # cut pixels next to the solid whose step from it stays under regrow_steps jumps
    cut_free = valid & ~support & ~beyond & ~keep
    for _ in range(params.regrow_px):
        if not cut_free.any():
            break
        reach = cv2.dilate(solid.astype(np.uint8), _CROSS).astype(bool) & cut_free & ~solid
        if not reach.any():
            break
        nearest = _neighbour_depth(np.where(solid, z, np.inf))
        grow = reach & (z - nearest <= params.regrow_steps * limit)
        if not grow.any():
            break
        solid |= grow
    return solid | (_holes(solid) & ~valid)  # missing readings inside it belong to it


def _holes(solid: np.ndarray) -> np.ndarray:
    """(h, w) bool: the pixels ``solid`` encloses (not reachable from the border)."""
    import cv2

    h, w = solid.shape
    outside = np.zeros((h + 2, w + 2), np.uint8)
    outside[1:-1, 1:-1] = ~solid
    outside[0, :] = outside[-1, :] = outside[:, 0] = outside[:, -1] = 1
    mask = np.zeros((h + 4, w + 4), np.uint8)
    cv2.floodFill(outside, mask, (0, 0), 2, flags=4)
    return np.asarray(outside[1:-1, 1:-1] == 1)
