"""Box maths in pixel xyxy: IoU, clipping, thresholds and class-aware NMS (vectorised)."""

from __future__ import annotations

import numpy as np

from ..types import Detections

__all__ = ["box_iou", "clip_boxes", "nms", "select"]


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU of every box in ``a`` (N, 4) with every box in ``b`` (M, 4) → (N, M)."""
    a = np.asarray(a, dtype=np.float32).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float32).reshape(-1, 4)
    top_left = np.maximum(a[:, None, :2], b[None, :, :2])
    bottom_right = np.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = np.clip(bottom_right - top_left, 0.0, None).prod(axis=2)
    area_a = np.clip(a[:, 2:] - a[:, :2], 0.0, None).prod(axis=1)
    area_b = np.clip(b[:, 2:] - b[:, :2], 0.0, None).prod(axis=1)
    union = area_a[:, None] + area_b[None, :] - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-9), 0.0).astype(np.float32)


def clip_boxes(xyxy: np.ndarray, width: int, height: int) -> np.ndarray:
    """Clip (N, 4) boxes to the image ``[0, width] x [0, height]``."""
    out = np.asarray(xyxy, dtype=np.float32).copy()
    out[:, [0, 2]] = out[:, [0, 2]].clip(0, width)
    out[:, [1, 3]] = out[:, [1, 3]].clip(0, height)
    return out


def nms(
    xyxy: np.ndarray,
    scores: np.ndarray,
    iou_threshold: float,
    class_ids: np.ndarray | None = None,
) -> np.ndarray:
    """Greedy NMS; with ``class_ids`` boxes only suppress boxes of their own class.

    Returns kept indices, highest score first. One IoU matrix is computed for
    all boxes; boxes of different classes get IoU 0, which makes the
    class-aware case exactly per-class NMS without a Python loop per class.
    """
    n = len(scores)
    if n == 0:
        return np.zeros((0,), dtype=np.int64)
    order = np.argsort(-np.asarray(scores), kind="stable")
    iou = box_iou(xyxy[order], xyxy[order])
    if class_ids is not None:
        cls = np.asarray(class_ids)[order]
        iou = np.where(cls[:, None] == cls[None, :], iou, 0.0)
    keep = []
    remaining = np.arange(n)
    while remaining.size:  # one pass per kept box, not per candidate
        best = remaining[0]
        keep.append(best)
        remaining = remaining[1:][iou[best, remaining[1:]] <= iou_threshold]
    return order[np.asarray(keep, dtype=np.int64)]


def select(
    detections: Detections, score_threshold: float, iou_threshold: float, max_detections: int
) -> Detections:
    """Threshold by score, run class-aware NMS, keep the best ``max_detections``."""
    kept = detections[detections.scores >= score_threshold]
    if len(kept) == 0:
        return kept
    _, class_ids = np.unique(np.asarray(kept.labels), return_inverse=True)
    order = nms(kept.xyxy, kept.scores, iou_threshold, class_ids)
    return kept[order[:max_detections]]
