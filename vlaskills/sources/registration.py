"""Depth registration: a depth image from its own camera → depth on the colour pixels.

Real RGB-D cameras deliver depth from a sensor beside the colour one, often at
another resolution (a half-resolution depth stream is common). Skills need depth
on the colour pixels (``Frame.depth`` has the colour image's size), so
:func:`register_depth` re-projects it, as librealsense's "align to colour" does:

1. every valid depth pixel (finite, > 0; 0, NaN and inf mean "no reading") is
   back-projected with the depth camera's intrinsics (pixel centres at integer
   coordinates, the ROS/OpenCV convention) at its depth;
2. moved into the colour optical frame by the depth → colour extrinsic (a 4x4
   matrix mapping depth-frame coordinates to colour-frame ones: the pose of the
   depth optical frame in the colour optical frame, what TF gives for
   ``lookup(colour_frame, depth_frame)``);
3. projected with the colour intrinsics. A depth pixel covers a square, not a
   point: its two opposite corners ``(u-0.5, v-0.5)`` and ``(u+0.5, v+0.5)`` are
   carried the same way at the pixel's depth, and it writes its colour-frame depth
   ``Z`` into every colour pixel whose centre lies in the projected rectangle (a
   half-resolution depth pixel so fills its ~2x2 colour pixels; at equal
   resolution and no offset it fills exactly the one pixel). Without this a
   half-resolution image registers to a grid with three holes in four pixels;
4. z-buffer: where several depth pixels land on one colour pixel the nearest wins
   (a foreground edge occludes what is behind it, as the colour camera sees it).

5. one kind of gap is closed: on a sloped surface two neighbouring depth pixels'
   rectangles (each drawn at its own depth) need not touch, and a colour pixel
   centre can fall between them — a one-pixel gap, typically every other column or
   row of a slanted face at half resolution. A hole whose two neighbours along a row
   (else along a column) both hold depth that agrees within ``GAP_TOLERANCE`` of
   their depth (1 %: 1 cm at 1 m) gets their mean: it lies between two readings of
   one continuous surface one pixel apart. Across a depth edge the neighbours
   disagree and the hole stays (a real shadow is never bridged this way: one side
   of it is the foreground).

Nothing else is filled: a colour pixel no valid depth pixel covers stays 0 — the
depth sensor's own holes, what the depth camera could not see (the shadow beside a
foreground edge), gaps wider than one pixel. Distortion is not modelled (both
images are taken as rectified, as :func:`camera_info_to_intrinsics` does).

Pure numpy, face-neutral: the ROS node calls it on every depth message of an
unregistered depth stream.
"""

from __future__ import annotations

import numpy as np

from ..perception.geometry import pixel_points, valid_depth_mask
from ..types import CameraIntrinsics

__all__ = ["GAP_TOLERANCE", "MAX_FOOTPRINT_PX", "register_depth"]

# the widest colour-pixel rectangle one depth pixel may fill: a depth pixel close to
# the colour camera (or a far lower depth resolution) would otherwise smear one reading
# over a large patch; 8 covers a quarter-resolution depth stream at equal distances
MAX_FOOTPRINT_PX = 8
# a one-pixel hole between two readings within this fraction of their depth is a gap
# between two depth pixels' rectangles on one surface (step 5 above), not a shadow
GAP_TOLERANCE = 0.01


def _check(depth: np.ndarray, k: CameraIntrinsics, extrinsic: np.ndarray) -> None:
    if depth.ndim != 2 or depth.shape != (k.height, k.width):
        raise ValueError(
            f"depth: expected a {k.width}x{k.height} image (its intrinsics' size), "
            f"got shape {depth.shape}"
        )
    if extrinsic.shape != (4, 4) or not np.all(np.isfinite(extrinsic)):
        raise ValueError(f"depth_to_color: expected a finite 4x4 matrix, got {extrinsic.shape}")
    rotation = extrinsic[:3, :3]
    if not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-5):
        raise ValueError("depth_to_color: expected a rigid transform (orthonormal rotation)")


