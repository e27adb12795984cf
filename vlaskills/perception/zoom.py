"""A second look at higher resolution for objects too small for the full-frame pass.

A detector sees the whole frame squeezed into its 300-512 px input, so a
bottle 19 px wide on a 741 px shelf shrinks to 10 px and scores as a guess.
Run on an overlapping grid of tiles, each tile gets the whole input, and the
same bottle scores twice as high (NanoDet: 0.27 → 0.56 on the Middlebury
shelf). Detections are mapped back to frame pixels and merged with the
full-frame pass; the core's NMS then keeps one box per object.

Where the full-frame pass has faint candidates of the wanted class, the
first crops are centred on them ("look closer": a square ``CONTEXT`` times the
candidate's size, at least ``MIN_CROP_PX``); then the grid tiles follow, first
those the query's position word points at ("the bottle on the right" → the
right-hand tiles), until the time budget would be exceeded. A detection
touching a tile's inner edge is a cut-off piece of a larger object and is
dropped: the full-frame pass or a neighbouring tile sees the whole of it.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..backends import Detector
from ..timing import RunContext
from ..types import Detections

__all__ = ["Tile", "candidate_crops", "detect_tiles", "plan_tiles"]

EDGE_MARGIN_PX = 2.0  # a box this close to an inner tile edge is cut off by the tile
CONTEXT = 6.0  # a candidate's crop spans this many times its larger side
MIN_CROP_PX = 288  # and at least this: detectors score best near their own scale (416 px)
MAX_CANDIDATE_CROPS = 3

# which tile centres a position word prefers (normalised x, y in [0, 1])
_POSITION_TARGETS = {
    "left": (0.0, 0.5),
    "right": (1.0, 0.5),
    "top": (0.5, 0.0),
    "bottom": (0.5, 1.0),
    "center": (0.5, 0.5),
    "middle": (0.5, 0.5),
}


@dataclass(frozen=True)
class Tile:
    """A crop of the frame: pixel bounds [x0, x1) x [y0, y1)."""

    x0: int
    y0: int
    x1: int
    y1: int


def plan_tiles(
    width: int, height: int, grid: int, overlap: float, position: str | None = None
) -> list[Tile]:
    """A grid x grid cover of the frame, tiles overlapping by ``overlap`` of their size.

    Ordered nearest-first to the region ``position`` names, else row by row.
    """
    tile_w = width / (grid - (grid - 1) * overlap)
    tile_h = height / (grid - (grid - 1) * overlap)
    tiles = []
    for row in range(grid):
        for col in range(grid):
            x0 = round(col * tile_w * (1 - overlap))
            y0 = round(row * tile_h * (1 - overlap))
            tiles.append(
                Tile(x0, y0, min(width, round(x0 + tile_w)), min(height, round(y0 + tile_h)))
            )
    target = _POSITION_TARGETS.get(position or "")
    if target is not None:
        tx, ty = target[0] * width, target[1] * height

        def distance(t: Tile) -> float:
            return float(np.hypot((t.x0 + t.x1) / 2 - tx, (t.y0 + t.y1) / 2 - ty))

        tiles.sort(key=distance)
    return tiles


def candidate_crops(xyxy: np.ndarray, width: int, height: int) -> list[Tile]:
    """Crops centred on candidate boxes (best first): squares of ``CONTEXT`` times the
    box's larger side, at least ``MIN_CROP_PX``, each side clipped to the frame (so a
    large object's crop is the frame's full width or height, never less than the box)."""
    crops: list[Tile] = []
    for x1, y1, x2, y2 in np.asarray(xyxy, np.float32)[:MAX_CANDIDATE_CROPS]:
        side = max(CONTEXT * max(x2 - x1, y2 - y1), MIN_CROP_PX)
        side_w, side_h = min(side, width), min(side, height)
        cx, cy = (x1 + x2) / 2, (y1 + y2) / 2
        x0 = int(round(min(max(cx - side_w / 2, 0), width - side_w)))
        y0 = int(round(min(max(cy - side_h / 2, 0), height - side_h)))
        crops.append(Tile(x0, y0, int(round(x0 + side_w)), int(round(y0 + side_h))))
    return crops


def detect_tiles(
    detector: Detector,
    rgb: np.ndarray,
    tiles: list[Tile],
    budget_ms: float,
    timings: RunContext,
    prompts: Sequence[str] | None = None,
) -> Detections:
    """Detections from each tile (frame pixels), within ``budget_ms``; ``prompts``: the
    labels wanted (a closed-set detector's), passed to every tile's ``detect``.

    A tile is started only when the time spent plus the slowest tile so far
    fits the budget; the first tile always runs. Each detection carries
    ``data["zoom"]``: the index of its tile in ``tiles``.
    """
    height, width = rgb.shape[:2]
    found = []
    spent, slowest = 0.0, 0.0
    for index, tile in enumerate(tiles):
        if index and spent + slowest > budget_ms:
            break
        start = time.perf_counter()
        crop = np.ascontiguousarray(rgb[tile.y0 : tile.y1, tile.x0 : tile.x1])
        raw = detector.detect(crop, prompts=prompts, timings=timings)
        elapsed = (time.perf_counter() - start) * 1000.0
        spent += elapsed
        slowest = max(slowest, elapsed)
        if len(raw) == 0:
            continue
        boxes = raw.xyxy + np.array([tile.x0, tile.y0, tile.x0, tile.y0], np.float32)
        cut = np.zeros(len(raw), dtype=bool)
        for side, edge, inner in (
            (0, tile.x0, tile.x0 > 0),
            (1, tile.y0, tile.y0 > 0),
            (2, tile.x1, tile.x1 < width),
            (3, tile.y1, tile.y1 < height),
        ):
            if inner:
                cut |= np.abs(boxes[:, side] - edge) <= EDGE_MARGIN_PX
        keep = ~cut
        found.append(
            Detections(
                boxes[keep],
                raw.scores[keep],
                tuple(label for label, k in zip(raw.labels, keep, strict=True) if k),
                data={
                    **{k: tuple(v[i] for i in np.flatnonzero(keep)) for k, v in raw.data.items()},
                    "zoom": (index,) * int(keep.sum()),
                },
            )
        )
    return Detections.merge(found)
