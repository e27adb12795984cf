"""SSD anchor generation and box decoding, exactly as MediaPipe configures its SSD models.

Mirrors MediaPipe's ``SsdAnchorsCalculator`` and the box decoding of
``TensorsToDetectionsCalculator`` (option names kept, so a graph's .pbtxt
settings can be copied across). Anchors and boxes are normalised to [0, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["BoxCoder", "SsdAnchorOptions", "decode_boxes", "ssd_anchors"]


@dataclass(frozen=True)
class SsdAnchorOptions:
    input_size_height: int
    input_size_width: int
    min_scale: float
    max_scale: float
    strides: tuple[int, ...]
    aspect_ratios: tuple[float, ...]
    anchor_offset_x: float = 0.5
    anchor_offset_y: float = 0.5
    reduce_boxes_in_lowest_layer: bool = False
    interpolated_scale_aspect_ratio: float = 1.0


@dataclass(frozen=True)
class BoxCoder:
    """Scales of the (ty, tx, th, tw) box encoding the model was trained with."""

    y_scale: float = 10.0
    x_scale: float = 10.0
    h_scale: float = 5.0
    w_scale: float = 5.0


def _scale(options: SsdAnchorOptions, index: int) -> float:
    n = len(options.strides)
    if n == 1:
        return (options.min_scale + options.max_scale) / 2
    return options.min_scale + (options.max_scale - options.min_scale) * index / (n - 1)


def ssd_anchors(options: SsdAnchorOptions) -> np.ndarray:
    """(A, 4) float32 anchors as (x_center, y_center, width, height), normalised.

    Order: layer by layer, then feature-map rows, columns, and the layer's
    anchor shapes — the order of the model's box-encoding output.
    """
    strides = options.strides
    out: list[np.ndarray] = []
    layer = 0
    while layer < len(strides):
        ratios: list[float] = []
        scales: list[float] = []
        last = layer
        while last < len(strides) and strides[last] == strides[layer]:
            scale = _scale(options, last)
            if last == 0 and options.reduce_boxes_in_lowest_layer:
                ratios += [1.0, 2.0, 0.5]
                scales += [0.1, scale, scale]
            else:
                ratios += list(options.aspect_ratios)
                scales += [scale] * len(options.aspect_ratios)
                if options.interpolated_scale_aspect_ratio > 0:
                    upper = 1.0 if last == len(strides) - 1 else _scale(options, last + 1)
                    ratios.append(options.interpolated_scale_aspect_ratio)
                    scales.append(math.sqrt(scale * upper))
            last += 1
        root = np.sqrt(np.asarray(ratios))
        widths, heights = np.asarray(scales) * root, np.asarray(scales) / root
        rows = math.ceil(options.input_size_height / strides[layer])
        cols = math.ceil(options.input_size_width / strides[layer])
        yc, xc = np.meshgrid(
            (np.arange(rows) + options.anchor_offset_y) / rows,
            (np.arange(cols) + options.anchor_offset_x) / cols,
            indexing="ij",
        )
        k = len(ratios)
        grid = np.empty((rows, cols, k, 4), dtype=np.float32)
        grid[..., 0] = xc[:, :, None]
        grid[..., 1] = yc[:, :, None]
        grid[..., 2] = widths
        grid[..., 3] = heights
        out.append(grid.reshape(-1, 4))
        layer = last
    return np.concatenate(out)


def decode_boxes(raw: np.ndarray, anchors: np.ndarray, coder: BoxCoder) -> np.ndarray:
    """(A, 4) raw (ty, tx, th, tw) encodings → (A, 4) normalised xyxy boxes."""
    yc = raw[:, 0] / coder.y_scale * anchors[:, 3] + anchors[:, 1]
    xc = raw[:, 1] / coder.x_scale * anchors[:, 2] + anchors[:, 0]
    h = np.exp(raw[:, 2] / coder.h_scale) * anchors[:, 3]
    w = np.exp(raw[:, 3] / coder.w_scale) * anchors[:, 2]
    return np.stack([xc - w / 2, yc - h / 2, xc + w / 2, yc + h / 2], axis=1).astype(np.float32)
