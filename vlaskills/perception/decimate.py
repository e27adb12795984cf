"""Depth at a coarser resolution: one robust reading per block of readings.

A detector that works at 1/``stride`` resolution could keep one reading of each
``stride`` x ``stride`` block, and with it that reading's noise, its dropout and, at a
silhouette, its flying pixel (a reading between the object and what is behind it).
:func:`block_depth` keeps what most of the block sees: the mean of the block's valid
readings that agree with their median. A depth edge stays where it was (the readings
past it disagree with the median and are left out: no average across the edge), a
flying pixel among readings of one surface is outvoted, white noise falls by about the
square root of the block's size, and a block keeps a reading while any of its readings
is valid (a dark face that loses half its readings keeps most blocks). The mean, not
the median itself: depth registered from a coarser depth camera is a staircase on an
oblique face (2 x 2 equal readings from a half-resolution camera), whose block medians
step unevenly (8, 16, 8, 16 mm), which a depth-step rule cuts; the means step evenly.

Measured on the generated depth scenes at stride 3 against one reading of nine
(docs/depth_objects.md): realistic-noise recall, precision and shape accuracy rise at
medium and high clutter, and under heavy noise recall by 5-20 points.
"""

from __future__ import annotations

import numpy as np

from ..types import CameraIntrinsics
from .support import where32

__all__ = ["block_depth", "block_intrinsics"]


def block_depth(
    depth: np.ndarray,
    valid: np.ndarray,
    stride: int,
    agree_m: float = 0.005,
    agree_share: float = 0.02,
) -> np.ndarray:
    """(ceil(H / s), ceil(W / s)) float32 metres: per ``stride`` x ``stride`` block (the
    block of working pixel (i, j) starts at full pixel (s i, s j)), the mean of its
    valid readings within ``agree_m + agree_share * median`` of their median (of an even
    count, either middle one), 0 where none is valid.

    depth: (H, W) metres; valid: (H, W) bool, the readings to use.
    """
    s = stride
    h, w = depth.shape
    hs, ws = -(-h // s), -(-w // s)
    values = np.zeros((hs * s, ws * s), np.float32)
    ok = np.zeros((hs * s, ws * s), bool)
    values[:h, :w] = depth  # what invalid readings hold is never used
    ok[:h, :w] = valid
    # one (hs, ws) plane per place in the block; the m missing readings of a block
    # become m // 2 lows and the rest highs, so that the middle place of the whole
    # block, once sorted, holds the middle of its valid readings
    places = [(a, b) for a in range(s) for b in range(s)]
    count = np.zeros((hs, ws), np.int16)
    for a, b in places:
        count += ~ok[a::s, b::s]
    lows_left = count // 2
    lowest = np.full((hs, ws), -np.inf, np.float32)
    planes = []
    for a, b in places:
        here = ok[a::s, b::s]
        low = ~here & (lows_left > 0)
        lows_left -= low
        planes.append(where32(here, values[a::s, b::s], where32(low, lowest, np.inf)))
    _sort_planes(planes)
    median = planes[(s * s - 1) // 2]
    # the mean of the readings that agree with the median: a face seen obliquely
    # through a coarser depth camera's registration is a staircase, whose median
    # steps unevenly from block to block (a step rule then cuts the face); the mean
    # of one surface's readings does not, and readings past an edge are left out
    near = np.abs(np.float32(agree_m) + np.float32(agree_share) * median)
    total = np.zeros_like(median)
    used = np.zeros(median.shape, np.float32)
    for plane in planes:
        with np.errstate(invalid="ignore"):  # no reading in the block: inf - inf
            close = np.abs(plane - median) <= near
        total += where32(close, plane)
        used += close
    mean = total / np.maximum(used, 1.0)
    return where32(count < s * s, mean)


def _sort_planes(planes: list[np.ndarray]) -> None:
    """Sort equal-shaped arrays elementwise across the list, in place: odd-even
    transposition (n rounds of neighbour compare-exchanges, n (n - 1) / 2 in all), two
    image-sized min/max each; for a 3 x 3 block about a millisecond at VGA."""
    n = len(planes)
    for round_ in range(n):
        for i in range(round_ % 2, n - 1, 2):
            lo = np.minimum(planes[i], planes[i + 1])
            np.maximum(planes[i], planes[i + 1], out=planes[i + 1])
            planes[i] = lo


def block_intrinsics(
    intrinsics: CameraIntrinsics, stride: int, height: int, width: int
) -> CameraIntrinsics:
    """The intrinsics of :func:`block_depth`'s image (``height`` x ``width``): working
    pixel (i, j) sees the block whose centre is full pixel (s j + (s - 1) / 2, s i + ...)."""
    s = stride
    half = (s - 1) / 2
    k = intrinsics
    return CameraIntrinsics(k.fx / s, k.fy / s, (k.cx - half) / s, (k.cy - half) / s, width, height)
