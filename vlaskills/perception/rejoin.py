"""Pieces of one solid that noise cut apart, joined again.

A dark or glossy face loses most of its readings under an active stereo sensor and
is noisier where it keeps them: the depth-edge rules of :mod:`.clusters` then cut
its cluster into strips. Two neighbouring clusters are one solid again when

- both lost readings: at least ``min_dropout`` of each one's pixels are filled
  dropouts (a dark box under realistic noise: 40-50 %; the dense faces of
  Middlebury's boxes: none, so a box and the lip under it stay apart), and
- they touch (their pixels within ``reach_px`` of each other), and
- along the seam they agree in depth: the median depth difference of the nearest
  pixel pairs across it is within the neighbours' jump rule (a box in front of
  another differs by its offset, pieces of one face do not), and
- one primitive explains their union as well as each piece is explained on its
  own (``fits``: a box, cylinder or sphere whose share of the union's points is
  within a margin of the pieces' own best shares): a cup beside a bottle or an
  apple is two solids (their union fits worse, or not at all); strips of one box
  face fit their union's cuboid as well as they fit alone.

Joining is greedy, closest seam first, and repeats until nothing joins.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .clusters import Cluster

__all__ = ["rejoin"]


def _box_gap(a: Cluster, b: Cluster) -> float:
    ax1, ay1, ax2, ay2 = a.xyxy
    bx1, by1, bx2, by2 = b.xyxy
    return max(bx1 - ax2, ax1 - bx2, by1 - ay2, ay1 - by2, 0.0)


def _seam(a: Cluster, b: Cluster, depth: np.ndarray, reach: int) -> float | None:
    """Median |z_a - z_b| over the pixels of ``a`` within ``reach`` px of ``b`` paired
    with their nearest pixel of ``b`` (None: they do not touch)."""
    import cv2

    h, w = depth.shape
    x1 = int(max(min(a.xyxy[0], b.xyxy[0]) - reach, 0))
    y1 = int(max(min(a.xyxy[1], b.xyxy[1]) - reach, 0))
    x2 = int(min(max(a.xyxy[2], b.xyxy[2]) + reach, w))
    y2 = int(min(max(a.xyxy[3], b.xyxy[3]) + reach, h))
    win = np.zeros((y2 - y1, x2 - x1), np.uint8)
    rb, cb = np.divmod(b.pixels, w)
    win[rb - y1, cb - x1] = 1
    # distance to b's nearest pixel, and which pixel that is
    dist, nearest = cv2.distanceTransformWithLabels(
        1 - win, cv2.DIST_L2, 3, labelType=cv2.DIST_LABEL_PIXEL
    )
    ra, ca = np.divmod(a.pixels, w)
    close = dist[ra - y1, ca - x1] <= reach
    if not close.any():
        return None
    b_flat = np.flatnonzero(win)  # in scan order: the labels' numbering
    pick = b_flat[nearest[ra[close] - y1, ca[close] - x1] - 1]
    zb = depth[y1 + pick // win.shape[1], x1 + pick % win.shape[1]]
    za = depth[ra[close], ca[close]]
    both = (za > 0) & (zb > 0)
    if not both.any():
        return None
    return float(np.median(np.abs(za[both] - zb[both])))


def rejoin(
    clusters: Sequence[Cluster],
    depth: np.ndarray,
    *,
    jump: Callable[[float], float],
    fits: Callable[[list[tuple[Cluster, Cluster, np.ndarray]]], list[bool]],
    reach_px: int = 2,
    min_dropout: float = 0.25,
) -> list[Cluster]:
    """``clusters`` with the pieces of one solid joined (see the module docstring).

    depth: (H, W) metres at the clusters' resolution. jump(z): the depth step
    (metres) two neighbouring readings at depth z may differ by on one surface.
    fits(pairs): for each (a, b, points), whether one primitive explains both pieces
    and their union's (N, 3) points.
    """

    def lossy(c: Cluster) -> bool:
        return 1.0 - len(c.points) / max(len(c.pixels), 1) >= min_dropout

    out = list(clusters)
    while True:
        # every touching pair of lossy pieces whose seam agrees in depth, closest first
        seams: list[tuple[float, int, int]] = []
        for i in range(len(out)):
            if not lossy(out[i]):
                continue
            for j in range(i + 1, len(out)):
                a, b = out[i], out[j]
                if not lossy(b) or _box_gap(a, b) > reach_px:
                    continue
                seam = _seam(a, b, depth, reach_px)
                if seam is None:
                    continue
                z = float(np.median(np.concatenate([a.points[:, 2], b.points[:, 2]])))
                if seam <= jump(z):
                    seams.append((seam, i, j))
        seams.sort()
        pairs = [
            (out[i], out[j], np.concatenate([out[i].points, out[j].points])) for _, i, j in seams
        ]
        # the closest seam whose union one primitive explains (all judged at once: the
        # fits run as one batch)
        best = next((s for s, ok in zip(seams, fits(pairs), strict=True) if ok), None)
        if best is None:
            return out
        _, i, j = best
        a, b = out[i], out[j]
        pixels = np.concatenate([a.pixels, b.pixels])
        points = np.concatenate([a.points, b.points])
        box = (
            min(a.xyxy[0], b.xyxy[0]),
            min(a.xyxy[1], b.xyxy[1]),
            max(a.xyxy[2], b.xyxy[2]),
            max(a.xyxy[3], b.xyxy[3]),
        )
        k = len(points) // 50
        part = np.partition(points, (k, len(points) - 1 - k), axis=0)
        joined = Cluster(pixels, points, box, part[len(points) - 1 - k] - part[k])
        out = [c for n, c in enumerate(out) if n not in (i, j)] + [joined]
