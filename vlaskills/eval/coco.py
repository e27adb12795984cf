"""COCO-style annotation pieces: boxes, RLE masks (plain and compressed) and polygons.

Boxes in COCO files are ``[x, y, width, height]`` pixels; inside vlaskills they
are xyxy. Masks are run-length encoded over the column-major (Fortran-order)
flattening of the (H, W) mask, starting with a run of zeros, exactly as
pycocotools does; ``counts`` is either the list of run lengths ("uncompressed
RLE") or pycocotools' compact string. Polygons are ``[[x1, y1, x2, y2, ...], ...]``
in pixels and are filled with OpenCV.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = [
    "decode_segmentation",
    "encode_rle",
    "rle_from_string",
    "rle_to_string",
    "xywh_to_xyxy",
    "xyxy_to_xywh",
]


def xywh_to_xyxy(box: Sequence[float]) -> tuple[float, float, float, float]:
    x, y, w, h = (float(v) for v in box)
    return (x, y, x + w, y + h)


def xyxy_to_xywh(box: Sequence[float]) -> list[float]:
    x1, y1, x2, y2 = (float(v) for v in box)
    return [x1, y1, x2 - x1, y2 - y1]


def rle_counts(mask: np.ndarray) -> list[int]:
    """Run lengths of the column-major flattening of ``mask``, starting with zeros."""
    flat = np.asarray(mask, dtype=bool).ravel(order="F")
    changes = np.flatnonzero(np.diff(flat.astype(np.int8))) + 1
    bounds = np.concatenate([[0], changes, [flat.size]])
    counts = np.diff(bounds).tolist()
    if flat.size and flat[0]:
        counts = [0, *counts]
    return [int(c) for c in counts]


def rle_to_string(counts: Sequence[int]) -> str:
    """pycocotools' compact string for run lengths (rleToString)."""
    out = []
    for i, count in enumerate(counts):
        x = int(count) - (int(counts[i - 2]) if i > 2 else 0)
        more = True
        while more:
            c = x & 0x1F
            x >>= 5
            more = x != -1 if c & 0x10 else x != 0
            if more:
                c |= 0x20
            out.append(chr(c + 48))
    return "".join(out)


def rle_from_string(text: str) -> list[int]:
    """Run lengths from pycocotools' compact string (rleFrString)."""
    counts: list[int] = []
    p = 0
    while p < len(text):
        x, k, more = 0, 0, True
        while more:
            c = ord(text[p]) - 48
            x |= (c & 0x1F) << (5 * k)
            more = bool(c & 0x20)
            p += 1
            k += 1
            if not more and c & 0x10:
                x |= -1 << (5 * k)
        if len(counts) > 2:
            x += counts[-2]
        counts.append(x)
    return counts


def encode_rle(mask: np.ndarray, compressed: bool = True) -> dict[str, Any]:
    """A COCO RLE segmentation for an (H, W) bool mask."""
    counts = rle_counts(mask)
    h, w = mask.shape
    return {"size": [int(h), int(w)], "counts": rle_to_string(counts) if compressed else counts}


def decode_segmentation(segmentation: Any, height: int, width: int) -> np.ndarray:
    """(H, W) bool mask from an RLE dict (either counts form) or a polygon list."""
    if isinstance(segmentation, dict):
        h, w = (int(v) for v in segmentation.get("size", (height, width)))
        if (h, w) != (height, width):
            raise ValueError(f"segmentation size {h}x{w} differs from the image's {height}x{width}")
        counts = segmentation["counts"]
        runs = rle_from_string(counts) if isinstance(counts, str) else [int(c) for c in counts]
        if sum(runs) != h * w:
            raise ValueError(f"RLE counts sum to {sum(runs)}, expected {h * w}")
        values = np.zeros(len(runs), dtype=bool)
        values[1::2] = True
        flat = np.repeat(values, runs)
        return flat.reshape((h, w), order="F")
    import cv2

    mask = np.zeros((height, width), dtype=np.uint8)
    for polygon in segmentation:
        points = np.asarray(polygon, dtype=np.float64).reshape(-1, 2)
        if len(points) >= 3:
            cv2.fillPoly(mask, [np.round(points).astype(np.int32)], 1)
    return mask.astype(bool)
