"""Mask measurements: area, centroid, and box masks (pixel coordinates, bool HxW)."""

from __future__ import annotations

import numpy as np

__all__ = ["box_masks", "mask_area", "mask_centroid"]


def mask_area(mask: np.ndarray) -> int:
    """Number of True pixels."""
    return int(np.count_nonzero(mask))


def mask_centroid(mask: np.ndarray) -> tuple[float, float] | None:
    """Mean pixel position ``(u, v)`` of the mask, or None for an empty mask."""
    # from the per-column and per-row counts: the same sums as over np.nonzero's indices
    # (integers, exact in float64), without building them (1.3 ms for a 741x500 mask)
    columns = np.count_nonzero(mask, axis=0)
    area = int(columns.sum())
    if area == 0:
        return None
    rows = np.count_nonzero(mask, axis=1)
    u = float(columns @ np.arange(len(columns), dtype=np.int64))
    v = float(rows @ np.arange(len(rows), dtype=np.int64))
    return u / area, v / area


def box_masks(xyxy: np.ndarray, height: int, width: int) -> np.ndarray:
    """(N, H, W) bool masks filling each box (pixels whose centres lie inside it)."""
    boxes = np.asarray(xyxy, dtype=np.float32).reshape(-1, 4)
    # pixel (u, v) covers [u, u+1); its centre is inside the box when x1 <= u + 0.5 < x2
    cols = np.arange(width, dtype=np.float32) + 0.5
    rows = np.arange(height, dtype=np.float32) + 0.5
    inside_x = (cols[None, :] >= boxes[:, 0:1]) & (cols[None, :] < boxes[:, 2:3])
    inside_y = (rows[None, :] >= boxes[:, 1:2]) & (rows[None, :] < boxes[:, 3:4])
    return inside_y[:, :, None] & inside_x[:, None, :]