def register_depth(
    depth: np.ndarray,
    depth_intrinsics: CameraIntrinsics,
    color_intrinsics: CameraIntrinsics,
    depth_to_color: np.ndarray | None = None,
    close_gaps: bool = True,
) -> np.ndarray:
    """``depth`` (HdxWd metres, its own camera) → HcxWc float32 metres on the colour pixels.

    ``depth_to_color``: 4x4, maps depth optical frame coordinates to colour optical
    frame coordinates (None: the same frame). 0 where no depth pixel lands.
    ``close_gaps``: close the one-pixel gaps between rectangles (step 5).
    """
    extrinsic = np.eye(4) if depth_to_color is None else np.asarray(depth_to_color, np.float64)
    depth = np.asarray(depth)
    _check(depth, depth_intrinsics, extrinsic)
    kd, kc = depth_intrinsics, color_intrinsics
    out = np.zeros((kc.height, kc.width), np.float32)
    v, u = np.nonzero(valid_depth_mask(depth))
    if u.size == 0:
        return out
    x, y, z = pixel_points(u, v, depth[v, u], kd).T
    rotation, translation = extrinsic[:3, :3], extrinsic[:3, 3]
    # (3, N) in the colour frame; written out, not a matmul: a (3,3)@(3,N) product goes
    # through multi-threaded BLAS, whose threads only cost time on a busy robot computer
    centre = rotation[:, :1] * x + rotation[:, 1:2] * y + rotation[:, 2:] * z + translation[:, None]
    # the pixel's corners (u -+ 0.5, v -+ 0.5) at its depth: the centre -+ this vector
    half = np.outer(rotation[:, 0], 0.5 * z / kd.fx) + np.outer(rotation[:, 1], 0.5 * z / kd.fy)
    a, b = centre - half, centre + half
    zc = centre[2]
    ahead = (zc > 0) & (a[2] > 0) & (b[2] > 0)  # in front of the colour camera
    with np.errstate(divide="ignore", invalid="ignore"):
        au, av = kc.fx * a[0] / a[2] + kc.cx, kc.fy * a[1] / a[2] + kc.cy
        bu, bv = kc.fx * b[0] / b[2] + kc.cx, kc.fy * b[1] / b[2] + kc.cy
    # colour pixel columns/rows whose centres lie in [low, high): ceil(low) .. ceil(high) - 1
    col0 = np.ceil(np.minimum(au, bu))
    col1 = np.ceil(np.maximum(au, bu))
    row0 = np.ceil(np.minimum(av, bv))
    row1 = np.ceil(np.maximum(av, bv))
    inside = ahead & (col1 > 0) & (row1 > 0) & (col0 < kc.width) & (row0 < kc.height)
    inside &= (col1 - col0 <= MAX_FOOTPRINT_PX) & (row1 - row0 <= MAX_FOOTPRINT_PX)
    col0, col1 = np.clip(col0[inside], 0, kc.width), np.clip(col1[inside], 0, kc.width)
    row0, row1 = np.clip(row0[inside], 0, kc.height), np.clip(row1[inside], 0, kc.height)
    col0, col1, row0, row1 = (a.astype(np.int64) for a in (col0, col1, row0, row1))
    zc = zc[inside]
    if zc.size == 0:
        return out
    span_u, span_v = int((col1 - col0).max()), int((row1 - row0).max())
    indices, values = [], []
    for dv in range(span_v):  # a few offsets, each vectorised over every depth pixel
        rows = row0 + dv
        row_ok = rows < row1
        for du in range(span_u):
            cols = col0 + du
            ok = row_ok & (cols < col1)
            indices.append(rows[ok] * kc.width + cols[ok])
            values.append(zc[ok])
    index = np.concatenate(indices)
    value = np.concatenate(values)
    buffer = np.full(kc.height * kc.width, np.inf)
    np.minimum.at(buffer, index, value)  # the z-buffer: the nearest surface wins
    filled = np.isfinite(buffer)
    out.reshape(-1)[filled] = buffer[filled]
    return _close_gaps(out) if close_gaps else out


def _close_gaps(depth: np.ndarray) -> np.ndarray:
    """One-pixel holes between two agreeing readings (along a row, else a column) get
    their mean; every decision reads the input, so a closed gap never closes another."""
    out = depth.copy()
    open_ = depth == 0
    # (the hole, its neighbours before and after) as views: rows, then columns
    for inner, before, after in (
        (
            (slice(None), slice(1, -1)),
            (slice(None), slice(None, -2)),
            (slice(None), slice(2, None)),
        ),
        (
            (slice(1, -1), slice(None)),
            (slice(None, -2), slice(None)),
            (slice(2, None), slice(None)),
        ),
    ):
        a, b = depth[before], depth[after]
        gap = open_[inner] & (a > 0) & (b > 0)
        gap &= np.abs(a - b) <= GAP_TOLERANCE * np.maximum(a, b)
        out[inner][gap] = 0.5 * (a[gap] + b[gap])
        open_[inner] &= ~gap
    return out
