"""Is a flat cluster a solid's face, or a piece of some larger surface?

Clusters off the supports include flat pieces that are no object: the front lips of
shelf boards cut apart by what stands on them, patches of a back panel seen between
objects, a flat spot of a motorcycle's fairing. A cardboard box seen face-on is flat
too (its front face is all the camera sees), so flatness alone cannot tell them
apart. Two measurable properties do:

- **It stands off its surround.** A solid is seen against something farther: the
  board or panel behind a box, the table around a cup. A patch of back panel seen
  between objects has everything around it nearer or on its own plane. The share
  of the readings in a ``ring_m`` surround lying more than ``2 tol(z)`` behind the
  piece's plane must reach ``min_behind_share``.
- **It is not flush with a larger surface.** A lip piece continues, coplanar and
  connected, into the next piece of the same lip. Grown over every reading within
  ``tol(z)`` of its plane whose local normal agrees (``normal_deg``) and that
  connects to it, inside a window of the piece's own size on each side, a piece of
  a larger surface covers at least ``max_growth`` times its own area; a box face's
  coplanar region ends at its edges.

``tol(z) = band_m + 3 noise_at_1m z**2`` is the shape tolerance of
:mod:`.shapes`: the noise is measured, never guessed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .support import check_ranges, plane_through

__all__ = ["PieceParams", "PieceTest", "surface_piece"]


@dataclass(frozen=True)
class PieceParams:
    """When a flat cluster is a piece of a surface (metres, degrees, ratios)."""

    ring_m: float = 0.03  # the surround a solid is seen against
    min_behind_share: float = 0.25  # of that surround at least this lies behind a solid
    max_growth: float = 2.0  # coplanar and connected, a surface piece grows this much
    normal_deg: float = 30.0  # a reading's local normal within this of the piece's

    def __post_init__(self) -> None:
        check_ranges(
            self,
            {
                "ring_m": (0.001, 1.0),
                "min_behind_share": (0.0, 1.0),
                "max_growth": (1.0, 100.0),
                "normal_deg": (0.0, 90.0),
            },
        )


@dataclass(frozen=True)
class PieceTest:
    """What was measured: the surround's share behind, the coplanar growth, the verdict."""

    behind_share: float
    growth: float
    piece: bool


def _agree(points: np.ndarray, normal: np.ndarray, cos_max: float) -> np.ndarray:
    """(h, w) bool: the local normal of a (h, w, 3) point grid (central differences)
    lies within acos(``cos_max``) of ``normal`` (either side); False at the border."""
    dx = np.zeros_like(points)
    dy = np.zeros_like(points)
    dx[:, 1:-1] = points[:, 2:] - points[:, :-2]
    dy[1:-1] = points[2:] - points[:-2]
    # the cross product by components: np.cross costs several times more on small grids
    cx = dx[..., 1] * dy[..., 2] - dx[..., 2] * dy[..., 1]
    cy = dx[..., 2] * dy[..., 0] - dx[..., 0] * dy[..., 2]
    cz = dx[..., 0] * dy[..., 1] - dx[..., 1] * dy[..., 0]
    along = np.abs(cx * normal[0] + cy * normal[1] + cz * normal[2])
    norm = np.sqrt(cx * cx + cy * cy + cz * cz)
    return np.asarray((along >= cos_max * norm) & (norm > 0))


def surface_piece(
    pixels: np.ndarray,
    points: np.ndarray,
    xyxy: tuple[float, float, float, float],
    depth: np.ndarray,
    rays: np.ndarray,
    focal: float,
    *,
    band_m: float,
    noise_at_1m: float,
    params: PieceParams = PieceParams(),
    behind: bool = True,
) -> PieceTest:
    """Test one flat cluster: ``pixels`` (flat indices into ``depth``), its measured
    ``points`` ((N, 3) metres), its pixel box; ``depth`` (H, W) metres (0: none),
    ``rays`` (H, W, 3), ``focal`` in pixels at this resolution. ``behind``: also test
    the surround (for a whole flat cluster; one face of a solid has the rest of the
    solid around it, so only its growth is tested)."""
    import cv2

    h, w = depth.shape
    normal, offset = plane_through(points)
    x1, y1, x2, y2 = (int(v) for v in xyxy)
    bw, bh = x2 - x1, y2 - y1
    z_mid = max(float(np.median(points[:, 2])), 1e-3)
    reach = max(2, int(math.ceil(params.ring_m * focal / z_mid)))
    # one window serves both tests: the piece's size on each side (at least the ring)
    X1, Y1 = max(0, x1 - max(bw, reach)), max(0, y1 - max(bh, reach))
    X2, Y2 = min(w, x2 + max(bw, reach)), min(h, y2 + max(bh, reach))
    own = np.zeros((Y2 - Y1, X2 - X1), bool)
    rows, cols = np.divmod(pixels, w)
    own[rows - Y1, cols - X1] = True
    z = depth[Y1:Y2, X1:X2]
    valid = z > 0
    r = rays[Y1:Y2, X1:X2]
    tol = band_m + 3.0 * noise_at_1m * z * z
    # 1. the surround behind the piece's plane (along each reading's ray)
    size = 2 * reach + 1
    ring = cv2.dilate(own.astype(np.uint8), np.ones((size, size), np.uint8)).astype(bool)
    ring &= valid & ~own
    toward = r[ring] @ normal.astype(np.float32)
    with np.errstate(divide="ignore", invalid="ignore"):
        z_plane = np.where(toward < 0, -offset / toward, np.inf)
    behind_count = np.count_nonzero(z[ring] > z_plane + 2 * tol[ring])
    share = behind_count / len(toward) if len(toward) else 0.0
    # 2. the coplanar, connected region the piece belongs to
    p = r * z[..., None]
    n32 = normal.astype(np.float32)
    on = valid & (np.abs(p @ n32 + offset) <= tol)
    on &= _agree(p, n32, math.cos(math.radians(params.normal_deg)))
    seed = own & on
    growth = 1.0
    seeds = np.count_nonzero(seed)
    if seeds:
        count, labels = cv2.connectedComponents((on | own).astype(np.uint8), connectivity=4)
        touched = np.zeros(count, bool)  # the components the piece's own pixels lie in
        touched[labels[own]] = True
        touched[0] = False
        growth = np.count_nonzero(touched[labels] & on) / seeds
    piece = (behind and share < params.min_behind_share) or growth >= params.max_growth
    return PieceTest(round(share, 3), round(growth, 3), piece)
